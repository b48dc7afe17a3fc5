//! The local scheduler with real processes: concurrency within the thread budget, one GPU per job,
//! time limits, and crashes, failures and unstartable programs each named.
use anybipe_orchestrator::{Job, LocalProcesses, Outcome, Scheduler, Wait};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

fn dir(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("scheduler")
        .join(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn sh(name: &str, script: &str, threads: usize, logs: &Path) -> Job {
    Job {
        name: name.into(),
        program: "sh".into(),
        args: vec!["-c".into(), script.into()],
        threads,
        time_limit: Some(Duration::from_secs(20)),
        log_dir: logs.join(name),
        env: vec![],
        pass_env: vec![],
        inherit_env: false,
        gpu: false,
    }
}

fn drain(s: &mut LocalProcesses) -> Vec<anybipe_orchestrator::Done> {
    std::iter::from_fn(|| s.next_done()).collect()
}

#[test]
fn jobs_share_the_threads_and_each_gets_its_own_gpu() {
    let d = dir("share");
    let mut s = LocalProcesses::new(4, vec!["0".into(), "1".into()]);
    // Each job records when it ran and what it was given.
    let script = "date +%s.%N > start; echo $CUDA_VISIBLE_DEVICES $ANYBIPE_THREADS; sleep 0.4; date +%s.%N > end";
    for k in 0..4 {
        let mut j = sh(&format!("j{k}"), script, 2, &d);
        j.args[1] = format!("cd {} && {script}", j.log_dir.display());
        std::fs::create_dir_all(&j.log_dir).unwrap();
        s.submit(j);
    }
    assert_eq!(s.pending(), 4);
    let done = drain(&mut s);
    assert_eq!(done.len(), 4);
    assert!(
        done.iter().all(|x| x.outcome == Outcome::Finished),
        "{done:?}"
    );
    let read = |j: &str, f: &str| std::fs::read_to_string(d.join(j).join(f)).unwrap();
    let span = |j: &str| -> (f64, f64) {
        (
            read(j, "start").trim().parse().unwrap(),
            read(j, "end").trim().parse().unwrap(),
        )
    };
    // Two at a time (2 threads each of 4): never three running together, but some pair did overlap.
    let spans: Vec<(f64, f64)> = (0..4).map(|k| span(&format!("j{k}"))).collect();
    let running_at = |t: f64| spans.iter().filter(|(a, b)| *a <= t && t < *b).count();
    assert!(spans.iter().all(|(a, _)| running_at(*a) <= 2), "{spans:?}");
    assert!(spans.iter().any(|(a, _)| running_at(*a) == 2), "{spans:?}");
    for a in 0..4 {
        for b in a + 1..4 {
            let (ja, jb) = (format!("j{a}"), format!("j{b}"));
            let ((s1, e1), (s2, e2)) = (span(&ja), span(&jb));
            if s1 < e2 && s2 < e1 {
                // Jobs that overlapped had different GPUs.
                assert_ne!(read(&ja, "stdout.log"), read(&jb, "stdout.log"));
            }
        }
        let out = read(&format!("j{a}"), "stdout.log");
        assert!(out == "0 2\n" || out == "1 2\n", "{out}");
    }
    assert_eq!(s.next_done(), None);
}

#[test]
fn a_job_past_its_time_limit_is_killed_alone() {
    let d = dir("timeout");
    let mut s = LocalProcesses::new(2, vec![]);
    let mut slow = sh("slow", "sleep 30", 1, &d);
    slow.time_limit = Some(Duration::from_millis(300));
    s.submit(slow);
    s.submit(sh("quick", "echo fine", 1, &d));
    let t0 = Instant::now();
    let mut done = drain(&mut s);
    done.sort_by(|a, b| a.name.cmp(&b.name));
    assert!(t0.elapsed() < Duration::from_secs(5));
    assert_eq!(done[0].outcome, Outcome::Finished);
    assert_eq!(
        done[1].outcome,
        Outcome::TimedOut {
            limit: Duration::from_millis(300)
        }
    );
    assert_eq!(done[1].device, None);
    assert_eq!(done[1].outcome.describe(), "timed out after 0.3 s");
}

#[test]
fn crashes_failures_and_missing_programs_are_named() {
    let d = dir("causes");
    let mut s = LocalProcesses::new(1, vec![]);
    s.submit(sh("segv", "kill -SEGV $$", 1, &d));
    s.submit(sh("exit3", "echo oops >&2; exit 3", 1, &d));
    let mut missing = sh("missing", "", 1, &d);
    missing.program = "/no/such/anybipe-worker".into();
    s.submit(missing);
    let done = drain(&mut s);
    let by = |n: &str| done.iter().find(|x| x.name == n).unwrap().outcome.clone();
    assert_eq!(by("segv"), Outcome::Killed { signal: 11 });
    assert!(by("segv").describe().contains("segmentation fault"));
    assert_eq!(by("exit3"), Outcome::Failed { code: 3 });
    assert_eq!(
        std::fs::read_to_string(d.join("exit3/stderr.log")).unwrap(),
        "oops\n"
    );
    match by("missing") {
        Outcome::SpawnFailed { message } => {
            assert!(message.contains("/no/such/anybipe-worker"), "{message}")
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn cancel_all_kills_what_runs_and_drops_the_queue() {
    let d = dir("cancel");
    let mut s = LocalProcesses::new(1, vec![]);
    s.submit(sh("a", "sleep 30", 1, &d));
    s.submit(sh("b", "sleep 30", 1, &d));
    // The first starts at once (it fits), the second waits; cancel kills one and drops the other.
    let t0 = Instant::now();
    assert_eq!(s.pending(), 2);
    std::thread::sleep(Duration::from_millis(50));
    s.cancel_all();
    assert_eq!(s.pending(), 0);
    assert_eq!(s.next_done(), None);
    assert!(t0.elapsed() < Duration::from_secs(2));
}

#[test]
fn wait_returns_busy_while_a_job_runs_and_names_what_runs() {
    let d = dir("wait");
    let mut s = LocalProcesses::new(1, vec![]);
    s.submit(sh("slow", "sleep 0.5", 1, &d));
    s.submit(sh("next", "true", 1, &d));
    assert_eq!(s.wait(Duration::from_millis(50)), Wait::Busy);
    let running = s.running();
    assert_eq!(running.len(), 1, "one thread: the second job waits");
    assert_eq!(running[0].0, "slow");
    assert!(running[0].1 >= Duration::from_millis(50));
    let names: Vec<String> = drain(&mut s).into_iter().map(|d| d.name).collect();
    assert_eq!(names, ["slow", "next"]);
    assert_eq!(s.wait(Duration::from_millis(10)), Wait::Idle);
}

#[test]
fn a_job_starts_from_a_cleared_environment_with_only_kept_and_passed_variables() {
    let d = dir("environment");
    let mut s = LocalProcesses::new(1, vec![]);
    // cargo gives this test process CARGO_* variables: none is kept, one is passed by name.
    assert!(std::env::var_os("CARGO_PKG_NAME").is_some());
    let mut j = sh("env", "env", 1, &d);
    j.pass_env = vec!["CARGO_MANIFEST_DIR".into()];
    j.env = vec![("ANYBIPE_EXTRA".into(), "1".into())];
    s.submit(j);
    let done = drain(&mut s);
    assert_eq!(done[0].outcome, Outcome::Finished);
    let text = std::fs::read_to_string(d.join("env/stdout.log")).unwrap();
    let names: Vec<&str> = text
        .lines()
        .filter_map(|l| l.split_once('=').map(|(k, _)| k))
        .collect();
    let kept = anybipe_stages::env::KEPT;
    for n in &names {
        assert!(
            kept.contains(n)
                || ["CARGO_MANIFEST_DIR", "ANYBIPE_EXTRA", "PWD", "SHLVL", "_"].contains(n),
            "the job got {n}:\n{text}"
        );
    }
    assert!(names.contains(&"CARGO_MANIFEST_DIR") && names.contains(&"ANYBIPE_EXTRA"));
    assert!(!names.contains(&"CARGO_PKG_NAME"), "{text}");
    // The user's own command (the deployment hook) keeps the user's environment.
    let mut hook = sh("hook", "env", 1, &d);
    hook.inherit_env = true;
    s.submit(hook);
    assert_eq!(drain(&mut s)[0].outcome, Outcome::Finished);
    let text = std::fs::read_to_string(d.join("hook/stdout.log")).unwrap();
    assert!(text.contains("CARGO_PKG_NAME="), "{text}");
}

#[test]
fn only_the_design_stage_is_given_llm_keys_and_the_task_names_its_own() {
    let d = dir("design-env");
    let task = d.join("task.toml");
    std::fs::write(&task, "[llm]\napi_key_env = \"LAB_LLM_KEY\"\n").unwrap();
    let vars = anybipe_stages::env::design_env_vars(&task);
    assert_eq!(vars, ["OPENAI_API_KEY", "ANTHROPIC_API_KEY", "LAB_LLM_KEY"]);
    assert!(
        vars.iter()
            .all(|v| !anybipe_stages::env::KEPT.contains(&v.as_str())),
        "a key must never be among the variables every stage keeps"
    );
}
