//! Which state-catalog fields each term of a reward source reads: every `.field` access whose name
//! is a catalog field, in the term's body and in every helper function it calls (transitively),
//! plus constants' initialisers. An over-approximation on purpose: the evaluation (Module 3) uses
//! it to report a term as not measurable where a field it may read is unavailable, and a term
//! reported too cautiously is better than one silently computed from a missing value.
use std::collections::{BTreeMap, BTreeSet};
use syn::visit::Visit;

/// Fields and called functions found in one function body.
#[derive(Default)]
struct Body {
    fields: BTreeSet<String>,
    calls: BTreeSet<String>,
}

struct Collect<'a> {
    catalog: &'a BTreeSet<String>,
    body: Body,
}

impl<'ast> Visit<'ast> for Collect<'_> {
    fn visit_member(&mut self, m: &'ast syn::Member) {
        if let syn::Member::Named(id) = m {
            let name = id.to_string();
            if self.catalog.contains(&name) {
                self.body.fields.insert(name);
            }
        }
    }
    fn visit_expr_path(&mut self, p: &'ast syn::ExprPath) {
        // A function named as a value or called (`helper(s)`), or a constant (`SCALE`).
        if let Some(seg) = p.path.segments.last() {
            self.body.calls.insert(seg.ident.to_string());
        }
        syn::visit::visit_expr_path(self, p);
    }
    fn visit_expr_method_call(&mut self, c: &'ast syn::ExprMethodCall) {
        self.body.calls.insert(c.method.to_string());
        syn::visit::visit_expr_method_call(self, c);
    }
}

/// Fields read per term (`pub fn` at the top level), for a source that parses; `None` otherwise.
pub fn fields_read(source: &str) -> Option<BTreeMap<String, BTreeSet<String>>> {
    let file = syn::parse_file(source).ok()?;
    let catalog: BTreeSet<String> = anybipe_state::catalog_fields()
        .into_iter()
        .map(|f| f.name)
        .collect();
    let mut bodies: BTreeMap<String, Body> = BTreeMap::new();
    let mut terms = Vec::new();
    let mut scan = |name: String, node: &dyn Fn(&mut Collect)| {
        let mut c = Collect {
            catalog: &catalog,
            body: Body::default(),
        };
        node(&mut c);
        bodies.insert(name, c.body);
    };
    for item in &file.items {
        match item {
            syn::Item::Fn(f) => {
                let name = f.sig.ident.to_string();
                if matches!(f.vis, syn::Visibility::Public(_)) {
                    terms.push(name.clone());
                }
                scan(name, &|c| c.visit_item_fn(f));
            }
            syn::Item::Const(k) => scan(k.ident.to_string(), &|c| c.visit_item_const(k)),
            syn::Item::Impl(i) => {
                for it in &i.items {
                    if let syn::ImplItem::Fn(f) = it {
                        scan(f.sig.ident.to_string(), &|c| c.visit_impl_item_fn(f));
                    }
                }
            }
            _ => {}
        }
    }
    let mut out = BTreeMap::new();
    for term in terms {
        let mut fields = BTreeSet::new();
        let mut seen = BTreeSet::new();
        let mut todo = vec![term.clone()];
        while let Some(name) = todo.pop() {
            if !seen.insert(name.clone()) {
                continue;
            }
            if let Some(b) = bodies.get(&name) {
                fields.extend(b.fields.iter().cloned());
                todo.extend(b.calls.iter().cloned());
            }
        }
        out.insert(term, fields);
    }
    Some(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn helpers_and_constants_are_followed() {
        let src = r#"
            use anybipe_state::State;
            const LIMIT: f32 = 1.0;
            fn speed(s: &State) -> f32 { s.base_lin_vel[0] }
            fn deeper(s: &State) -> f32 { speed(s) + s.feet_contact_forces.len() as f32 }
            pub fn tracking(s: &State) -> f32 { (speed(s) - s.commands[0]).abs().min(LIMIT) }
            pub fn forces(s: &State) -> f32 { deeper(s) }
            pub fn alive(_s: &State) -> f32 { 1.0 }
        "#;
        let r = fields_read(src).unwrap();
        let get = |t: &str| r[t].iter().cloned().collect::<Vec<_>>();
        assert_eq!(get("tracking"), ["base_lin_vel", "commands"]);
        assert_eq!(get("forces"), ["base_lin_vel", "feet_contact_forces"]);
        assert!(get("alive").is_empty());
        assert_eq!(r.len(), 3, "private helpers are not terms");
    }

    #[test]
    fn unparsable_source_gives_none() {
        assert!(fields_read("pub fn x(").is_none());
    }
}
