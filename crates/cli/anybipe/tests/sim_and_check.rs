//! The `anybipe` binary as a user runs it (real processes, real files): `anybipe sim`, `check` and
//! `catalog`, and the errors bad input gets.
mod common;
use common::*;
use std::path::Path;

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
    assert!(
        !t.contains("warning"),
        "the shipped task matches its model's step: {t}"
    );
    // A model made for a smaller physics step than the task's: check warns and says what to set.
    let dir = tmp("cli_check_timestep");
    std::fs::create_dir_all(&dir).unwrap();
    let robot = Path::new(&dir).join("robot.toml");
    std::fs::copy(repo().join("robots/pointfoot/robot.toml"), &robot).unwrap();
    let xml = std::fs::read_to_string(repo().join("robots/pointfoot/pointfoot.xml")).unwrap();
    assert!(xml.contains("timestep=\"0.005\""));
    std::fs::write(
        Path::new(&dir).join("pointfoot.xml"),
        xml.replace("timestep=\"0.005\"", "timestep=\"0.0005\""),
    )
    .unwrap();
    let task = Path::new(&dir).join("task.toml");
    std::fs::write(
        &task,
        pointfoot_task_with().replace(
            &repo()
                .join("robots/pointfoot/robot.toml")
                .display()
                .to_string(),
            &robot.display().to_string(),
        ),
    )
    .unwrap();
    let o = anybipe(&["check", task.to_str().unwrap()]);
    let t = text(&o);
    assert!(o.status.success(), "{t}");
    assert!(
        t.contains("warning: the task's `env.sim_dt` 0.005 s is larger than the model's own timestep 0.0005 s")
            && t.contains("set `sim_dt = 0.0005`"),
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
    // Refused as the command line is parsed, naming the flag, the value and the forms.
    assert!(!o.status.success());
    assert!(
        text(&o).contains("'mpc:foo' for '--reference <REFERENCE>'")
            && text(&o).contains("expected onnx:<file>, checkpoint:<file>, sine or pd"),
        "{}",
        text(&o)
    );
    let o = anybipe(&[
        "train",
        "--reward",
        "reward.txt",
        "--out",
        &tmp("bad_reward"),
    ]);
    assert!(!o.status.success());
    assert!(
        text(&o).contains("'reward.txt' for '--reward <REWARD>'")
            && text(&o).contains("`reference` or a reward source file (*.rs)"),
        "{}",
        text(&o)
    );
    // A folder that is not a run: the report names the manifest it looked for.
    let not_a_run = tmp("not_a_run");
    std::fs::create_dir_all(&not_a_run).unwrap();
    let o = anybipe(&["report", &not_a_run]);
    assert!(!o.status.success());
    assert!(
        text(&o).contains(&format!("{not_a_run}/manifest.json"))
            && text(&o).contains("written by `anybipe run`"),
        "{}",
        text(&o)
    );
}
