//! Term extraction: the top-level `pub fn`s are the reward's terms; their signatures, names and
//! count are checked here.
use super::MAX_TERMS;
use super::checker::Checker;
use anybipe_runfiles::round::Category;
use proc_macro2::Span;
use quote::ToTokens;

impl Checker {
    /// The top-level `pub fn`s are the terms: checks their signatures and names.
    pub(super) fn terms(
        &mut self,
        file: &syn::File,
        reserved: &dyn Fn(&str) -> bool,
    ) -> Vec<String> {
        let mut terms: Vec<String> = Vec::new();
        let mut first_fn_span = None;
        for item in &file.items {
            let syn::Item::Fn(f) = item else { continue };
            if !matches!(f.vis, syn::Visibility::Public(_)) {
                continue;
            }
            let name = f.sig.ident.to_string();
            first_fn_span.get_or_insert(f.sig.ident.span());
            if let Some(why) = signature_problem(&f.sig) {
                let found = f.sig.to_token_stream().to_string();
                self.reject(
                    Category::Signature,
                    f.sig.ident.span(),
                    format!("term `{name}` must be `pub fn {name}(s: &State) -> f32` ({why}); found `pub {found}`"),
                );
            }
            if reserved(&name) {
                self.reject(
                    Category::Form,
                    f.sig.ident.span(),
                    format!("term `{name}` takes the name of a monitor term, which no candidate may define; rename it"),
                );
            }
            if terms.contains(&name) {
                self.reject(
                    Category::Form,
                    f.sig.ident.span(),
                    format!("term `{name}` is defined twice"),
                );
            }
            terms.push(name);
        }
        let span = first_fn_span.unwrap_or_else(Span::call_site);
        match terms.len() {
            0 => self.reject(
                Category::Form,
                span,
                "no reward term: write one `pub fn <term>(s: &State) -> f32` per term, its scale inside",
            ),
            1 => self.reject(
                Category::Form,
                span,
                format!("a single function `{}` sums the whole reward: write one `pub fn` per term, each with its scale inside, so every term can be measured and tuned", terms[0]),
            ),
            n if n > MAX_TERMS => self.reject(
                Category::Form,
                span,
                format!("{n} terms; a reward may have at most {MAX_TERMS}"),
            ),
            _ => {}
        }
        terms
    }
}

/// Why a term's signature is not `fn name(s: &State) -> f32`, if it is not: what it must be and
/// what this one is.
fn signature_problem(sig: &syn::Signature) -> Option<String> {
    if sig.constness.is_some() || sig.asyncness.is_some() {
        return Some("it must not be `const` or `async`".into());
    }
    if !sig.generics.params.is_empty() || sig.generics.where_clause.is_some() {
        return Some("it must not be generic".into());
    }
    if sig.variadic.is_some() || sig.inputs.len() != 1 {
        return Some(format!(
            "it must take exactly one argument; this one takes {}",
            sig.inputs.len()
        ));
    }
    let Some(syn::FnArg::Typed(arg)) = sig.inputs.first() else {
        return Some("its argument must be `s: &State`, not `self`".into());
    };
    let is_state = match &*arg.ty {
        syn::Type::Reference(r) if r.mutability.is_none() && r.lifetime.is_none() => {
            matches!(&*r.elem, syn::Type::Path(p) if p.qself.is_none()
                && p.path.segments.last().is_some_and(|s| s.ident == "State" && s.arguments.is_empty()))
        }
        _ => false,
    };
    if !is_state {
        return Some(format!(
            "its argument must be `&State`; this one is `{}`",
            compact(&arg.ty.to_token_stream().to_string())
        ));
    }
    match &sig.output {
        syn::ReturnType::Type(_, t) if matches!(&**t, syn::Type::Path(p) if p.qself.is_none() && p.path.is_ident("f32")) => {
            None
        }
        syn::ReturnType::Type(_, t) => Some(format!(
            "it must return `f32`; this one returns `{}`",
            compact(&t.to_token_stream().to_string())
        )),
        syn::ReturnType::Default => Some("it must return `f32`; this one returns nothing".into()),
    }
}

/// A type as a person writes it (token streams print `& mut T`, `a :: B`, `Vec < f32 >`).
fn compact(tokens: &str) -> String {
    tokens
        .replace("& ", "&")
        .replace(" :: ", "::")
        .replace(" < ", "<")
        .replace(" >", ">")
        .replace(" ,", ",")
}
