//! The visitor: walks a parsed candidate and records every construct outside the allow-lists,
//! located, with its category.
use super::alias::{AliasCollector, name, path_segments, use_target};
use super::allow::*;
use super::locate;
use crate::feedback::Located;
use anybipe_runfiles::round::Category;
use proc_macro2::Span;
use quote::ToTokens;
use std::collections::{HashMap, HashSet};
use syn::punctuated::Punctuated;
use syn::spanned::Spanned;
use syn::visit::{self, Visit};

/// Longest chain of aliases followed (`use a as b; use b::c as d; ...`).
const MAX_ALIAS_DEPTH: usize = 8;
pub(super) struct Checker {
    pub(super) problems: Vec<(Category, Located)>,
    /// Names the file defines or imports: allowed as path roots.
    local: HashSet<String>,
    /// Every name a `use` or a `type` binds anywhere in the file (inner blocks included), with the
    /// paths it may stand for: a path that starts with one is checked as the path it expands to.
    aliases: HashMap<String, Vec<Vec<String>>>,
}

impl Checker {
    pub(super) fn new(file: &syn::File) -> Self {
        let mut local = HashSet::new();
        for item in &file.items {
            let ident = match item {
                syn::Item::Const(i) => Some(&i.ident),
                syn::Item::Static(i) => Some(&i.ident),
                syn::Item::Fn(i) => Some(&i.sig.ident),
                syn::Item::Struct(i) => Some(&i.ident),
                syn::Item::Enum(i) => Some(&i.ident),
                syn::Item::Type(i) => Some(&i.ident),
                syn::Item::Trait(i) => Some(&i.ident),
                _ => None,
            };
            if let Some(ident) = ident {
                local.insert(name(ident));
            }
        }
        let mut collector = AliasCollector::default();
        collector.visit_file(file);
        Self {
            problems: Vec::new(),
            local,
            aliases: collector.aliases,
        }
    }

    pub(super) fn reject(&mut self, category: Category, span: Span, message: impl Into<String>) {
        self.problems.push((category, locate(span, message.into())));
    }

    /// Checks one path given as its segments (`::` joined in messages). A path that starts with a
    /// name a `use` or `type` binds is checked as every path it can expand to, so no alias hides
    /// a forbidden module.
    fn check_segments(&mut self, span: Span, segs: &[String], leading_colon: bool) {
        self.check_expanded(span, segs, leading_colon, segs, 0);
    }

    fn check_expanded(
        &mut self,
        span: Span,
        segs: &[String],
        leading_colon: bool,
        written: &[String],
        depth: usize,
    ) {
        // `self::x::y` in this file is `x::y`.
        if !leading_colon && segs.len() >= 2 && segs[0] == "self" {
            return self.check_expanded(span, &segs[1..], false, written, depth);
        }
        if !leading_colon
            && segs.len() >= 2
            && let Some(targets) = self.aliases.get(&segs[0]).cloned()
            && !targets.iter().all(|t| t.len() == 1 && t[0] == segs[0])
        {
            if depth >= MAX_ALIAS_DEPTH {
                self.reject(
                    Category::Forbidden,
                    span,
                    format!(
                        "path `{}`: its aliases nest more than {MAX_ALIAS_DEPTH} deep; import what you use by its full path",
                        written.join("::")
                    ),
                );
                return;
            }
            for target in targets
                .iter()
                .filter(|t| !(t.len() == 1 && t[0] == segs[0]))
            {
                let mut expanded = target.clone();
                expanded.extend_from_slice(&segs[1..]);
                self.check_expanded(span, &expanded, false, written, depth + 1);
            }
            return;
        }
        let shown = if segs == written {
            segs.join("::")
        } else {
            format!("{}` (that is, `{}", written.join("::"), segs.join("::"))
        };
        let shown = shown.as_str();
        let Some(first) = segs.first() else { return };
        if leading_colon || first == "crate" || first == "super" {
            self.reject(
                Category::Forbidden,
                span,
                format!("path `{shown}`: refer to this file's items by their plain name and to the standard library as `std::...`"),
            );
            return;
        }
        if segs.len() < 2 || first == "self" {
            return;
        }
        if first == "std" || first == "core" {
            let module = segs[1].as_str();
            let allowed = STD_MODULES.contains(&module)
                || (module == "mem" && segs.get(2).is_some_and(|f| MEM_FNS.contains(&f.as_str())));
            if !allowed {
                self.reject(
                    Category::Forbidden,
                    span,
                    format!("path `{shown}` is not allowed: a reward may only use std's maths, numbers, arrays, slices and iterators (std::{{f32, f64, cmp, iter, ops, array, slice, num, ...}}), no files, network, processes, environment, threads or I/O"),
                );
            }
            return;
        }
        if first == "anybipe_state" {
            if segs[1] != "State" && segs[1] != "*" {
                self.reject(
                    Category::Forbidden,
                    span,
                    format!("path `{shown}`: only `anybipe_state::State` may be used"),
                );
            }
            return;
        }
        if !ROOTS.contains(&first.as_str()) && !self.local.contains(first) {
            self.reject(
                Category::Forbidden,
                span,
                format!("path `{shown}` is not allowed: `{first}` is neither defined in this file nor an allowed name (std maths, State, Vec, Option, ...)"),
            );
        }
    }

    /// Flattens a `use` tree into paths, checks each and records the names it brings in.
    fn check_use(&mut self, tree: &syn::UseTree, prefix: &mut Vec<String>, leading: bool) {
        match tree {
            syn::UseTree::Path(p) => {
                prefix.push(name(&p.ident));
                self.check_use(&p.tree, prefix, leading);
                prefix.pop();
            }
            syn::UseTree::Name(n) => {
                let (segs, bound) = use_target(prefix, &n.ident);
                let bound = bound.or_else(|| segs.last().cloned()).unwrap_or_default();
                self.check_binding(n.span(), &segs, &bound, leading);
                self.check_full_use(n.span(), &segs, leading);
                self.local.insert(bound);
            }
            syn::UseTree::Rename(r) => {
                let (segs, _) = use_target(prefix, &r.ident);
                let bound = name(&r.rename);
                self.check_binding(r.span(), &segs, &bound, leading);
                self.check_full_use(r.span(), &segs, leading);
                self.local.insert(bound);
            }
            syn::UseTree::Glob(g) => {
                let mut segs = prefix.clone();
                segs.push("*".into());
                if prefix.len() < 2 && prefix.first().is_some_and(|f| f == "std" || f == "core") {
                    self.reject(
                        Category::Forbidden,
                        g.span(),
                        format!(
                            "glob import `{}` is not allowed: import the items you need",
                            segs.join("::")
                        ),
                    );
                } else {
                    self.check_full_use(g.span(), &segs, leading);
                }
            }
            syn::UseTree::Group(g) => {
                for t in &g.items {
                    self.check_use(t, prefix, leading);
                }
            }
        }
    }

    /// Refuses a `use` that gives a crate root a second name (`use std as s;`,
    /// `use std::{self as y};`) or binds a crate root's name to something else: either would
    /// let a path dodge the allow-list, and a reward never needs one.
    fn check_binding(&mut self, span: Span, target: &[String], bound: &str, leading: bool) {
        let shown = format!("{}{}", if leading { "::" } else { "" }, target.join("::"));
        if target.len() == 1 && CRATE_ROOTS.contains(&target[0].as_str()) {
            self.reject(
                Category::Forbidden,
                span,
                format!("`use {shown}` (bound as `{bound}`) is not allowed: a crate may not be imported or renamed; write `std::f32::...` in full, or import the items you need"),
            );
        } else if CRATE_ROOTS.contains(&bound) {
            self.reject(
                Category::Forbidden,
                span,
                format!("`use {shown}` binds the name `{bound}`, which belongs to a crate; choose another name"),
            );
        }
    }

    fn check_full_use(&mut self, span: Span, segs: &[String], leading: bool) {
        if segs.len() == 1 && !leading {
            if !ROOTS.contains(&segs[0].as_str()) {
                self.reject(
                    Category::Forbidden,
                    span,
                    format!("`use {}` is not allowed", segs[0]),
                );
            }
            return;
        }
        self.check_segments(span, segs, leading);
    }

    /// Parses the arguments of an allowed macro and checks them like ordinary code.
    fn check_macro_args(&mut self, mac: &syn::Macro, name: &str) {
        use syn::parse::Parser;
        let parsed = if name == "matches" {
            (|input: syn::parse::ParseStream| {
                let e: syn::Expr = input.parse()?;
                let _: syn::Token![,] = input.parse()?;
                let p = syn::Pat::parse_multi_with_leading_vert(input)?;
                let mut exprs = vec![e];
                if input.peek(syn::Token![if]) {
                    let _: syn::Token![if] = input.parse()?;
                    exprs.push(input.parse()?);
                }
                let _: Option<syn::Token![,]> = input.parse()?;
                Ok((exprs, Some(p)))
            })
            .parse2(mac.tokens.clone())
        } else if name == "vec" {
            (|input: syn::parse::ParseStream| {
                if input.is_empty() {
                    return Ok((Vec::new(), None));
                }
                let first: syn::Expr = input.parse()?;
                if input.peek(syn::Token![;]) {
                    let _: syn::Token![;] = input.parse()?;
                    let n: syn::Expr = input.parse()?;
                    return Ok((vec![first, n], None));
                }
                let mut exprs = vec![first];
                while !input.is_empty() {
                    let _: syn::Token![,] = input.parse()?;
                    if input.is_empty() {
                        break;
                    }
                    exprs.push(input.parse()?);
                }
                Ok((exprs, None))
            })
            .parse2(mac.tokens.clone())
        } else {
            Punctuated::<syn::Expr, syn::Token![,]>::parse_terminated
                .parse2(mac.tokens.clone())
                .map(|p| (p.into_iter().collect(), None))
        };
        match parsed {
            Ok((exprs, pat)) => {
                for e in &exprs {
                    self.visit_expr(e);
                }
                if let Some(p) = &pat {
                    self.visit_pat(p);
                }
            }
            Err(e) => self.reject(
                Category::Forbidden,
                mac.span(),
                format!("the arguments of `{name}!` could not be checked: {e}"),
            ),
        }
    }
}

impl<'ast> Visit<'ast> for Checker {
    fn visit_attribute(&mut self, attr: &'ast syn::Attribute) {
        let name = attr
            .path()
            .get_ident()
            .map(|i| i.to_string())
            .unwrap_or_else(|| attr.path().to_token_stream().to_string().replace(' ', ""));
        if matches!(attr.style, syn::AttrStyle::Inner(_)) && name != "doc" {
            self.reject(
                Category::Forbidden,
                attr.span(),
                format!("inner attribute `#![{name}]` is not allowed"),
            );
            return;
        }
        let unsafe_wrapped = name == "unsafe";
        if LINKING.contains(&name.as_str()) || unsafe_wrapped {
            self.reject(
                Category::Forbidden,
                attr.span(),
                format!(
                    "attribute `#[{}]` changes linking and is not allowed",
                    attr.meta.to_token_stream()
                ),
            );
            return;
        }
        if !ATTRIBUTES.contains(&name.as_str()) {
            self.reject(
                Category::Forbidden,
                attr.span(),
                format!(
                    "attribute `#[{name}]` is not allowed (allowed: {})",
                    ATTRIBUTES.join(", ")
                ),
            );
            return;
        }
        // `#[doc = include_str!("/etc/passwd")]` would have rustc read a file: an attribute's
        // value is a literal, and its arguments call no macro.
        let value_ok = match &attr.meta {
            syn::Meta::Path(_) => true,
            syn::Meta::NameValue(nv) => matches!(nv.value, syn::Expr::Lit(_)),
            syn::Meta::List(l) => !has_macro_call(l.tokens.clone()),
        };
        if !value_ok {
            self.reject(
                Category::Forbidden,
                attr.span(),
                format!("attribute `#[{name}]` must hold literals only (no macro, no expression)"),
            );
            return;
        }
        if name == "derive" {
            let parsed =
                attr.parse_args_with(Punctuated::<syn::Path, syn::Token![,]>::parse_terminated);
            let ok = parsed.is_ok_and(|paths| {
                paths.iter().all(|p| {
                    p.get_ident()
                        .is_some_and(|i| DERIVES.contains(&i.to_string().as_str()))
                })
            });
            if !ok {
                self.reject(
                    Category::Forbidden,
                    attr.span(),
                    format!(
                        "only the standard derives are allowed ({})",
                        DERIVES.join(", ")
                    ),
                );
            }
        }
    }

    fn visit_item(&mut self, item: &'ast syn::Item) {
        let forbidden = match item {
            syn::Item::ExternCrate(_) => {
                Some("`extern crate` is not allowed: a reward links nothing but the state catalog")
            }
            syn::Item::ForeignMod(_) => Some("`extern` blocks are not allowed"),
            syn::Item::Mod(_) => Some("modules are not allowed: keep the reward in this one file"),
            syn::Item::Union(_) => Some("unions are not allowed"),
            syn::Item::Macro(m) if m.mac.path.is_ident("macro_rules") => {
                Some("`macro_rules!` is not allowed: write a function")
            }
            syn::Item::Verbatim(_) => Some("this item is not allowed"),
            _ => None,
        };
        if let Some(message) = forbidden {
            self.reject(Category::Forbidden, item.span(), message);
            // Attributes on a rejected item are still reported.
            for attr in item_attrs(item) {
                self.visit_attribute(attr);
            }
            return;
        }
        if let syn::Item::Use(u) = item {
            for attr in &u.attrs {
                self.visit_attribute(attr);
            }
            self.check_use(&u.tree, &mut Vec::new(), u.leading_colon.is_some());
            return;
        }
        visit::visit_item(self, item);
    }

    fn visit_item_static(&mut self, s: &'ast syn::ItemStatic) {
        if matches!(s.mutability, syn::StaticMutability::Mut(_)) {
            self.reject(
                Category::Forbidden,
                s.span(),
                "`static mut` is not allowed: a reward term must not keep state between calls",
            );
        }
        visit::visit_item_static(self, s);
    }

    fn visit_item_impl(&mut self, i: &'ast syn::ItemImpl) {
        if let Some(u) = i.unsafety {
            self.reject(
                Category::Forbidden,
                u.span(),
                "`unsafe impl` is not allowed",
            );
        }
        visit::visit_item_impl(self, i);
    }

    fn visit_item_trait(&mut self, t: &'ast syn::ItemTrait) {
        if let Some(u) = t.unsafety {
            self.reject(
                Category::Forbidden,
                u.span(),
                "`unsafe trait` is not allowed",
            );
        }
        visit::visit_item_trait(self, t);
    }

    fn visit_signature(&mut self, sig: &'ast syn::Signature) {
        if let Some(u) = sig.unsafety {
            self.reject(Category::Forbidden, u.span(), "`unsafe fn` is not allowed");
        }
        visit::visit_signature(self, sig);
    }

    fn visit_abi(&mut self, abi: &'ast syn::Abi) {
        self.reject(
            Category::Forbidden,
            abi.span(),
            "`extern` ABIs are not allowed: terms are plain Rust functions",
        );
    }

    fn visit_expr_unsafe(&mut self, e: &'ast syn::ExprUnsafe) {
        self.reject(
            Category::Forbidden,
            e.unsafe_token.span(),
            "`unsafe` is not allowed",
        );
        visit::visit_expr_unsafe(self, e);
    }

    fn visit_macro(&mut self, mac: &'ast syn::Macro) {
        let segs = path_segments(&mac.path);
        let name = segs.last().cloned().unwrap_or_default();
        let prefix_ok = segs.len() == 1
            || (segs.len() == 2
                && (segs[0] == "std" || segs[0] == "core")
                && mac.path.leading_colon.is_none());
        if !prefix_ok || !MACROS.contains(&name.as_str()) {
            self.reject(
                Category::Forbidden,
                mac.path.span(),
                format!(
                    "macro `{}!` is not allowed (allowed: {})",
                    segs.join("::"),
                    MACROS.join(", ")
                ),
            );
            return;
        }
        self.check_macro_args(mac, &name);
    }

    fn visit_path(&mut self, path: &'ast syn::Path) {
        let segs = path_segments(path);
        self.check_segments(path.span(), &segs, path.leading_colon.is_some());
        visit::visit_path(self, path);
    }

    fn visit_generics(&mut self, g: &'ast syn::Generics) {
        for p in g.type_params() {
            self.local.insert(name(&p.ident));
        }
        visit::visit_generics(self, g);
    }

    fn visit_qself(&mut self, q: &'ast syn::QSelf) {
        self.reject(
            Category::Forbidden,
            q.lt_token.span(),
            "qualified paths (`<T as Trait>::...`) are not allowed",
        );
        visit::visit_qself(self, q);
    }
}

/// Whether a token stream holds `name!` anywhere (nested groups included).
fn has_macro_call(tokens: proc_macro2::TokenStream) -> bool {
    tokens.into_iter().any(|t| match t {
        proc_macro2::TokenTree::Punct(p) => p.as_char() == '!',
        proc_macro2::TokenTree::Group(g) => has_macro_call(g.stream()),
        _ => false,
    })
}

fn item_attrs(item: &syn::Item) -> &[syn::Attribute] {
    match item {
        syn::Item::ExternCrate(i) => &i.attrs,
        syn::Item::ForeignMod(i) => &i.attrs,
        syn::Item::Mod(i) => &i.attrs,
        syn::Item::Union(i) => &i.attrs,
        syn::Item::Macro(i) => &i.attrs,
        _ => &[],
    }
}
