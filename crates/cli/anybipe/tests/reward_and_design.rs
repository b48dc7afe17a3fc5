//! The `anybipe` binary as a user runs it (real processes, real files): `anybipe reward check` and
//! `design`: candidates from a loopback LLM and from the offline designer, and a second round from
//! feedback.
mod common;
use common::*;
use std::path::Path;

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
fn design_starts_from_a_template_of_the_users_and_names_a_bad_one() {
    let out = tmp("cli_design_template");
    let dir = Path::new(&out);
    std::fs::create_dir_all(dir).unwrap();
    // A lab's own reward: two terms the point-foot reference does not have by these names.
    let mine = dir.join("mine.rs");
    std::fs::write(
        &mine,
        "use anybipe_state::State;\n/// Track.\npub fn go_forward(s: &State) -> f32 {\n    (-(s.commands[0] - s.base_lin_vel[0]).powi(2) / 0.25).exp()\n}\n/// Stay level.\npub fn stay_level(s: &State) -> f32 {\n    -(s.projected_gravity[0].powi(2) + s.projected_gravity[1].powi(2))\n}\n",
    )
    .unwrap();
    let round = dir.join("round");
    let o = anybipe(&[
        "design",
        "--k",
        "2",
        "--out",
        round.to_str().unwrap(),
        "--template",
        mine.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    for c in ["offline00", "offline01"] {
        let src =
            std::fs::read_to_string(round.join("candidates").join(c).join("source.rs")).unwrap();
        assert!(
            src.contains("fn go_forward_unscaled") && !src.contains("fn feet_air_time_unscaled"),
            "{src}"
        );
    }
    let system = std::fs::read_to_string(round.join("prompts/system.md")).unwrap();
    assert!(system.contains("pub fn stay_level("), "{system}");
    // A template that is not a reward is refused before any candidate, naming the file.
    let bad = dir.join("bad.rs");
    std::fs::write(
        &bad,
        "use anybipe_state::State;\npub fn f(s: &State) -> f32 { std::process::exit(1) }\n",
    )
    .unwrap();
    let o = anybipe(&[
        "design",
        "--k",
        "2",
        "--out",
        dir.join("round_bad").to_str().unwrap(),
        "--template",
        bad.to_str().unwrap(),
    ]);
    let t = text(&o);
    assert!(
        !o.status.success() && t.contains("--template") && t.contains("bad.rs"),
        "{t}"
    );
    assert!(!dir.join("round_bad/candidates").exists(), "{t}");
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
