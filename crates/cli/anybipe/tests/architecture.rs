//! ARCHITECTURE.md's dependency rules hold: every workspace crate's normal dependencies are
//! exactly what its line in the document says (read from `cargo metadata`), no dependency points
//! up the layers (core < modules < orchestrator < cli), and MuJoCo is linked only by the crates
//! that step it and those above them.
use serde_json::Value;
use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;
use std::process::Command;

type Graph = BTreeMap<String, BTreeSet<String>>;

/// The layers, bottom first: a crate may depend on its own layer and those below it. `dev` is
/// the tests' helpers, which only tests use (no normal dependency may name them).
const LAYERS: [&str; 5] = ["core", "modules", "orchestrator", "cli", "dev"];

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .ancestors()
        .nth(3)
        .expect("the workspace root")
}

/// The rules of ARCHITECTURE.md's dependency block: `crate [layer] <- a, b, c` (or
/// `(nothing)`), as each crate's dependencies and its layer.
fn documented() -> (Graph, BTreeMap<String, usize>) {
    let path = root().join("ARCHITECTURE.md");
    let text = std::fs::read_to_string(&path).expect("ARCHITECTURE.md");
    let section = text
        .split("## Dependencies allowed between modules")
        .nth(1)
        .expect("the dependency section");
    let block = section
        .split("```")
        .nth(1)
        .expect("the dependency section's code block");
    let mut rules = Graph::new();
    let mut layers = BTreeMap::new();
    for line in block
        .lines()
        .filter(|l| !l.starts_with(' ') && l.contains("<-"))
    {
        let (name, deps) = line.split_once("<-").expect("a rule");
        let deps: BTreeSet<String> = match deps.trim() {
            "(nothing)" => BTreeSet::new(),
            list => list.split(',').map(|d| d.trim().to_string()).collect(),
        };
        let (name, layer) = name
            .split_once('[')
            .and_then(|(n, l)| Some((n.trim().to_string(), l.split_once(']')?.0.trim())))
            .unwrap_or_else(|| panic!("{}: `{line}` names no [layer]", path.display()));
        let rank = LAYERS.iter().position(|l| *l == layer).unwrap_or_else(|| {
            panic!(
                "{}: `{name}` is in layer `{layer}`, not one of {LAYERS:?}",
                path.display()
            )
        });
        layers.insert(name.clone(), rank);
        assert!(
            rules.insert(name.clone(), deps).is_none(),
            "{}: `{name}` has two rules",
            path.display()
        );
    }
    (rules, layers)
}

/// Every workspace package's normal (not dev, not build) dependencies, by name.
fn actual() -> Graph {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let out = Command::new(cargo)
        .args([
            "metadata",
            "--format-version",
            "1",
            "--no-deps",
            "--offline",
        ])
        .current_dir(root())
        .output()
        .expect("cargo metadata runs");
    assert!(
        out.status.success(),
        "cargo metadata: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let meta: Value = serde_json::from_slice(&out.stdout).expect("cargo metadata's JSON");
    let mut graph = Graph::new();
    for p in meta["packages"].as_array().expect("packages") {
        let deps = p["dependencies"]
            .as_array()
            .expect("dependencies")
            .iter()
            .filter(|d| d["kind"].is_null())
            .map(|d| d["name"].as_str().expect("a name").to_string())
            .collect();
        graph.insert(p["name"].as_str().expect("a name").to_string(), deps);
    }
    graph
}

#[test]
fn every_crate_depends_on_exactly_what_architecture_md_allows() {
    let ((doc, _), real) = (documented(), actual());
    let mut wrong = Vec::new();
    for (name, deps) in &real {
        match doc.get(name) {
            None => wrong.push(format!("{name}: no rule in ARCHITECTURE.md")),
            Some(allowed) if allowed != deps => {
                let extra: Vec<_> = deps.difference(allowed).collect();
                let missing: Vec<_> = allowed.difference(deps).collect();
                wrong.push(format!(
                    "{name}: depends on {extra:?} beyond its rule; its rule names {missing:?} it does not use"
                ));
            }
            Some(_) => {}
        }
    }
    for name in doc.keys().filter(|n| !real.contains_key(*n)) {
        wrong.push(format!(
            "{name}: a rule for a crate that is not in the workspace"
        ));
    }
    assert!(
        wrong.is_empty(),
        "ARCHITECTURE.md and Cargo.toml disagree:\n{}",
        wrong.join("\n")
    );
}

#[test]
fn no_dependency_points_up_the_layers() {
    let ((_, layers), real) = (documented(), actual());
    let dev = LAYERS.iter().position(|l| *l == "dev").unwrap();
    let mut up = Vec::new();
    for (name, deps) in &real {
        let Some(&from) = layers.get(name) else {
            continue; // the test above names a crate without a rule
        };
        for dep in deps {
            let Some(&to) = layers.get(dep) else {
                continue; // not a workspace crate
            };
            if to > from || to == dev {
                up.push(format!(
                    "{name} [{}] -> {dep} [{}]",
                    LAYERS[from], LAYERS[to]
                ));
            }
        }
    }
    assert!(
        up.is_empty(),
        "dependencies that point up:\n{}",
        up.join("\n")
    );
}

/// The workspace crates that reach `target` through workspace dependencies.
fn reaching(graph: &Graph, target: &str) -> BTreeSet<String> {
    let mut found: BTreeSet<String> = BTreeSet::new();
    loop {
        let more: Vec<String> = graph
            .iter()
            .filter(|(n, deps)| {
                !found.contains(*n) && deps.iter().any(|d| d == target || found.contains(d))
            })
            .map(|(n, _)| n.clone())
            .collect();
        if more.is_empty() {
            return found;
        }
        found.extend(more);
    }
}

#[test]
fn mujoco_is_linked_only_where_something_steps_it() {
    let real = actual();
    let linking = reaching(&real, "mujoco-rs");
    for light in [
        "anybipe-rng",
        "anybipe-state",
        "anybipe-runfiles",
        "anybipe-stages",
        "anybipe-tensorboard",
        "anybipe-policy",
        "anybipe-rewards",
        "anybipe-orchestrator",
        "anybipe-testserver",
    ] {
        assert!(real.contains_key(light), "{light} is a workspace crate");
        assert!(!linking.contains(light), "{light} links MuJoCo");
    }
    for steps in [
        "anybipe-sim",
        "anybipe-eval",
        "anybipe-deploy",
        "anybipe-onboard",
        "anybipe-train",
        "anybipe",
    ] {
        assert!(linking.contains(steps), "{steps} must reach MuJoCo");
    }
    // Training code (gemm) stays out of evaluation and the loop.
    let training = reaching(&real, "anybipe-train");
    assert_eq!(training, BTreeSet::from(["anybipe".to_string()]));
}
