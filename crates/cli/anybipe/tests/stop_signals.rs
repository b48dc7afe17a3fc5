//! One stop request is one request (issue 28): a training ended by `timeout`, or sent its signal
//! twice at once (to its pid and its process group), still finishes its iteration and leaves a
//! checkpoint and `policy.onnx`; only a signal after its "signal again to quit now" line ends it at
//! once, and then it says what it dropped. `anybipe deploy` takes any burst of SIGTERM as one
//! operator stop and damps. Real processes, short runs (`tasks/pointfoot_flat.toml`, 16 envs).
use std::io::{BufRead, BufReader};
use std::os::unix::process::{CommandExt, ExitStatusExt};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::mpsc::{Receiver, RecvTimeoutError};
use std::time::{Duration, Instant};

/// How many times each way of stopping is tried: `timeout`'s second copy lands in the handler
/// about 1 run in 7 (the count), so 7 runs would have caught the old behaviour.
const RUNS: usize = 7;

#[path = "../../../dev/paths.rs"]
mod paths;
use paths::repo;

fn tmp(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// The arguments of a training that would run far longer than any test.
fn train_args(out: &Path, envs: &str) -> Vec<String> {
    [
        "train",
        "--task",
        "tasks/pointfoot_flat.toml",
        "--iterations",
        "100000",
        "--envs",
        envs,
        "--threads",
        "1",
        "--out",
    ]
    .iter()
    .map(|s| s.to_string())
    .chain([out.display().to_string()])
    .collect()
}

/// Starts `anybipe train` in a process group of its own (its pid is the group's id).
fn spawn_training(out: &Path, envs: &str) -> Child {
    Command::new(env!("CARGO_BIN_EXE_anybipe"))
        .args(train_args(out, envs))
        .current_dir(repo())
        .process_group(0)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// Waits until the training finished its first iteration (its handlers are installed by then).
fn wait_started(out: &Path, child: &mut Child) {
    let progress = out.join("progress.json");
    let start = Instant::now();
    while !progress.exists() {
        assert!(child.try_wait().unwrap().is_none(), "the training ended");
        assert!(start.elapsed() < Duration::from_secs(120), "no iteration");
        std::thread::sleep(Duration::from_millis(10));
    }
}

fn send(pid: i32, signal: i32) {
    // SAFETY: kill(2) with a pid (or a process group, negative) this test started.
    assert_eq!(
        unsafe { libc::kill(pid, signal) },
        0,
        "kill({pid}, {signal})"
    );
}

/// The run ended cleanly with its final checkpoint and policy.
fn assert_kept_its_work(out: &Path, status: ExitStatus, text: &str, signal: &str) {
    assert!(status.success(), "{status}:\n{text}");
    assert!(
        text.contains(&format!("stopped by {signal} after iteration")),
        "{text}"
    );
    assert!(out.join("policy.onnx").exists(), "no policy.onnx:\n{text}");
    let last = text
        .lines()
        .find_map(|l| l.strip_prefix("checkpoint: "))
        .unwrap_or_else(|| panic!("no final checkpoint named:\n{text}"));
    assert!(Path::new(last).exists(), "{last} missing:\n{text}");
}

fn all_output(child: Child) -> (ExitStatus, String) {
    let o = child.wait_with_output().unwrap();
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    (o.status, text)
}

/// `timeout -s <signal>` signals the training and then its whole process group: two copies.
fn under_timeout(signal: &str) {
    for run in 0..RUNS {
        let out = tmp(&format!("stop_timeout_{signal}_{run}"));
        // Long enough for the training to be under way (it starts in about 0.3 s and an
        // iteration of 16 envs takes about 0.2 s on a busy core), short enough to keep it cheap.
        let child = Command::new("timeout")
            .args(["--preserve-status", "-s", signal, "1.5"])
            .arg(env!("CARGO_BIN_EXE_anybipe"))
            .args(train_args(&out, "16"))
            .current_dir(repo())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let (status, text) = all_output(child);
        assert_kept_its_work(&out, status, &text, &format!("SIG{signal}"));
    }
}

#[test]
fn a_training_under_timeout_int_keeps_its_checkpoint_and_policy() {
    under_timeout("INT");
}

#[test]
fn a_training_under_timeout_term_keeps_its_checkpoint_and_policy() {
    under_timeout("TERM");
}

#[test]
fn two_copies_of_the_signal_at_once_are_one_stop() {
    for run in 0..RUNS {
        let (signal, name) = [(libc::SIGINT, "SIGINT"), (libc::SIGTERM, "SIGTERM")][run % 2];
        let out = tmp(&format!("stop_twice_{run}"));
        let mut child = spawn_training(&out, "16");
        wait_started(&out, &mut child);
        let pid = child.id() as i32;
        // As `timeout` does: the process, then its group, microseconds apart; every third run
        // 20 ms apart (the deterministic case), the handler has surely run in between.
        send(pid, signal);
        if run % 3 == 2 {
            std::thread::sleep(Duration::from_millis(20));
        }
        send(-pid, signal);
        let (status, text) = all_output(child);
        assert_kept_its_work(&out, status, &text, name);
    }
}

/// Lines of a child's stderr, as they come (the channel closes when the child does).
fn stderr_lines(child: &mut Child) -> Receiver<String> {
    let mut stderr = BufReader::new(child.stderr.take().unwrap());
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let mut line = String::new();
        while stderr.read_line(&mut line).is_ok_and(|n| n > 0) {
            if tx.send(std::mem::take(&mut line)).is_err() {
                break;
            }
        }
    });
    rx
}

fn wait_exit(child: &mut Child, within: Duration) -> Option<ExitStatus> {
    let start = Instant::now();
    while start.elapsed() < within {
        if let Some(s) = child.try_wait().unwrap() {
            return Some(s);
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    None
}

#[test]
fn a_second_signal_after_the_message_quits_at_once_and_names_what_it_drops() {
    let out = tmp("stop_deliberate");
    // Iterations of 2 to 5 s (512 envs on one thread, idle or busy core): the stop is announced
    // (after `stop::SETTLE`, 0.25 s) long before the one under way ends.
    let mut child = spawn_training(&out, "512");
    let lines = stderr_lines(&mut child);
    wait_started(&out, &mut child);
    // `progress.json` is written just before the trainer looks for a request: a signal that
    // early would stop it after iteration 1, before any announcement. Be inside iteration 2.
    std::thread::sleep(Duration::from_millis(200));
    let pid = child.id() as i32;
    send(pid, libc::SIGINT);
    let deadline = Instant::now() + Duration::from_secs(10);
    let mut seen = String::new();
    let announced = loop {
        match lines.recv_timeout(deadline.saturating_duration_since(Instant::now())) {
            Ok(l) if l.contains("signal again to quit now") => break l,
            Ok(l) => seen.push_str(&l),
            Err(RecvTimeoutError::Timeout | RecvTimeoutError::Disconnected) => {
                let _ = child.kill();
                let (status, text) = all_output(child);
                panic!("no announcement of the stop ({status}):\n{seen}{text}");
            }
        }
    };
    let iteration: usize = announced
        .split("stopping after iteration ")
        .nth(1)
        .and_then(|r| r.split(',').next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("{announced}"));
    send(pid, libc::SIGINT);
    let status = wait_exit(&mut child, Duration::from_secs(2));
    let _ = child.kill();
    let status = status.expect("a second signal after the message ends the run promptly");
    let rest: String = lines.iter().collect();
    assert_eq!(status.code(), Some(128 + libc::SIGINT), "{status}:\n{rest}");
    assert!(
        rest.contains(&format!(
            "second stop signal (SIGINT): quitting now, iteration {iteration}'s checkpoint and policy.onnx are not written"
        )),
        "{announced}{rest}"
    );
    assert!(!out.join("policy.onnx").exists(), "{rest}");
}

#[test]
fn deploy_takes_a_burst_of_sigterm_as_one_operator_stop_and_damps() {
    let out = tmp("stop_deploy");
    std::fs::create_dir_all(&out).unwrap();
    let log = out.join("run.mcap");
    let mut child = Command::new(env!("CARGO_BIN_EXE_anybipe"))
        .args([
            "deploy",
            "crates/module3_evaluation/eval/tests/fixtures/pointfoot_walk.onnx",
            "--unapproved",
            "--robot",
            "sim",
            "--duration",
            "60",
            "--log",
        ])
        .arg(&log)
        .current_dir(repo())
        .process_group(0)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // The control loop writes its log as it runs (`run.mcap.part`, renamed at the end): once
    // that file is there, the handler is too.
    let part = out.join("run.mcap.part");
    let start = Instant::now();
    while !part.exists() {
        assert!(child.try_wait().unwrap().is_none(), "deploy ended");
        assert!(start.elapsed() < Duration::from_secs(60), "no log");
        std::thread::sleep(Duration::from_millis(10));
    }
    std::thread::sleep(Duration::from_millis(500));
    let pid = child.id() as i32;
    send(pid, libc::SIGTERM);
    send(-pid, libc::SIGTERM);
    std::thread::sleep(Duration::from_millis(20));
    send(pid, libc::SIGINT);
    let status = wait_exit(&mut child, Duration::from_secs(10));
    let _ = child.kill();
    assert!(status.is_some(), "deploy did not end on SIGTERM");
    let (status, text) = all_output(child);
    assert!(status.success(), "{status} {:?}:\n{text}", status.signal());
    assert!(text.contains("stopped: operator stop (SIGTERM)"), "{text}");
    assert!(log.exists(), "the log was not closed:\n{text}");
}
