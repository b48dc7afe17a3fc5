//! Helpers shared by the integration tests: paths into the checkout and scratch task files.
#![allow(dead_code, unused_imports)] // each test binary uses a part
use std::path::{Path, PathBuf};

#[path = "../../../../dev/paths.rs"]
mod paths;
pub use paths::{repo, scratch};

/// A shipped task file.
pub fn task(name: &str) -> PathBuf {
    repo().join("tasks").join(format!("{name}.toml"))
}

/// Writes a task file into `dir` that points at `robot`, with the TOML snippets in `extra` merged
/// in order (a later snippet's keys win), so a test can override one key of `QUIET`.
pub fn write_task(dir: &Path, robot: &Path, extra: &str) -> PathBuf {
    write_task_merged(dir, robot, &[extra])
}

/// Like [`write_task`] with several snippets.
pub fn write_task_merged(dir: &Path, robot: &Path, snippets: &[&str]) -> PathBuf {
    let mut doc: toml::Table = format!("name = \"test\"\nrobot = \"{}\"\n", robot.display())
        .parse()
        .expect("valid head");
    for s in snippets {
        let table: toml::Table = s.parse().expect("valid test snippet");
        merge(&mut doc, table);
    }
    let path = dir.join("task.toml");
    std::fs::write(&path, toml::to_string(&doc).expect("serialise")).expect("write task");
    path
}

fn merge(into: &mut toml::Table, from: toml::Table) {
    for (k, v) in from {
        match (into.get_mut(&k), v) {
            (Some(toml::Value::Table(a)), toml::Value::Table(b)) => merge(a, b),
            (_, v) => {
                into.insert(k, v);
            }
        }
    }
}

/// A quiet task: no noise, no pushes, no randomisation, deterministic start.
pub const QUIET: &str = r#"
[env]
num_envs = 4
threads = 1
[observations]
noise = { enabled = false }
[init_state]
dof_pos_noise = 0.0
base_vel_noise = 0.0
base_xy_noise = 0.0
random_yaw = false
[domain_rand]
friction = { enabled = false, range = [0.5, 1.25] }
push = { enabled = false, interval_s = 15.0, max_vel_xy = 1.0 }
"#;
