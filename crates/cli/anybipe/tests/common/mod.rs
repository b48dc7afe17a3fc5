//! What the tests of the `anybipe` binary share: the binary run as a user runs it, from the
//! repository's root, and the helpers more than one command's tests use.
#![allow(dead_code)] // each test binary uses a part
use std::path::Path;
use std::process::{Command, Output};

#[path = "../../../../dev/paths.rs"]
mod paths;
pub use paths::repo;

pub fn anybipe(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_anybipe"))
        .args(args)
        .current_dir(repo())
        .output()
        .expect("the binary starts")
}

pub fn text(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

pub fn tmp(name: &str) -> String {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&d);
    d.display().to_string()
}

pub const WALK: &str = "crates/module3_evaluation/eval/tests/fixtures/pointfoot_walk.onnx";

/// A file's SHA-256 as coreutils' `sha256sum` computes it (a check independent of ours).
pub fn sha256sum(path: &Path) -> String {
    let o = Command::new("sha256sum").arg(path).output().unwrap();
    assert!(o.status.success(), "{}", text(&o));
    String::from_utf8(o.stdout).unwrap()[..64].to_string()
}

/// The shipped point-foot task with its robot file's path made absolute (to be written elsewhere
/// with more sections appended).
pub fn pointfoot_task_with() -> String {
    std::fs::read_to_string(repo().join("tasks/pointfoot_flat.toml"))
        .unwrap()
        .replace(
            "robot = \"../robots/pointfoot/robot.toml\"",
            &format!(
                "robot = \"{}\"",
                repo().join("robots/pointfoot/robot.toml").display()
            ),
        )
}

/// The candidates' labelled corpus (from the repository's root).
pub const CORPUS: &str = "crates/module1_reward_design/candidates/tests/corpus";
