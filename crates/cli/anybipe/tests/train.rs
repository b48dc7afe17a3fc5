//! The `anybipe` binary as a user runs it (real processes, real files): `anybipe train` and
//! `export`: run folders, stop signals, `--until-walks`, `--until-success`, smoothness, reward
//! files in the sandbox.
mod common;
use common::*;
use std::path::Path;
use std::process::Command;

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

#[test]
fn a_training_stopped_by_a_signal_leaves_a_policy_and_export_rebuilds_it() {
    let out = tmp("cli_train_signal");
    let child = Command::new(env!("CARGO_BIN_EXE_anybipe"))
        .args([
            "train",
            "--iterations",
            "100000",
            "--envs",
            "4",
            "--threads",
            "1",
        ])
        .args(["--out", out.as_str()])
        .current_dir(repo())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let progress = Path::new(&out).join("progress.json");
    let start = std::time::Instant::now();
    while !progress.exists() && start.elapsed().as_secs() < 120 {
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    assert!(progress.exists(), "the training started");
    let kill = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(kill.success());
    let o = child.wait_with_output().unwrap();
    let t = text(&o);
    assert!(o.status.success(), "{t}");
    assert!(t.contains("stopped by SIGTERM after iteration"), "{t}");
    let policy = Path::new(&out).join("policy.onnx");
    assert!(policy.exists(), "no policy after SIGTERM:\n{t}");
    let ckpt = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().path())
        .find(|p| p.extension().is_some_and(|e| e == "ckpt"))
        .expect("a checkpoint at the stop");
    // The checkpoint exports to the very policy the stopped run wrote.
    let exported = Path::new(&out).join("exported.onnx");
    let o = anybipe(&[
        "export",
        &ckpt.display().to_string(),
        "--out",
        &exported.display().to_string(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(
        text(&o).contains("ONNX policy of iteration"),
        "{}",
        text(&o)
    );
    assert_eq!(
        std::fs::read(&exported).unwrap(),
        std::fs::read(&policy).unwrap()
    );
    let o = anybipe(&["export", "/no/such/model_1.ckpt"]);
    assert!(!o.status.success() && text(&o).contains("/no/such/model_1.ckpt"));
}

#[test]
fn until_walks_checks_checkpoints_in_the_twin_in_a_child_and_goes_on_while_they_do_not_walk() {
    let out = tmp("cli_train_until_walks");
    let o = anybipe(&[
        "train",
        "--iterations",
        "4",
        "--envs",
        "8",
        "--threads",
        "1",
        "--until-walks",
        "--walk-check-every",
        "2",
        "--out",
        out.as_str(),
    ]);
    let t = text(&o);
    assert!(o.status.success(), "{t}");
    // An untrained point-foot policy falls in the twin: both checks say so, with SA's light.
    for it in [2, 4] {
        let line = t
            .lines()
            .find(|l| l.starts_with(&format!("walk check at iteration {it}: ")))
            .unwrap_or_else(|| panic!("no check at {it}:\n{t}"));
        assert!(
            line.contains("does not walk") && line.contains("SA "),
            "{line}"
        );
        let eval = Path::new(&out).join(format!("walk_checks/eval_{it}"));
        assert!(eval.join("evaluation.json").exists(), "{}", eval.display());
        assert!(Path::new(&out).join(format!("model_{it}.ckpt")).exists());
    }
    assert!(t.contains("did not walk by iteration 4"), "{t}");
    assert!(Path::new(&out).join("policy.onnx").exists());
    // A run that loads reward code is sandboxed and may not start the twin: refused up front.
    let reward = repo().join("rewards/pointfoot.rs");
    let o = anybipe(&[
        "train",
        "--reward",
        reward.to_str().unwrap(),
        "--until-walks",
        "--out",
        &tmp("cli_train_until_walks_rs"),
    ]);
    let t = text(&o);
    assert!(
        !o.status.success() && t.contains("--until-walks") && t.contains("sandboxed"),
        "{t}"
    );
}

#[test]
fn smoothness_raises_the_tasks_caps_weights_and_never_lowers_them() {
    let run = |lambda: &str, name: &str| {
        let o = anybipe(&[
            "train",
            "--iterations",
            "1",
            "--envs",
            "8",
            "--threads",
            "1",
            "--smoothness",
            lambda,
            "--out",
            &tmp(name),
        ]);
        let t = text(&o);
        assert!(o.status.success(), "{t}");
        let section = t
            .split("[algorithm.smoothness_cfg]")
            .nth(1)
            .unwrap_or_else(|| panic!("{t}"));
        section.lines().take(3).collect::<Vec<_>>().join("\n")
    };
    // The shipped point-foot task sets 0.05 for both: 0.2 raises them, 0.01 leaves them.
    let up = run("0.2", "cli_train_smooth_up");
    assert!(
        up.contains("temporal_coef = 0.2") && up.contains("spatial_coef = 0.2"),
        "{up}"
    );
    let kept = run("0.01", "cli_train_smooth_kept");
    assert!(
        kept.contains("temporal_coef = 0.05") && kept.contains("spatial_coef = 0.05"),
        "{kept}"
    );
    let o = anybipe(&[
        "train",
        "--smoothness=-1",
        "--out",
        &tmp("cli_train_smooth_bad"),
    ]);
    assert!(!o.status.success() && text(&o).contains("--smoothness -1"));
}

#[test]
fn until_success_stops_at_the_threshold_and_says_what_it_took() {
    let out = tmp("cli_train_until");
    let o = anybipe(&[
        "train",
        "--iterations",
        "300",
        "--envs",
        "8",
        "--threads",
        "1",
        "--seed",
        "3",
        "--until-success",
        "0.001",
        "--out",
        out.as_str(),
    ]);
    let t = text(&o);
    assert!(o.status.success(), "{t}");
    let line = t
        .lines()
        .find(|l| l.starts_with("time to E_train 0.001: "))
        .unwrap_or_else(|| panic!("{t}"));
    assert!(
        line.contains("env steps") && line.contains("iteration"),
        "{line}"
    );
    assert!(Path::new(&out).join("policy.onnx").exists());
    assert!(
        !t.contains("trained 300 iterations"),
        "it did not stop early:\n{t}"
    );
    let o = anybipe(&[
        "train",
        "--until-success",
        "1.5",
        "--out",
        "/tmp/anybipe-cli-never",
    ]);
    assert!(!o.status.success() && text(&o).contains("--until-success 1.5"));
}

#[test]
fn train_with_a_reward_file_compiles_it_and_trains_sandboxed() {
    let out = tmp("cli_train_candidate");
    let clean = format!("{CORPUS}/runnable_clean.rs");
    let args = [
        "train",
        "--reward",
        clean.as_str(),
        "--iterations",
        "2",
        "--envs",
        "8",
        "--threads",
        "1",
        "--out",
        out.as_str(),
    ];
    let o = anybipe(&args);
    let t = text(&o);
    assert!(o.status.success(), "{t}");
    assert!(
        t.contains("4 terms compiled") && t.contains("sandbox entered (landlock fully enforced"),
        "{t}"
    );
    assert!(
        Path::new(&out).join("policy.onnx").exists()
            && Path::new(&out).join("reward/libreward.so").exists()
    );
    // A relative --out from another folder: rustc runs inside the candidate's folder, and still
    // finds the state library and its own files there.
    let base = Path::new(env!("CARGO_TARGET_TMPDIR"));
    let _ = std::fs::remove_dir_all(base.join("cli_train_candidate_rel"));
    let task = repo().join("tasks/pointfoot_flat.toml");
    let o = Command::new(env!("CARGO_BIN_EXE_anybipe"))
        .args(["train", "--task", task.to_str().unwrap(), "--reward"])
        .arg(repo().join(&clean))
        .args(["--iterations", "1", "--envs", "8", "--threads", "1"])
        .args(["--out", "cli_train_candidate_rel"])
        .current_dir(base)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    assert!(
        base.join("cli_train_candidate_rel/reward/libreward.so")
            .exists()
    );
    // Resuming with another reward is refused and names the kept source.
    let other = format!("{CORPUS}/runnable_constant_term.rs");
    let o = anybipe(&[
        "train",
        "--reward",
        other.as_str(),
        "--iterations",
        "3",
        "--envs",
        "8",
        "--threads",
        "1",
        "--out",
        out.as_str(),
        "--resume",
    ]);
    assert!(
        !o.status.success() && text(&o).contains("trained with another reward"),
        "{}",
        text(&o)
    );
    // A rejected candidate stops before training, with its located feedback.
    let t = train_fails_with("forbidden_spawn_process");
    assert!(
        t.contains("rejected (forbidden)") && t.contains("line 7, column 13"),
        "{t}"
    );
    // A candidate that fails the smoke check does too.
    let t = train_fails_with("nonfinite_sqrt_negative");
    assert!(
        t.contains("smoke check failed (non_finite)") && t.contains("term `height` returned NaN"),
        "{t}"
    );
}

/// Trains one iteration with a corpus candidate, asserts that it fails, returns what it said.
fn train_fails_with(candidate: &str) -> String {
    let reward = format!("{CORPUS}/{candidate}.rs");
    let out = tmp(&format!("cli_train_{candidate}"));
    let o = anybipe(&[
        "train",
        "--reward",
        reward.as_str(),
        "--iterations",
        "1",
        "--envs",
        "2",
        "--out",
        out.as_str(),
    ]);
    assert!(!o.status.success(), "{}", text(&o));
    text(&o)
}

#[test]
fn train_reports_the_selection_score_of_the_task_weights() {
    let dir = Path::new(&tmp("cli_selection")).to_path_buf();
    std::fs::create_dir_all(&dir).unwrap();
    let base = std::fs::read_to_string(repo().join("tasks/pointfoot_flat.toml")).unwrap();
    let robot = repo().join("robots/pointfoot/robot.toml");
    let task = base.replace(
        "../robots/pointfoot/robot.toml",
        &robot.display().to_string(),
    );
    let good = dir.join("good.toml");
    std::fs::write(
        &good,
        format!("{task}\n[selection.obs]\ngt_survival = 0.1\nterrain_level = 0.5\n"),
    )
    .unwrap();
    let out = dir.join("run");
    let args = [
        "train",
        "--task",
        good.to_str().unwrap(),
        "--iterations",
        "3",
        "--envs",
        "8",
        "--threads",
        "1",
        "--out",
        out.to_str().unwrap(),
    ];
    let o = anybipe(&args);
    let t = text(&o);
    assert!(o.status.success() && t.contains("selection score"), "{t}");
    let s: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("selection.json")).unwrap()).unwrap();
    let m = &s["metrics"];
    let expected = s["e_train"].as_f64().unwrap()
        + 0.1 * m["gt_survival"].as_f64().unwrap()
        + 0.5 * m["terrain_level"].as_f64().unwrap();
    assert!(
        (s["score"].as_f64().unwrap() - expected).abs() < 1e-12,
        "{s}"
    );
    assert!(
        m["tracking_lin_vel"].is_f64(),
        "every reward term is a metric: {s}"
    );
    let bad = dir.join("bad.toml");
    std::fs::write(
        &bad,
        format!("{task}\n[selection.obs]\nfeet_heigth = 1.0\n"),
    )
    .unwrap();
    let o = anybipe(&[
        "train",
        "--task",
        bad.to_str().unwrap(),
        "--iterations",
        "1",
        "--envs",
        "2",
        "--out",
        dir.join("bad").to_str().unwrap(),
    ]);
    let t = text(&o);
    assert!(
        !o.status.success() && t.contains("bad.toml") && t.contains("selection.obs.feet_heigth"),
        "{t}"
    );
}
