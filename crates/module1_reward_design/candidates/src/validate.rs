//! Static checks on a candidate's text before it reaches `rustc`: the candidate may only compute
//! with numbers, arrays, slices, iterators and the state catalog. Everything is an allow-list, so a
//! construct nobody thought of is rejected rather than let through.
use crate::feedback::Located;
use anybipe_runfiles::round::Category;
use proc_macro2::Span;
use quote::ToTokens;
use std::collections::{HashMap, HashSet};
use syn::ext::IdentExt;
use syn::punctuated::Punctuated;
use syn::spanned::Spanned;
use syn::visit::{self, Visit};

/// Largest candidate accepted (bytes); LLM rewards are a few KiB.
pub const MAX_SOURCE_BYTES: usize = 64 * 1024;
/// Most terms a candidate may define.
pub const MAX_TERMS: usize = 64;

/// Macros a reward may call; their arguments are parsed and checked like any other code.
const MACROS: &[&str] = &[
    "vec",
    "matches",
    "assert",
    "assert_eq",
    "assert_ne",
    "debug_assert",
    "debug_assert_eq",
    "debug_assert_ne",
    "panic",
    "unreachable",
];
/// Attributes a reward may carry (none of them changes linking or code generation).
const ATTRIBUTES: &[&str] = &[
    "doc", "allow", "warn", "inline", "cold", "must_use", "derive",
];
/// Traits a reward may derive.
const DERIVES: &[&str] = &[
    "Clone",
    "Copy",
    "Debug",
    "Default",
    "PartialEq",
    "PartialOrd",
    "Eq",
    "Ord",
    "Hash",
];
/// First segments a path may start with, besides the names the file itself defines or imports.
const ROOTS: &[&str] = &[
    "std",
    "core",
    "anybipe_state",
    "f32",
    "f64",
    "i8",
    "i16",
    "i32",
    "i64",
    "i128",
    "isize",
    "u8",
    "u16",
    "u32",
    "u64",
    "u128",
    "usize",
    "bool",
    "char",
    "Self",
    "State",
    "Vec",
    "Option",
    "Result",
    "String",
    "Box",
    "Iterator",
    "IntoIterator",
    "DoubleEndedIterator",
    "ExactSizeIterator",
    "Default",
    "From",
    "Into",
    "Clone",
    "PartialEq",
    "PartialOrd",
    "Ord",
    "Some",
    "None",
    "Ok",
    "Err",
];
/// Modules of `std`/`core` a reward may use: maths, numbers, arrays, slices, iterators.
const STD_MODULES: &[&str] = &[
    "f32",
    "f64",
    "i8",
    "i16",
    "i32",
    "i64",
    "i128",
    "isize",
    "u8",
    "u16",
    "u32",
    "u64",
    "u128",
    "usize",
    "cmp",
    "iter",
    "ops",
    "array",
    "slice",
    "num",
    "convert",
    "option",
    "result",
    "vec",
    "default",
    "clone",
    "primitive",
];
/// Functions of `std::mem` a reward may use (the rest can forget, zero or transmute).
const MEM_FNS: &[&str] = &["swap", "replace", "take"];
/// Names that reach a crate's root. A `use` may not bind one of them, nor bind any name to one of
/// them (`use std as s;` would make `s::fs` invisible to the allow-list).
const CRATE_ROOTS: &[&str] = &[
    "std",
    "core",
    "alloc",
    "anybipe_state",
    "proc_macro",
    "test",
];
/// Longest chain of aliases followed (`use a as b; use b::c as d; ...`).
const MAX_ALIAS_DEPTH: usize = 8;
/// Attributes that change linking or symbol export, named apart in the message.
const LINKING: &[&str] = &[
    "no_mangle",
    "link",
    "link_name",
    "export_name",
    "link_section",
    "used",
];

/// A candidate that passed the checks.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Validated {
    /// The reward terms (`pub fn`s), in file order.
    pub terms: Vec<String>,
}

/// Why a candidate was rejected: its category and every problem found, in file order.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Rejected {
    /// The most severe category among the problems.
    pub category: Category,
    /// The problems, located in the candidate's file.
    pub problems: Vec<Located>,
}

impl Rejected {
    /// The feedback text for the next prompt.
    pub fn feedback(&self) -> String {
        let mut text = format!(
            "The candidate was rejected before compilation ({}):\n",
            self.category.label()
        );
        for p in &self.problems {
            text.push_str(&format!("  {p}\n"));
        }
        text
    }
}

/// Checks a candidate's source; `reserved` says which term names belong to the monitor.
pub fn validate(source: &str, reserved: &dyn Fn(&str) -> bool) -> Result<Validated, Rejected> {
    if source.len() > MAX_SOURCE_BYTES {
        return Err(Rejected {
            category: Category::Forbidden,
            problems: vec![Located {
                line: 1,
                column: 1,
                message: format!(
                    "the file has {} bytes; a reward may have at most {MAX_SOURCE_BYTES}",
                    source.len()
                ),
            }],
        });
    }
    let file = syn::parse_file(source).map_err(|e| {
        let mut at = locate(e.span(), format!("syntax error: {e}"));
        if e.to_string() == "cannot parse string into token stream" {
            // The lexer failed and its span says nothing: point at the first backtick or the
            // delimiter that does not balance.
            at.message = "syntax error: unbalanced delimiters or an invalid token (was the answer cut off, or Markdown left in the code?)".into();
            if let Some((line, column)) = first_unbalanced(source) {
                (at.line, at.column) = (line, column);
            }
        }
        Rejected {
            category: Category::Syntax,
            problems: vec![at],
        }
    })?;
    let mut checker = Checker::new(&file);
    checker.visit_file(&file);
    let terms = checker.terms(&file, reserved);
    let mut problems = checker.problems;
    problems.sort_by_key(|(c, p)| (p.line, p.column, *c as u8));
    if let Some(category) = problems.iter().map(|(c, _)| *c).min_by_key(|c| *c as u8) {
        return Err(Rejected {
            category,
            problems: problems.into_iter().map(|(_, p)| p).collect(),
        });
    }
    Ok(Validated { terms })
}

/// The terms of a candidate that parses, without any check (the test hook of
/// `BatchOptions::skip_validation`).
#[cfg(feature = "test-hooks")]
pub fn terms_unchecked(source: &str) -> Result<Validated, Rejected> {
    let file = syn::parse_file(source).map_err(|e| Rejected {
        category: Category::Syntax,
        problems: vec![locate(e.span(), format!("syntax error: {e}"))],
    })?;
    let terms = file
        .items
        .iter()
        .filter_map(|i| match i {
            syn::Item::Fn(f) if matches!(f.vis, syn::Visibility::Public(_)) => {
                Some(f.sig.ident.to_string())
            }
            _ => None,
        })
        .collect();
    Ok(Validated { terms })
}

/// Where a lexer failure most likely is: the first backtick, or the first unclosed or unmatched
/// delimiter (strings and comments are skipped roughly). `None` when delimiters balance.
fn first_unbalanced(source: &str) -> Option<(usize, usize)> {
    let mut stack: Vec<(char, usize, usize)> = Vec::new();
    let (mut in_str, mut prev) = (false, ' ');
    for (l, text) in source.lines().enumerate() {
        let mut in_line_comment = false;
        for (c, ch) in text.chars().enumerate() {
            let at = (l + 1, c + 1);
            if in_line_comment {
                continue;
            }
            if in_str {
                if ch == '"' && prev != '\\' {
                    in_str = false;
                }
                prev = ch;
                continue;
            }
            match ch {
                '/' if prev == '/' => in_line_comment = true,
                '"' => in_str = true,
                '`' => return Some(at),
                '(' | '[' | '{' => stack.push((ch, at.0, at.1)),
                ')' | ']' | '}' => {
                    let open = match ch {
                        ')' => '(',
                        ']' => '[',
                        _ => '{',
                    };
                    match stack.pop() {
                        Some((o, ..)) if o == open => {}
                        _ => return Some(at),
                    }
                }
                _ => {}
            }
            prev = ch;
        }
        prev = ' ';
    }
    stack.last().map(|&(_, l, c)| (l, c))
}

fn locate(span: Span, message: String) -> Located {
    let start = span.start();
    Located {
        line: start.line.max(1),
        column: start.column + 1,
        message,
    }
}

struct Checker {
    problems: Vec<(Category, Located)>,
    /// Names the file defines or imports: allowed as path roots.
    local: HashSet<String>,
    /// Every name a `use` or a `type` binds anywhere in the file (inner blocks included), with the
    /// paths it may stand for: a path that starts with one is checked as the path it expands to.
    aliases: HashMap<String, Vec<Vec<String>>>,
}

/// A path segment's name without the raw-identifier prefix (`r#std` is `std`).
fn name(ident: &syn::Ident) -> String {
    ident.unraw().to_string()
}

/// Collects the names that `use` declarations and `type` aliases bind, wherever they stand.
#[derive(Default)]
struct AliasCollector {
    aliases: HashMap<String, Vec<Vec<String>>>,
}

impl AliasCollector {
    fn add(&mut self, bound: String, target: Vec<String>) {
        let targets = self.aliases.entry(bound).or_default();
        if !targets.contains(&target) {
            targets.push(target);
        }
    }

    fn collect_use(&mut self, tree: &syn::UseTree, prefix: &mut Vec<String>) {
        match tree {
            syn::UseTree::Path(p) => {
                prefix.push(name(&p.ident));
                self.collect_use(&p.tree, prefix);
                prefix.pop();
            }
            syn::UseTree::Name(n) => {
                let (target, bound) = use_target(prefix, &n.ident);
                if let Some(bound) = bound.or_else(|| target.last().cloned()) {
                    self.add(bound, target);
                }
            }
            syn::UseTree::Rename(r) => {
                let (target, _) = use_target(prefix, &r.ident);
                self.add(name(&r.rename), target);
            }
            syn::UseTree::Glob(_) => {}
            syn::UseTree::Group(g) => {
                for t in &g.items {
                    self.collect_use(t, prefix);
                }
            }
        }
    }
}

/// The path a `use` leaf names (`self` in a group names the group's prefix) and, for a plain
/// `self`, the name it binds (the prefix's last segment).
fn use_target(prefix: &[String], ident: &syn::Ident) -> (Vec<String>, Option<String>) {
    let leaf = name(ident);
    let mut target = prefix.to_vec();
    if leaf == "self" && !prefix.is_empty() {
        (target, prefix.last().cloned())
    } else {
        target.push(leaf);
        (target, None)
    }
}

impl<'ast> Visit<'ast> for AliasCollector {
    fn visit_item_use(&mut self, u: &'ast syn::ItemUse) {
        self.collect_use(&u.tree, &mut Vec::new());
    }

    fn visit_item_type(&mut self, t: &'ast syn::ItemType) {
        if let syn::Type::Path(p) = &*t.ty
            && p.qself.is_none()
        {
            self.add(name(&t.ident), path_segments(&p.path));
        }
        visit::visit_item_type(self, t);
    }
}

impl Checker {
    fn new(file: &syn::File) -> Self {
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

    fn reject(&mut self, category: Category, span: Span, message: impl Into<String>) {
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

    /// The top-level `pub fn`s are the terms: checks their signatures and names.
    fn terms(&mut self, file: &syn::File, reserved: &dyn Fn(&str) -> bool) -> Vec<String> {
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

fn path_segments(path: &syn::Path) -> Vec<String> {
    path.segments.iter().map(|s| name(&s.ident)).collect()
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
