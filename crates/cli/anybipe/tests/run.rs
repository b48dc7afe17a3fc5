//! The `anybipe` binary as a user runs it (real processes, real files): `anybipe run`: the loop,
//! its resume after kill -9, the user's reference, the deploy hook and the report in Chromium.
mod common;
use common::*;
use std::path::Path;
use std::process::Command;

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
