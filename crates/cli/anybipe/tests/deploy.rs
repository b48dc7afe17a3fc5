//! The `anybipe` binary as a user runs it (real processes, real files): `anybipe deploy` on the sim
//! robot: its log, commands from a gamepad and the keyboard, the operator's confirmations.
mod common;
use common::*;
use std::path::Path;
use std::process::Command;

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
