//! The `anybipe` binary as a user runs it: real processes, real files.
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../..")
        .canonicalize()
        .unwrap()
}

fn anybipe(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_anybipe"))
        .args(args)
        .current_dir(repo())
        .output()
        .expect("the binary starts")
}

fn text(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

#[test]
fn sim_runs_the_main_job_and_reports_what_happened() {
    let o = anybipe(&["sim", "--seconds", "2", "--envs", "2", "--threads", "1"]);
    let t = text(&o);
    assert!(o.status.success(), "{t}");
    assert!(
        t.contains("simulating 2 envs of pointfoot_flat")
            && t.contains("episodes ended")
            && t.contains("env-steps/s"),
        "{t}"
    );
}

#[test]
fn check_prints_the_resolved_robot() {
    let o = anybipe(&["check", "tasks/h1_flat.toml"]);
    let t = text(&o);
    assert!(o.status.success(), "{t}");
    assert!(
        t.contains("robot h1 (10 actuated joints") && t.contains("policy observation: 41 entries"),
        "{t}"
    );
}

#[test]
fn catalog_reproduces_the_checked_in_reference_table() {
    let o = anybipe(&["catalog"]);
    assert!(o.status.success());
    let doc = std::fs::read_to_string(repo().join("docs/state_catalog.md")).unwrap();
    assert_eq!(String::from_utf8_lossy(&o.stdout), doc);
}

#[test]
fn bad_input_fails_with_a_message_that_names_it() {
    let o = anybipe(&["check", "tasks/no_such_task.toml"]);
    assert!(!o.status.success());
    assert!(text(&o).contains("no_such_task.toml"), "{}", text(&o));
    let o = anybipe(&[
        "train",
        "--reward",
        "rewards/nothing.rs",
        "--out",
        "/tmp/anybipe-cli-never",
    ]);
    assert!(!o.status.success());
    assert!(
        text(&o).contains("--reward rewards/nothing.rs"),
        "{}",
        text(&o)
    );
    let o = anybipe(&[
        "train",
        "--reference",
        "mpc:foo",
        "--iterations",
        "1",
        "--envs",
        "2",
        "--out",
        &tmp("bad_ref"),
    ]);
    assert!(!o.status.success());
    assert!(
        text(&o).contains("reference policy mpc:foo"),
        "{}",
        text(&o)
    );
}

fn tmp(name: &str) -> String {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&d);
    d.display().to_string()
}

#[test]
fn train_writes_a_run_and_refuses_to_overwrite_it() {
    let out = tmp("cli_train");
    let args = [
        "train",
        "--iterations",
        "2",
        "--envs",
        "4",
        "--threads",
        "1",
        "--out",
        out.as_str(),
    ];
    let o = anybipe(&args);
    let t = text(&o);
    assert!(o.status.success(), "{t}");
    assert!(
        t.contains("trained 2 iterations") && t.contains("cost split: collection"),
        "{t}"
    );
    for f in ["model_2.ckpt", "policy.onnx"] {
        assert!(Path::new(&out).join(f).exists(), "{f} missing");
    }
    let again = anybipe(&args);
    assert!(
        !again.status.success() && text(&again).contains("already holds a run"),
        "{}",
        text(&again)
    );
    let resumed = anybipe(&[
        "train",
        "--iterations",
        "3",
        "--envs",
        "4",
        "--threads",
        "1",
        "--out",
        out.as_str(),
        "--resume",
    ]);
    let t = text(&resumed);
    assert!(
        resumed.status.success()
            && t.contains("resuming after iteration 2")
            && t.contains("trained 1 iterations"),
        "{t}"
    );
}
