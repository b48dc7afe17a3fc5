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

const CORPUS: &str = "crates/module1_reward_design/candidates/tests/corpus";

#[test]
fn reward_check_reports_each_candidate_and_the_compile_time() {
    let out = tmp("cli_reward_check");
    let files = [
        "runnable_clean",
        "forbidden_read_file",
        "compile_unknown_field",
    ]
    .map(|f| format!("{CORPUS}/{f}.rs"));
    let mut args = vec!["reward", "check", "--out", out.as_str(), "--parallel", "2"];
    args.extend(files.iter().map(String::as_str));
    let o = anybipe(&args);
    let t = text(&o);
    assert!(o.status.success(), "{t}");
    let line = |name: &str| {
        t.lines()
            .find(|l| l.starts_with(name))
            .unwrap_or("")
            .to_string()
    };
    assert!(line("runnable_clean").contains("runnable"), "{t}");
    assert!(
        line("forbidden_read_file").contains("forbidden")
            && line("forbidden_read_file").contains("std::fs"),
        "{t}"
    );
    assert!(
        line("compile_unknown_field").contains("compile")
            && line("compile_unknown_field").contains("E0609"),
        "{t}"
    );
    assert!(t.contains("3 candidates: 1 runnable; compiled 2 in"), "{t}");
    let feedback =
        std::fs::read_to_string(Path::new(&out).join("compile_unknown_field/feedback.txt"))
            .unwrap();
    assert!(feedback.contains("base_lin_vel"), "{feedback}");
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

#[test]
fn design_asks_a_loopback_llm_extracts_repairs_and_replays() {
    use anybipe_testserver::{Reply, Server, openai_body};
    let good = "use anybipe_state::State;\n\npub fn tracking(s: &State) -> f32 {\n    let e = s.commands[0] - s.base_lin_vel[0];\n    (-(e * e) / 0.25).exp()\n}\n\npub fn upright(s: &State) -> f32 {\n    -(s.projected_gravity[0].powi(2) + s.projected_gravity[1].powi(2))\n}\n";
    let thinking = format!(
        "<think>The robot must track x velocity.</think>\nHere is my reward:\n```rust\n{good}```"
    );
    let prose = "I would reward tracking and penalise tilt.".to_string();
    let broken = format!(
        "```rust\n{}```",
        good.replace("s.base_lin_vel[0]", "s.base_vel[0]")
    );
    let fixed = format!("Fixed:\n```rust\n{good}```");
    let server = Server::start(vec![
        Reply::ok(openai_body(&[&thinking, &prose, &broken], 3000, 1500)),
        Reply::ok(openai_body(&[&fixed], 3500, 500)),
        Reply::ok(openai_body(&[&fixed], 3500, 500)),
    ]);
    let out = tmp("cli_design");
    let args = [
        "design",
        "--llm",
        "openai:test-model",
        "--base-url",
        server.url.as_str(),
        "--k",
        "3",
        "--out",
        out.as_str(),
    ];
    let o = anybipe(&args);
    let t = text(&o);
    assert!(o.status.success(), "{t}");
    assert!(
        t.contains("SR 0.33 before repair, 1.00 after (2 repair requests)"),
        "{t}"
    );
    assert_eq!(
        server.recorded().len(),
        3,
        "one request with n = 3, then two repairs"
    );
    let repair: serde_json::Value = serde_json::from_str(&server.recorded()[2].body).unwrap();
    let last = repair["messages"].as_array().unwrap().last().unwrap()["content"]
        .as_str()
        .unwrap()
        .to_string();
    assert!(
        last.contains("(compile)") && last.contains("E0609") && last.contains("`base_vel`"),
        "the repair request carries rustc's feedback: {last}"
    );
    assert!(
        Path::new(&out).join("prompts/system.md").exists()
            && Path::new(&out).join("round.json").exists()
    );
    // The same round again is replayed from the run folder: nothing is asked twice.
    let o = anybipe(&args);
    let t = text(&o);
    assert!(
        o.status.success() && t.contains("SR 0.33 before repair, 1.00 after"),
        "{t}"
    );
    assert_eq!(server.recorded().len(), 3);
    assert!(t.contains("replayed from the cache"), "{t}");
}

#[test]
fn design_without_an_llm_uses_the_offline_designer_and_says_so() {
    let out = tmp("cli_design_offline");
    let o = anybipe(&["design", "--k", "2", "--out", out.as_str()]);
    let t = text(&o);
    assert!(
        o.status.success()
            && t.contains("no LLM is used")
            && t.contains("offline designer (no LLM): SR 1.00"),
        "{t}"
    );
    let src =
        std::fs::read_to_string(Path::new(&out).join("candidates/offline00/source.rs")).unwrap();
    assert!(
        src.starts_with("//! Written by anybipe's offline designer (no LLM was used)"),
        "{src}"
    );
    // An evaluation says nothing without the training it belongs to.
    let o = anybipe(&[
        "design",
        "--k",
        "2",
        "--out",
        out.as_str(),
        "--evaluation",
        "x",
    ]);
    assert!(
        !o.status.success() && text(&o).contains("--evaluation needs --previous"),
        "{}",
        text(&o)
    );
}

#[test]
fn a_second_design_round_compiles_the_feedback_of_the_trained_best() {
    let first = tmp("cli_design_iter1");
    let o = anybipe(&["design", "--k", "2", "--out", first.as_str()]);
    assert!(o.status.success(), "{}", text(&o));
    let best = format!("{first}/candidates/offline00/source.rs");
    let run = tmp("cli_design_iter1_train");
    let o = anybipe(&[
        "train",
        "--reward",
        best.as_str(),
        "--iterations",
        "4",
        "--envs",
        "8",
        "--threads",
        "1",
        "--out",
        run.as_str(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    // Module 3 on the trained best: its evaluation goes into the next prompt too.
    let eval = tmp("cli_design_iter1_eval");
    let policy = format!("{run}/policy.onnx");
    let o = anybipe(&[
        "eval",
        policy.as_str(),
        "--reward",
        best.as_str(),
        "--out",
        eval.as_str(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let second = tmp("cli_design_iter2");
    // The loop's record of a training that crashed goes back with the candidate's code.
    let failures = Path::new(&first).join("training_failures.json");
    std::fs::write(
        &failures,
        r#"[{"name": "offline01", "cause": "failed: killed by signal 9 (killed, e.g. out of memory)"}]"#,
    )
    .unwrap();
    let o = anybipe(&[
        "design",
        "--previous",
        first.as_str(),
        "--trained",
        run.as_str(),
        "--best",
        "offline00",
        "--evaluation",
        eval.as_str(),
        "--training-failures",
        failures.to_str().unwrap(),
        "--k",
        "2",
        "--out",
        second.as_str(),
    ]);
    let t = text(&o);
    assert!(
        o.status.success() && t.contains("feedback prompt compiled"),
        "{t}"
    );
    let feedback = std::fs::read_to_string(Path::new(&second).join("prompts/feedback.md")).unwrap();
    let best_src = std::fs::read_to_string(&best).unwrap();
    assert!(
        feedback.contains(best_src.trim_end()),
        "the best candidate is the template"
    );
    assert!(
        feedback.contains("tracking_lin_vel: [") && feedback.contains("gt_success: ["),
        "{feedback}"
    );
    assert!(
        feedback.contains(
            "Homomorphic evaluation: the policy ran in one world outside training (twin:flat)"
        ) && feedback.contains("Safety check SA"),
        "{feedback}"
    );
    assert!(
        feedback.contains("### offline01 (training)")
            && feedback.contains("its training ended early: failed: killed by signal 9"),
        "{feedback}"
    );
    let o = anybipe(&[
        "design",
        "--previous",
        first.as_str(),
        "--trained",
        run.as_str(),
        "--best",
        "nobody",
        "--out",
        tmp("cli_design_bad").as_str(),
    ]);
    assert!(
        !o.status.success() && text(&o).contains("--best nobody: no such candidate"),
        "{}",
        text(&o)
    );
}

const WALK: &str = "crates/module3_evaluation/eval/tests/fixtures/pointfoot_walk.onnx";

/// (seconds, width, height) of a video as ffprobe reads it back.
fn probe_video(video: &Path) -> (f64, u32, u32) {
    let o = Command::new("ffprobe")
        .args(["-v", "error", "-select_streams", "v:0"])
        .args(["-show_entries", "stream=width,height:format=duration"])
        .args(["-of", "csv=p=0:s=x"])
        .arg(video)
        .output()
        .expect("ffprobe (scripts/setup-video.sh installs ffmpeg)");
    let out = String::from_utf8_lossy(&o.stdout).to_string();
    let mut lines = out.lines();
    let size: Vec<u32> = lines
        .next()
        .unwrap_or_default()
        .split('x')
        .filter_map(|v| v.trim().parse().ok())
        .collect();
    let seconds: f64 = lines
        .next()
        .unwrap_or_default()
        .trim()
        .parse()
        .unwrap_or(0.0);
    assert_eq!(size.len(), 2, "ffprobe said: {out}");
    (seconds, size[0], size[1])
}

#[test]
fn eval_video_and_render_make_videos_of_a_twin_run() {
    let out = tmp("cli_eval_video");
    std::fs::create_dir_all(&out).unwrap();
    let clean = format!("{CORPUS}/runnable_clean.rs");
    // The mild twin the fixture walks in, for 12 s.
    let task = Path::new(&out).join("task.toml");
    let mild = std::fs::read_to_string(
        repo().join("crates/module3_evaluation/eval/tests/fixtures/mild_twin.toml"),
    )
    .unwrap();
    let schedule = "schedule = [{ duration_s = 12.0, command = [1.0, 0.0, 0.0] }]\n";
    std::fs::write(&task, pointfoot_task_with() + "\n" + &mild + schedule).unwrap();
    let task = task.to_str().unwrap();
    // With a reward file: the evaluation loads candidate code in a child, the video is made here.
    let o = anybipe(&[
        "eval",
        WALK,
        "--task",
        task,
        "--reward",
        clean.as_str(),
        "--video",
        "--out",
        out.as_str(),
    ]);
    let t = text(&o);
    assert!(o.status.success(), "{t}");
    assert!(
        t.contains("sandbox entered") && t.contains("verdict: "),
        "{t}"
    );
    assert!(
        t.contains("video: ") && t.contains("250 frames, 10.0 s at 25 fps, 480x360"),
        "{t}"
    );
    let video = Path::new(&out).join("twin_flat.webm");
    let (seconds, w, h) = probe_video(&video);
    assert_eq!((w, h), (480, 360));
    assert!((seconds - 10.0).abs() < 0.1, "{seconds}");
    let record: serde_json::Value =
        serde_json::from_slice(&std::fs::read(Path::new(&out).join("twin_flat.json")).unwrap())
            .unwrap();
    assert_eq!(record["base_pose"], "sim");
    assert_eq!(record["commanded_vx"], 1.0);
    assert!(record["tracked_vx"].as_f64().unwrap() > 0.5, "{record}");
    // Any log, any span and size.
    let log = format!("{out}/twin_flat.mcap");
    let short = format!("{out}/middle.webm");
    let o = anybipe(&[
        "render",
        log.as_str(),
        "--task",
        task,
        "--start",
        "5",
        "--seconds",
        "2",
        "--width",
        "160",
        "--height",
        "120",
        "--out",
        short.as_str(),
    ]);
    let t = text(&o);
    assert!(o.status.success(), "{t}");
    assert!(t.contains("50 frames, 2.0 s at 25 fps, 160x120"), "{t}");
    assert_eq!(probe_video(Path::new(&short)).1, 160);
    // A log that is not one is refused by name.
    let o = anybipe(&["render", clean.as_str()]);
    assert!(
        !o.status.success() && text(&o).contains("runnable_clean.rs"),
        "{}",
        text(&o)
    );
}

#[test]
fn eval_runs_the_twin_with_a_compiled_reward_and_writes_table_2() {
    let out = tmp("cli_eval");
    let clean = format!("{CORPUS}/runnable_clean.rs");
    let o = anybipe(&[
        "eval",
        WALK,
        "--reward",
        clean.as_str(),
        "--out",
        out.as_str(),
    ]);
    let t = text(&o);
    assert!(o.status.success(), "{t}");
    assert!(
        t.contains("sandbox entered")
            && t.contains("| term | training | twin:flat |")
            && t.contains("SA twin:flat:")
            && t.contains("verdict: "),
        "{t}"
    );
    // The fixture folder has the training run's reflection: the training column is filled for
    // the monitor terms (the candidate's own terms were not trained).
    assert!(t.contains("| gt_survival | 0.9450 |"), "{t}");
    for f in [
        "evaluation.json",
        "table2.md",
        "feedback.md",
        "twin_flat.mcap",
    ] {
        assert!(Path::new(&out).join(f).is_file(), "{f}");
    }
    // A second evaluation into the same folder keeps the first unless told otherwise.
    let o = anybipe(&["eval", WALK, "--out", out.as_str()]);
    assert!(
        !o.status.success() && text(&o).contains("already holds an evaluation"),
        "{}",
        text(&o)
    );
    // The sweep: one world per deployment difference.
    let sweep = format!("{out}/sweep");
    let o = anybipe(&["eval", WALK, "--sweep", "--out", sweep.as_str()]);
    let t = text(&o);
    assert!(o.status.success(), "{t}");
    assert!(
        t.contains("| none | 40.00 of 40 |") && t.contains("| latency |") && t.contains("| all |"),
        "{t}"
    );
    assert!(Path::new(&sweep).join("sweep.md").is_file());
    let o = anybipe(&["eval", WALK, "--sweep", "--out", sweep.as_str()]);
    assert!(
        !o.status.success() && text(&o).contains("already holds a sweep"),
        "{}",
        text(&o)
    );
    // The twin's own log evaluates as a deployment log (no policy).
    let log = format!("{out}/twin_flat.mcap");
    let o = anybipe(&[
        "eval",
        "--log",
        log.as_str(),
        "--out",
        &format!("{out}/again"),
    ]);
    let t = text(&o);
    assert!(o.status.success(), "{t}");
    assert!(
        t.contains("| term | training | twin:flat:twin_flat |"),
        "{t}"
    );
}

#[test]
fn eval_refuses_missing_input_by_name() {
    let o = anybipe(&["eval"]);
    assert!(!o.status.success());
    assert!(text(&o).contains("nothing to evaluate"), "{}", text(&o));
    let out = tmp("cli_eval_bad");
    let o = anybipe(&["eval", "--log", "no/such/run.mcap", "--out", out.as_str()]);
    let t = text(&o);
    assert!(!o.status.success());
    assert!(t.contains("no/such/run.mcap"), "{t}");
    let o = anybipe(&["eval", "tasks/pointfoot_flat.toml", "--out", out.as_str()]);
    let t = text(&o);
    assert!(
        !o.status.success() && t.contains("pointfoot_flat.toml"),
        "{t}"
    );
}

/// The candidates' records of a run's manifest, without the run's own paths.
fn manifest_records(dir: &str) -> Vec<serde_json::Value> {
    let m: serde_json::Value =
        serde_json::from_slice(&std::fs::read(Path::new(dir).join("manifest.json")).unwrap())
            .unwrap();
    m["iterations"]
        .as_array()
        .unwrap()
        .iter()
        .map(|it| {
            serde_json::json!([
                it["candidates"],
                it["best"],
                it["best_safe"],
                it["success_rate"]
            ])
        })
        .collect()
}

const RUN: [&str; 10] = [
    "--iterations",
    "2",
    "--k",
    "2",
    "--train-iterations",
    "4",
    "--reference-iterations",
    "6",
    "--envs",
    "8",
];

#[test]
fn run_performs_the_loop_and_resumes_after_kill_9_at_any_point() {
    let whole = tmp("cli_run_whole");
    let mut args = vec!["run", "--out", whole.as_str()];
    args.extend(RUN);
    let o = anybipe(&args);
    let t = text(&o);
    assert!(o.status.success(), "{t}");
    assert!(
        t.contains("iteration 0: design round")
            && t.contains("twin evaluation and SA of")
            && t.contains("iteration 1: SR"),
        "{t}"
    );
    // The second iteration's prompt carries the first's training and evaluation feedback.
    let fb = std::fs::read_to_string(Path::new(&whole).join("iter_1/design/prompts/feedback.md"))
        .unwrap();
    assert!(
        fb.contains("Homomorphic evaluation") && fb.contains("Safety check SA"),
        "{fb}"
    );
    // The first iteration's prompt carries R_ref's training and evaluation (the loop trained it
    // first, evaluated its policy in the twin, and recorded it in the manifest).
    let fb = std::fs::read_to_string(Path::new(&whole).join("iter_0/design/prompts/feedback.md"))
        .unwrap();
    assert!(
        fb.contains("Homomorphic evaluation") && fb.contains("pub fn "),
        "{fb}"
    );
    let m: serde_json::Value =
        serde_json::from_slice(&std::fs::read(Path::new(&whole).join("manifest.json")).unwrap())
            .unwrap();
    // A 6-iteration policy does not walk: R_ref trained with --until-walks, its policy checked
    // in the twin every sixth of its length, up to half as long again, then evaluated.
    assert_eq!(m["reference"]["trained_to"], 9, "{m}");
    for it in 1..=9 {
        let e = Path::new(&whole).join(format!("reference/walk_checks/eval_{it}/evaluation.json"));
        assert!(e.is_file(), "{}", e.display());
    }
    assert!(
        Path::new(&whole)
            .join("reference/eval_9/evaluation.json")
            .is_file()
    );
    assert!(!Path::new(&whole).join("reference/walked.json").exists());
    assert!(
        t.contains("reference reward: training until its policy walks in the twin (checked every 1 iterations), at most to iteration 9"),
        "{t}"
    );
    assert!(m["reference"]["light"].is_string(), "{m}");
    let want = manifest_records(&whole);
    assert_eq!(want.len(), 2);
    // A second run into the same folder is refused; --resume of a finished run does nothing new.
    let o = anybipe(&args);
    assert!(
        !o.status.success() && text(&o).contains("already holds a run"),
        "{}",
        text(&o)
    );
    let o = anybipe(&["run", "--resume", whole.as_str()]);
    assert!(o.status.success(), "{}", text(&o));
    assert_eq!(manifest_records(&whole), want);
    // Killed while iteration 0 trains, and while iteration 1 runs: the resumed runs end where the
    // uninterrupted one did.
    for (k, marker) in [
        "reference/walk_checks/eval_6",
        "iter_0/train",
        "iter_1/design",
    ]
    .iter()
    .enumerate()
    {
        let out = tmp(&format!("cli_run_killed{k}"));
        let mut child = Command::new(env!("CARGO_BIN_EXE_anybipe"))
            .args(["run", "--out", out.as_str()])
            .args(RUN)
            .current_dir(repo())
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .spawn()
            .unwrap();
        let start = std::time::Instant::now();
        while !Path::new(&out).join(marker).exists() && start.elapsed().as_secs() < 120 {
            std::thread::sleep(std::time::Duration::from_millis(20));
        }
        assert!(
            Path::new(&out).join(marker).exists(),
            "the run reached {marker}"
        );
        child.kill().unwrap(); // SIGKILL
        child.wait().unwrap();
        let o = anybipe(&["run", "--resume", out.as_str()]);
        assert!(o.status.success(), "{}", text(&o));
        assert_eq!(
            manifest_records(&out),
            want,
            "resumed after a kill at {marker}"
        );
    }
}

/// A headless Chromium (scripts/setup-chromium.sh installs Debian's package).
/// The shipped point-foot task with its robot file's path made absolute (to be written elsewhere
/// with more sections appended).
fn pointfoot_task_with() -> String {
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

fn chromium() -> String {
    for c in ["chromium", "chromium-browser"] {
        if Command::new("sh")
            .args(["-c", &format!("command -v {c}")])
            .output()
            .is_ok_and(|o| o.status.success())
        {
            return c.to_string();
        }
    }
    panic!("the report test needs a headless Chromium: run scripts/setup-chromium.sh");
}

#[test]
fn run_trains_r_ref_under_the_users_reference_deploys_what_passed_sa_and_reports_it_in_chromium() {
    let dir = tmp("cli_run_reference");
    std::fs::create_dir_all(&dir).unwrap();
    let task = Path::new(&dir).join("task.toml");
    // A short twin schedule (a freshly started policy stands that long), every candidate
    // evaluated, and a deployment hook whose "robot" repeats the twin's run: the twin log.
    // The hook is given the twin's verdict (what `anybipe deploy --evaluation` checks).
    let hook = r#"test -f "$ANYBIPE_EVALUATION/evaluation.json" && cp "$(dirname "$ANYBIPE_LOG")/../twin_flat.mcap" "$ANYBIPE_LOG" && echo "$ANYBIPE_CANDIDATE" >> "$(dirname "$ANYBIPE_TASK")/deployed""#;
    let toml = pointfoot_task_with()
        + &format!(
            "\n[loop]\nreference_first = true\nreference = \"pd\"\niterations = 1\nk = 2\nc_bs = 1.0\ntrain_iterations = 4\nreference_iterations = 4\nreference_until_walks = false\nenvs = 8\ndeploy_hook = '''{hook}'''\n\n[twin]\nschedule = [{{ duration_s = 0.2, command = [0.0, 0.0, 0.0] }}]\n"
        );
    std::fs::write(&task, toml).unwrap();
    let out = format!("{dir}/run");
    let o = anybipe(&["run", task.to_str().unwrap(), "--out", out.as_str()]);
    let t = text(&o);
    assert!(o.status.success(), "{t}");
    assert!(
        t.contains("reference reward: training to iteration 4"),
        "{t}"
    );
    assert!(Path::new(&out).join("reference/policy.onnx").is_file());
    // The user's reference pulls R_ref's training; R_ref's policy then pulls the candidates'.
    let log =
        std::fs::read_to_string(Path::new(&out).join("logs/train_reference/stdout.log")).unwrap();
    assert!(
        log.contains("reference: PD stand-and-balance controller"),
        "{log}"
    );
    let log =
        std::fs::read_to_string(Path::new(&out).join("iter_0/logs/train_offline00/stdout.log"))
            .unwrap();
    assert!(
        log.contains("reference: ONNX policy") && log.contains("reference/policy.onnx"),
        "{log}"
    );
    // Only candidates that passed SA in the twin went to the "robot", and their evaluation
    // has a reality column.
    let m: serde_json::Value =
        serde_json::from_slice(&std::fs::read(Path::new(&out).join("manifest.json")).unwrap())
            .unwrap();
    let deployed = std::fs::read_to_string(Path::new(&dir).join("deployed")).unwrap_or_default();
    let mut passed = 0;
    for c in m["iterations"][0]["candidates"].as_array().unwrap() {
        let name = c["name"].as_str().unwrap();
        let reality = c["reality"].as_str().unwrap_or("");
        if deployed.lines().any(|l| l == name) {
            passed += 1;
            assert_eq!(reality, "1 real-robot log(s) evaluated", "{c}");
            let table = std::fs::read_to_string(
                Path::new(&out).join(format!("iter_0/eval/{name}/table2.md")),
            )
            .unwrap();
            // The reality column is named after the log (here a copy of a twin log: deploy.mcap).
            assert!(table.contains(":deploy |"), "{table}");
        } else {
            assert_eq!(reality, "not deployed: failed SA in the twin", "{c}");
            assert_eq!(c["light"], "red", "{c}");
        }
    }
    assert!(passed > 0, "no candidate stood 0.2 s in the twin: {m}");
    // The run's best comes with the evaluation of its very file, for `anybipe deploy`.
    let best = Path::new(&out).join("best");
    let e: serde_json::Value =
        serde_json::from_slice(&std::fs::read(best.join("evaluation.json")).unwrap()).unwrap();
    assert_eq!(
        e["policy_sha256"],
        sha256sum(&best.join("policy.onnx")),
        "{e}"
    );
    // Nothing crashed: the record the next design round would get is empty.
    let failures: serde_json::Value = serde_json::from_slice(
        &std::fs::read(Path::new(&out).join("iter_0/training_failures.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(failures, serde_json::json!([]));
    // The report: the terminal summary, and the page as Chromium builds it.
    let o = anybipe(&["report", out.as_str()]);
    let t = text(&o);
    assert!(o.status.success(), "{t}");
    assert!(
        t.contains("E_train max (mean)")
            && t.contains("human-engineered reward: E_train 0.")
            && t.contains("trained first in this run, 4 iterations; SA "),
        "{t}"
    );
    let page = Path::new(&out).join("report.html");
    let dom = Command::new(chromium())
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--dump-dom",
            &format!("file://{}", page.display()),
        ])
        .output()
        .unwrap();
    let dom = String::from_utf8_lossy(&dom.stdout).to_string();
    for id in [
        "table5",
        "candidates",
        "table2",
        "curves",
        "supervisor",
        "costs",
        "tokens",
        "code",
    ] {
        assert!(
            dom.contains(&format!("id=\"{id}\"")),
            "{id} missing from the DOM"
        );
    }
    // Two candidates and R_ref as curves; a candidate row per candidate with its SA light.
    assert_eq!(dom.matches("<polyline").count(), 3, "{dom}");
    assert!(dom.matches("class=\"light ").count() >= 2, "{dom}");
    assert!(dom.contains("human-engineered reward (R_ref)") && dom.contains("pub fn "));
    for stage in [
        "<td>design</td>",
        "<td>train</td>",
        "<td>eval</td>",
        "<td>render</td>",
        "<td>deploy</td>",
    ] {
        assert!(dom.contains(stage), "{stage} missing from the costs");
    }
    // Videos: one per evaluated policy (R_ref and every candidate of the top share) and per
    // real-robot log, the shown policy's at the top, all referenced relatively from the run folder.
    let evaluated = m["iterations"][0]["candidates"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|c| c["light"].is_string())
        .count();
    let srcs: Vec<String> = dom
        .split("<video src=\"")
        .skip(1)
        .map(|s| s.split('"').next().unwrap().to_string())
        .collect();
    assert!(
        dom.contains("id=\"best-video\"") && dom.contains("id=\"videos\""),
        "{dom}"
    );
    // The shown policy's, R_ref's, one per evaluated candidate, one per deployment log.
    assert_eq!(srcs.len(), 1 + 1 + evaluated + passed, "{srcs:?}");
    assert!(
        srcs.iter()
            .all(|s| !s.starts_with('/') && s.ends_with(".webm"))
    );
    assert_eq!(
        srcs.iter()
            .filter(|s| s.ends_with("/reality/deploy.webm"))
            .count(),
        passed,
        "{srcs:?}"
    );
    assert!(
        srcs.contains(&"reference/eval_4/twin_flat.webm".to_string()),
        "{srcs:?}"
    );
    // Chromium decodes each: a page beside the report loads them and writes what it read back.
    let probe = Path::new(&out).join("probe.html");
    let list = srcs
        .iter()
        .map(|s| format!("\"{s}\""))
        .collect::<Vec<_>>()
        .join(",");
    std::fs::write(
        &probe,
        format!(
            "<!DOCTYPE html><html><body><div id=\"out\"></div><script>\
             for (const s of [{list}]) {{ const v = document.createElement('video'); v.muted = true; v.preload = 'auto';\
             const say = (c, t) => {{ const p = document.createElement('p'); p.className = c; p.textContent = t; document.getElementById('out').appendChild(p); }};\
             v.addEventListener('loadeddata', () => say('decoded', s + ' ' + v.duration.toFixed(2) + ' ' + v.videoWidth + 'x' + v.videoHeight));\
             v.addEventListener('error', () => say('failed', s));\
             v.src = s; document.body.appendChild(v); }}</script></body></html>"
        ),
    )
    .unwrap();
    let read = Command::new(chromium())
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--virtual-time-budget=10000",
            "--dump-dom",
            &format!("file://{}", probe.display()),
        ])
        .output()
        .unwrap();
    let read = String::from_utf8_lossy(&read.stdout).to_string();
    let decoded: Vec<&str> = read
        .split("<p class=\"decoded\">")
        .skip(1)
        .map(|s| s.split('<').next().unwrap())
        .collect();
    assert_eq!(
        decoded.len(),
        srcs.len(),
        "decoded: {decoded:?}; page: {read}"
    );
    for d in decoded {
        // A 0.2 s twin run at 25 fps, 480x360.
        assert!(d.ends_with(" 0.20 480x360"), "{d}");
    }
}

/// A file's SHA-256 as coreutils' `sha256sum` computes it (a check independent of ours).
fn sha256sum(path: &Path) -> String {
    let o = Command::new("sha256sum").arg(path).output().unwrap();
    assert!(o.status.success(), "{}", text(&o));
    String::from_utf8(o.stdout).unwrap()[..64].to_string()
}

/// The channels of an MCAP file as Foxglove's Python reader sees them (`read_mcap.py`).
fn read_mcap(log: &str) -> serde_json::Value {
    let read = Command::new(repo().join(".venv-mcap/bin/python"))
        .arg(repo().join("crates/module3_evaluation/eval/tests/read_mcap.py"))
        .arg(log)
        .output()
        .unwrap();
    assert!(read.status.success(), "{}", text(&read));
    serde_json::from_slice(&read.stdout).unwrap()
}

/// The main deploy test's approval: refusals before anything runs; returns the evaluation folder,
/// its light made yellow, under which the deployment may run.
fn approved_evaluation(out: &str, log: &str) -> String {
    let deploy = |extra: &[&str]| {
        let mut args = vec!["deploy", WALK, "--duration", "1", "--log", log];
        args.extend_from_slice(extra);
        anybipe(&args)
    };
    // Nothing says SA approved it: refused, and nothing ran.
    let o = deploy(&[]);
    let t = text(&o);
    assert!(
        !o.status.success()
            && t.contains("not approved for a robot: no evaluation at")
            && t.contains("--unapproved"),
        "{t}"
    );
    assert!(!Path::new(log).exists(), "{t}");
    // Its evaluation (a short twin run) records the file's SHA-256, as coreutils computes it.
    std::fs::create_dir_all(out).unwrap();
    let task = format!("{out}/task.toml");
    std::fs::write(
        &task,
        pointfoot_task_with()
            + "\n[twin]\nschedule = [{ duration_s = 1.0, command = [0.5, 0.0, 0.0] }]\n",
    )
    .unwrap();
    let ev = format!("{out}/ev");
    let o = anybipe(&["eval", WALK, "--task", &task, "--out", &ev]);
    assert!(o.status.success(), "{}", text(&o));
    let file = format!("{ev}/evaluation.json");
    let mut e: serde_json::Value = serde_json::from_slice(&std::fs::read(&file).unwrap()).unwrap();
    assert_eq!(e["policy_sha256"], sha256sum(&repo().join(WALK)), "{e}");
    // The verdict decides; the hash ties it to this file. (The lights are set here: what is
    // tested is the gate, SA has its own tests.)
    let set = |e: &mut serde_json::Value, light: &str, hash: Option<&str>| {
        for w in e["twin"].as_array_mut().unwrap() {
            w["verdict"]["light"] = light.into();
            w["verdict"]["checks"][0]["status"] = "failed".into();
            w["verdict"]["checks"][0]["detail"] = "the knee went past its limit".into();
        }
        if let Some(h) = hash {
            e["policy_sha256"] = h.into();
        }
        std::fs::write(&file, serde_json::to_vec(e).unwrap()).unwrap();
    };
    let real = e["policy_sha256"].as_str().unwrap().to_string();
    set(&mut e, "red", None);
    let o = deploy(&["--evaluation", &ev]);
    let t = text(&o);
    assert!(
        !o.status.success()
            && t.contains("SA is red")
            && t.contains("the knee went past its limit"),
        "{t}"
    );
    set(&mut e, "yellow", Some(&"0".repeat(64)));
    let o = deploy(&["--evaluation", &ev]);
    let t = text(&o);
    assert!(
        !o.status.success() && t.contains("is the evaluation of another policy file"),
        "{t}"
    );
    assert!(!Path::new(log).exists(), "{t}");
    set(&mut e, "yellow", Some(&real));
    ev
}

#[test]
fn deploy_on_the_sim_robot_writes_a_log_that_eval_evaluates() {
    let out = tmp("cli_deploy");
    let log = format!("{out}/run.mcap");
    let ev = approved_evaluation(&out, &log);
    let o = anybipe(&[
        "deploy",
        WALK,
        "--evaluation",
        &ev,
        "--robot",
        "sim",
        "--duration",
        "5",
        "--log",
        log.as_str(),
    ]);
    let t = text(&o);
    assert!(o.status.success(), "{t}");
    assert!(t.contains("approved: SA yellow"), "{t}");
    assert!(
        t.contains("wait_state -> damping")
            && t.contains("ramp -> policy")
            && t.contains("ended as planned (damping)")
            && t.contains("jitter median"),
        "{t}"
    );
    // The log carries the robot in 3-D (posed from what it measured), as Foxglove's own
    // reader sees it: one scene, one set of transforms per control step.
    let setup = Command::new(repo().join("scripts/setup-mcap-reader.sh"))
        .output()
        .unwrap();
    assert!(setup.status.success(), "{}", text(&setup));
    let found = read_mcap(&log);
    assert_eq!(found["/tf"]["schema"], "foxglove.FrameTransforms");
    assert_eq!(found["/anybipe/scene"]["count"], 1);
    assert_eq!(
        found["/tf"]["count"], found["/anybipe/state"]["count"],
        "{found}"
    );
    // The log keeps the policy's hash and the verdict it ran under.
    let rec = &found["/anybipe/meta"]["first"]["policy"];
    assert_eq!(rec["light"], "yellow", "{found}");
    assert_eq!(rec["sha256"].as_str().map(str::len), Some(64), "{found}");
    assert!(rec.get("unapproved").is_none_or(|u| u.is_null()), "{found}");
    // `--unapproved` runs a policy nothing approved, loudly, and the log says so.
    let bench = format!("{out}/bench.mcap");
    let o = anybipe(&[
        "deploy",
        WALK,
        "--unapproved",
        "--duration",
        "1",
        "--log",
        &bench,
    ]);
    let t = text(&o);
    assert!(
        o.status.success() && t.contains("WARNING: UNAPPROVED policy"),
        "{t}"
    );
    let found = read_mcap(&bench);
    let why = found["/anybipe/meta"]["first"]["policy"]["unapproved"].as_str();
    assert!(
        why.is_some_and(|w| w.contains("no evaluation at")),
        "{found}"
    );
    let ev = format!("{out}/eval");
    let o = anybipe(&["eval", "--log", log.as_str(), "--out", ev.as_str()]);
    let t = text(&o);
    assert!(o.status.success(), "{t}");
    assert!(t.contains("deploy:sim") && t.contains("verdict: "), "{t}");
    // And it renders from the estimated pose.
    let video = format!("{out}/run.webm");
    let o = anybipe(&[
        "render",
        log.as_str(),
        "--seconds",
        "1",
        "--out",
        video.as_str(),
    ]);
    let t = text(&o);
    assert!(
        o.status.success() && t.contains("(base pose: estimate)"),
        "{t}"
    );
    // A robot this build cannot drive is named.
    let o = anybipe(&[
        "deploy",
        WALK,
        "--unapproved",
        "--robot",
        "spot",
        "--log",
        log.as_str(),
    ]);
    assert!(!o.status.success() && text(&o).contains("--robot spot"));
}

#[test]
fn deploy_takes_commands_from_a_gamepad_and_the_keyboard_and_stops_when_told_or_when_they_go_silent()
 {
    use std::io::Write;
    use std::process::Stdio;
    let out = tmp("cli_deploy_live");
    std::fs::create_dir_all(&out).unwrap();
    // A gamepad: the joystick device's records through a FIFO, from this process.
    let js = format!("{out}/js0");
    assert!(Command::new("mkfifo").arg(&js).status().unwrap().success());
    let log = format!("{out}/pad.mcap");
    let child = Command::new(env!("CARGO_BIN_EXE_anybipe"))
        .args([
            "deploy",
            WALK,
            "--unapproved",
            "--commands",
            "gamepad",
            "--gamepad",
            &js,
        ])
        .args(["--duration", "30", "--log", &log])
        .current_dir(repo())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let record = |kind: u8, number: u8, value: i16| {
        let mut b = [0u8; 8];
        b[4..6].copy_from_slice(&value.to_ne_bytes());
        b[6] = kind;
        b[7] = number;
        b
    };
    let mut pad = std::fs::OpenOptions::new().write(true).open(&js).unwrap();
    // Left stick half up: forward. Then, with the policy driving, button B.
    pad.write_all(&record(2, 1, -16384)).unwrap();
    std::thread::sleep(std::time::Duration::from_secs(7));
    pad.write_all(&record(1, 1, 1)).unwrap();
    let o = child.wait_with_output().unwrap();
    let t = text(&o);
    assert!(o.status.success(), "{t}");
    assert!(
        t.contains("ramp -> policy")
            && t.contains("policy -> stopped: operator stop (gamepad button 1)"),
        "{t}"
    );
    // The keyboard: keys on stdin, then stdin closes: the source went silent, damping.
    let log = format!("{out}/keys.mcap");
    let mut child = keyboard_deploy(&[], &log);
    child.stdin.take().unwrap().write_all(b"ww").unwrap();
    let o = child.wait_with_output().unwrap();
    let t = text(&o);
    assert!(o.status.success(), "{t}");
    assert!(
        t.contains("w/s forward")
            && t.contains("the keyboard command source went silent: the keyboard's input closed"),
        "{t}"
    );
    // Neither a schedule nor a live source: named.
    let o = anybipe(&[
        "deploy",
        WALK,
        "--unapproved",
        "--commands",
        "joystick",
        "--log",
        &log,
    ]);
    assert!(
        !o.status.success() && text(&o).contains("--commands joystick"),
        "{}",
        text(&o)
    );
}

/// `anybipe deploy` of the fixture on the sim robot for 30 s, with keys from a pipe
/// (`--commands keyboard`) and `extra` arguments, logging to `log`.
fn keyboard_deploy(extra: &[&str], log: &str) -> std::process::Child {
    use std::process::Stdio;
    Command::new(env!("CARGO_BIN_EXE_anybipe"))
        .args(["deploy", WALK, "--unapproved", "--commands", "keyboard"])
        .args(extra)
        .args(["--duration", "30", "--log", log])
        .current_dir(repo())
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

#[test]
fn deploy_with_confirmation_waits_for_the_operators_start_and_go_and_logs_every_press() {
    use std::io::Write;
    let out = tmp("cli_deploy_confirm");
    std::fs::create_dir_all(&out).unwrap();
    let log = format!("{out}/confirm.mcap");
    let mut child = keyboard_deploy(&["--confirm"], &log);
    let mut keys = child.stdin.take().unwrap();
    let mut press = |k: &[u8], then_s: u64| {
        keys.write_all(k).unwrap();
        keys.flush().unwrap();
        std::thread::sleep(std::time::Duration::from_secs(then_s));
    };
    // Long in damping; a "go" there is not taken; then start, the ramp (3 s), the held
    // pose; go; a little of the policy; the space key.
    std::thread::sleep(std::time::Duration::from_secs(3));
    press(b"g", 1);
    press(b"r", 6);
    press(b"g", 2);
    press(b" ", 0);
    let o = child.wait_with_output().unwrap();
    let t = text(&o);
    assert!(o.status.success(), "{t}");
    let at = |s: &str| t.find(s).unwrap_or_else(|| panic!("no `{s}` in: {t}"));
    assert!(t.contains("operator confirms each step"), "{t}");
    assert!(
        t.contains("press: go (the g key) not taken in damping"),
        "{t}"
    );
    assert!(
        at("press: start (the r key)") < at("press: go (the g key)\n"),
        "{t}"
    );
    assert!(
        at("damping -> ramp") < at("ramp -> hold") && at("ramp -> hold") < at("hold -> policy"),
        "{t}"
    );
    assert!(t.contains("operator stop (the space key)"), "{t}");
    // Damping lasted until the start press (at about 4 s), not damping_s (0.5 s).
    let line = t.lines().find(|l| l.contains("damping -> ramp")).unwrap();
    let secs: f64 = line[1..line.find(" s]").unwrap()].trim().parse().unwrap();
    assert!(secs > 3.0, "{line}");
    // Every press is an event of the log, in order, and the log still evaluates.
    let read = anybipe_eval::tracker::Log::read(Path::new(&log)).unwrap();
    let presses: Vec<&str> = read
        .events
        .iter()
        .filter(|e| e.kind == anybipe_eval::tracker::EventKind::Press)
        .map(|e| e.note.as_str())
        .collect();
    assert_eq!(
        presses,
        [
            "go (the g key) not taken in damping",
            "start (the r key)",
            "go (the g key)"
        ]
    );
    let ev = format!("{out}/ev");
    let o = anybipe(&["eval", "--log", &log, "--out", &ev]);
    assert!(o.status.success(), "{}", text(&o));
}

/// Starts the one-node Slurm cluster and writes, in a fresh folder `name`, a point-foot task whose
/// one-iteration loop runs on it (`loop_keys` and `slurm_keys` added to `[loop]` and
/// `[loop.slurm]`); returns the folder and the task file.
fn slurm_task(name: &str, loop_keys: &str, slurm_keys: &str) -> (String, PathBuf) {
    let up = Command::new(repo().join("scripts/setup-slurm.sh"))
        .output()
        .unwrap();
    assert!(
        up.status.success(),
        "Slurm could not be started: {}",
        text(&up)
    );
    // The daemons it may have started must not keep its lock: the next caller (the other Slurm
    // test, a second CI run) would wait on it for ever. A parallel caller holds it for seconds.
    let lock = Command::new("flock")
        .args(["-w", "120", "/tmp/anybipe-setup-slurm.lock", "true"])
        .output()
        .unwrap();
    assert!(
        lock.status.success(),
        "setup-slurm.sh left its lock held (by a daemon it started?): {}",
        text(&lock)
    );
    let dir = tmp(name);
    std::fs::create_dir_all(&dir).unwrap();
    let task = Path::new(&dir).join("task.toml");
    let toml = pointfoot_task_with()
        + "\n[loop]\nscheduler = \"slurm\"\nreference_first = false\niterations = 1\nenvs = 8\n"
        + loop_keys
        + "\n[loop.slurm]\npoll_s = 0.5\nmem_per_cpu_mb = 1024\n"
        + slurm_keys
        + "\n[twin]\nschedule = [{ duration_s = 0.2, command = [0.0, 0.0, 0.0] }]\n";
    std::fs::write(&task, toml).unwrap();
    (dir, task)
}

#[test]
fn run_on_a_slurm_cluster_submits_every_stage_as_a_batch_job_and_leaves_none_behind() {
    let (dir, task) = slurm_task(
        "cli_run_slurm",
        "k = 2\nc_bs = 0.5\ntrain_iterations = 4\n",
        "max_jobs = 2\n",
    );
    let out = format!("{dir}/run");
    let o = anybipe(&["run", task.to_str().unwrap(), "--out", out.as_str()]);
    let t = text(&o);
    assert!(o.status.success(), "{t}");
    assert!(
        t.contains("scheduler: Slurm") && t.contains("the probe job waited"),
        "{t}"
    );
    let run = Path::new(&out);
    // Every stage job went through sbatch: its batch script and its exit status are beside its logs.
    for job in [
        "iter_0/logs/design",
        "iter_0/logs/train_offline00",
        "iter_0/logs/train_offline01",
    ] {
        let d = run.join(job);
        assert!(d.join("job.sbatch").is_file(), "{}", d.display());
        assert_eq!(
            std::fs::read_to_string(d.join("exit_status"))
                .unwrap()
                .trim(),
            "code 0",
            "{job}"
        );
    }
    let costs: serde_json::Value =
        serde_json::from_slice(&std::fs::read(run.join("costs.json")).unwrap()).unwrap();
    let stages: Vec<&str> = costs["jobs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|j| j["stage"].as_str().unwrap())
        .collect();
    assert!(
        stages.contains(&"design") && stages.contains(&"train") && stages.contains(&"eval"),
        "{stages:?}"
    );
    // Nothing is left in the queue for a resume to adopt, and the report was written.
    let left: serde_json::Value =
        serde_json::from_slice(&std::fs::read(run.join("slurm_jobs.json")).unwrap()).unwrap();
    assert_eq!(left["jobs"].as_array().unwrap().len(), 0, "{left}");
    assert!(run.join("report.html").is_file());
}

#[test]
fn resume_after_a_kill_9_on_slurm_adopts_the_running_training_instead_of_submitting_it_again() {
    // One candidate, trained long enough (tens of seconds) to be killed in the middle.
    let (dir, task) = slurm_task(
        "cli_run_slurm_resume",
        "k = 1\nc_bs = 1.0\ntrain_iterations = 300\nsupervisor = \"fixed\"\nrungs = 1\n",
        "",
    );
    let out = format!("{dir}/run");
    let mut loop_ = Command::new(env!("CARGO_BIN_EXE_anybipe"))
        .args(["run", task.to_str().unwrap(), "--out", &out])
        .current_dir(repo())
        .stdout(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let run = Path::new(&out);
    let ledger = run.join("slurm_jobs.json");
    let t0 = std::time::Instant::now();
    // Wait until the training's job runs and has written progress.
    let id = loop {
        assert!(t0.elapsed().as_secs() < 300, "the training never ran");
        std::thread::sleep(std::time::Duration::from_millis(200));
        let Some(jobs) = std::fs::read(&ledger)
            .ok()
            .and_then(|b| serde_json::from_slice::<serde_json::Value>(&b).ok())
        else {
            continue;
        };
        let train = jobs["jobs"]
            .as_array()
            .unwrap()
            .iter()
            .find(|j| j["name"].as_str().unwrap().starts_with("train_"))
            .cloned();
        let progressed =
            std::fs::read_to_string(run.join("iter_0/logs/train_offline00/stdout.log"))
                .is_ok_and(|l| l.contains("iteration"));
        if let (Some(j), true) = (train, progressed) {
            break j["slurm_id"].as_u64().unwrap();
        }
    };
    // kill -9: the loop cannot cancel anything on its way out.
    loop_.kill().unwrap();
    loop_.wait().unwrap();
    let state = Command::new("scontrol")
        .args(["show", "job", "-o", &id.to_string()])
        .output()
        .unwrap();
    assert!(
        String::from_utf8_lossy(&state.stdout).contains("JobState=RUNNING"),
        "the killed loop's training runs on: {}",
        text(&state)
    );
    let o = anybipe(&["run", "--resume", &out]);
    let t = text(&o);
    assert!(o.status.success(), "{t}");
    assert!(
        t.contains(&format!(
            "adopted 1 Slurm job(s) of the earlier loop instead of submitting them again: [{id}]"
        )),
        "{t}"
    );
    // The adopted training ran once, to its end, and the loop went on from it.
    assert_eq!(
        std::fs::read_to_string(run.join("iter_0/logs/train_offline00/exit_status"))
            .unwrap()
            .trim(),
        "code 0"
    );
    assert!(
        run.join("iter_0/train/offline00/policy.onnx").is_file() || run.join("best").is_dir(),
        "{t}"
    );
    let left: serde_json::Value = serde_json::from_slice(&std::fs::read(&ledger).unwrap()).unwrap();
    assert_eq!(left["jobs"].as_array().unwrap().len(), 0, "{left}");
}

#[test]
fn init_onboards_a_vendor_model_that_checks_and_trains_with_the_generic_reward() {
    let dir = PathBuf::from(tmp("cli_init"));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(dir.join("vendor")).unwrap();
    let model = dir.join("vendor/biped.xml");
    std::fs::copy(
        repo().join("crates/core/sim/tests/fixtures/onboard_biped.xml"),
        &model,
    )
    .unwrap();
    let out = dir.join("robots/biped");
    let args = [
        "init",
        model.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ];
    let o = anybipe(&args);
    let t = text(&o);
    assert!(o.status.success(), "{t}");
    assert!(
        t.contains("l_hip_pitch")
            && t.contains("joint actuatorfrcrange")
            && t.contains("feet      l_foot, r_foot (point feet)")
            && t.contains("locked    waist, l_shoulder, r_shoulder")
            && t.contains("confirm:"),
        "{t}"
    );
    let task = out.join("biped_flat.toml");
    let o = anybipe(&["check", task.to_str().unwrap()]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(
        text(&o).contains("(10 physics steps of 0.0020 s)"),
        "{}",
        text(&o)
    );
    let run = dir.join("run");
    let o = anybipe(&[
        "train",
        "--task",
        task.to_str().unwrap(),
        "--reward",
        "reference",
        "--iterations",
        "2",
        "--envs",
        "8",
        "--threads",
        "1",
        "--out",
        run.to_str().unwrap(),
    ]);
    let t = text(&o);
    assert!(o.status.success(), "{t}");
    assert!(
        t.contains("the generic point-foot reward (rewards/generic_point.rs)"),
        "{t}"
    );
    assert!(run.join("policy.onnx").is_file(), "{t}");
    // Once written, the files are kept unless --force.
    let o = anybipe(&args);
    assert!(!o.status.success());
    assert!(
        text(&o).contains("robot.toml already exists (give --force"),
        "{}",
        text(&o)
    );
    let mut forced = args.to_vec();
    forced.push("--force");
    assert!(anybipe(&forced).status.success());
}
