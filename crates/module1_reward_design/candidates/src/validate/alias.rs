//! Alias resolution: every name a `use` or a `type` binds anywhere in the file, with the paths it
//! may stand for, so that the checker sees through `use std as s;` and its chains.
use std::collections::HashMap;
use syn::ext::IdentExt;
use syn::visit::{self, Visit};

/// A path segment's name without the raw-identifier prefix (`r#std` is `std`).
pub(super) fn name(ident: &syn::Ident) -> String {
    ident.unraw().to_string()
}

pub(super) fn path_segments(path: &syn::Path) -> Vec<String> {
    path.segments.iter().map(|s| name(&s.ident)).collect()
}

/// Collects the names that `use` declarations and `type` aliases bind, wherever they stand.
#[derive(Default)]
pub(super) struct AliasCollector {
    pub(super) aliases: HashMap<String, Vec<Vec<String>>>,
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
pub(super) fn use_target(prefix: &[String], ident: &syn::Ident) -> (Vec<String>, Option<String>) {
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
