//! The Slurm backend against a real one-node Slurm cluster on this machine (slurmctld, slurmd and
//! munge from Debian's packages, started by `scripts/setup-slurm.sh`; a test fails with the
//! script's reason when Slurm cannot start, it never skips): the start-up probe, a job that
//! exits non-zero and one past its time limit get their causes, dropping the scheduler cancels
//! its jobs, and a loop killed with `kill -9` has its running job adopted, not submitted again.
//! The tests share the cluster's two CPUs, so they run one at a time.
use anybipe_orchestrator::config::SlurmConfig;
use anybipe_orchestrator::slurm::ledger::Ledger;
use anybipe_orchestrator::{Job, Outcome, Scheduler, SlurmScheduler};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::{Mutex, MutexGuard, Once};
use std::time::{Duration, Instant};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

static ONE_AT_A_TIME: Mutex<()> = Mutex::new(());

/// Starts the cluster (once) and takes the tests' turn on it.
fn cluster() -> MutexGuard<'static, ()> {
    static UP: Once = Once::new();
    UP.call_once(|| {
        let out = Command::new(root().join("scripts/setup-slurm.sh"))
            .output()
            .expect("scripts/setup-slurm.sh runs");
        assert!(
            out.status.success(),
            "Slurm could not be started: {}{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        );
    });
    ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner())
}

fn dir(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("slurm")
        .join(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn cfg() -> SlurmConfig {
    SlurmConfig {
        poll_s: 0.3,
        mem_per_cpu_mb: 256,
        probe_timeout_s: 60.0,
        ..SlurmConfig::default()
    }
}

fn sh(name: &str, script: &str, limit_s: u64, run: &Path) -> Job {
    Job {
        name: name.into(),
        program: "/bin/sh".into(),
        args: vec!["-c".into(), script.into()],
        threads: 1,
        time_limit: Some(Duration::from_secs(limit_s)),
        log_dir: run.join("logs").join(name),
        env: vec![("ANYBIPE_TEST_VALUE".into(), "it's here".into())],
        pass_env: vec![],
        inherit_env: false,
        gpu: false,
    }
}

/// A scheduler whose probe job runs `true --version` (any binary with `--version` will do).
fn scheduler(run: &Path) -> SlurmScheduler {
    let (s, probe) = SlurmScheduler::new(&cfg(), run, Path::new("/bin/true"), 1)
        .unwrap_or_else(|e| panic!("{e}"));
    eprintln!(
        "probe: {:.1} s in the queue, {:.2} s from submission to answer",
        probe.queued.as_secs_f64(),
        probe.total.as_secs_f64()
    );
    s
}

fn squeue_state(id: u64) -> String {
    let out = Command::new("scontrol")
        .args(["show", "job", "-o", &id.to_string()])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout).into_owned();
    text.split_whitespace()
        .find_map(|w| w.strip_prefix("JobState="))
        .unwrap_or("unknown")
        .to_string()
}

#[test]
fn jobs_end_with_their_causes_and_see_only_their_environment() {
    let _turn = cluster();
    let run = dir("causes");
    let mut s = scheduler(&run);
    s.submit(sh(
        "ok",
        "echo \"$ANYBIPE_TEST_VALUE|$ANYBIPE_THREADS|${OPENAI_API_KEY:-none}\"",
        60,
        &run,
    ));
    s.submit(sh("fails", "echo bad >&2; exit 3", 60, &run));
    s.submit(sh("slow", "sleep 120", 2, &run));
    let t0 = Instant::now();
    let mut done = std::collections::BTreeMap::new();
    while let Some(d) = s.next_done() {
        done.insert(d.name.clone(), d);
        assert!(
            t0.elapsed() < Duration::from_secs(60),
            "the jobs take too long"
        );
    }
    assert_eq!(done["ok"].outcome, Outcome::Finished);
    let out = std::fs::read_to_string(run.join("logs/ok/stdout.log")).unwrap();
    assert_eq!(out.trim(), "it's here|1|none", "the job's environment");
    assert_eq!(done["fails"].outcome, Outcome::Failed { code: 3 });
    assert_eq!(
        std::fs::read_to_string(run.join("logs/fails/stderr.log"))
            .unwrap()
            .trim(),
        "bad"
    );
    // The loop's own limit, exact to a poll: Slurm's is whole minutes, checked every 30 s.
    assert_eq!(
        done["slow"].outcome,
        Outcome::TimedOut {
            limit: Duration::from_secs(2)
        }
    );
    assert!(
        done["slow"].wall < Duration::from_secs(10),
        "{:?}",
        done["slow"].wall
    );
    // Nothing is left for a resume to adopt.
    assert!(Ledger::load(&run).jobs.is_empty());
}

#[test]
fn dropping_the_scheduler_cancels_its_jobs() {
    let _turn = cluster();
    let run = dir("drop");
    let mut s = scheduler(&run);
    s.submit(sh("long", "sleep 300", 600, &run));
    let t0 = Instant::now();
    while s.running().is_empty() {
        assert!(matches!(
            s.wait(Duration::from_millis(200)),
            anybipe_orchestrator::Wait::Busy
        ));
        assert!(t0.elapsed() < Duration::from_secs(30), "it never started");
    }
    let id = Ledger::load(&run).jobs[0].slurm_id;
    assert_eq!(squeue_state(id), "RUNNING");
    drop(s);
    let t0 = Instant::now();
    while squeue_state(id) != "CANCELLED" {
        assert!(
            t0.elapsed() < Duration::from_secs(20),
            "still {}",
            squeue_state(id)
        );
        std::thread::sleep(Duration::from_millis(200));
    }
    assert!(Ledger::load(&run).jobs.is_empty());
}

/// The job of the adoption test: it counts its runs in `runs.txt`.
fn counted(run: &Path) -> Job {
    let runs = run.join("runs.txt");
    sh(
        "counted",
        &format!("echo run >> '{}'; sleep 6; echo finished", runs.display()),
        120,
        run,
    )
}

/// Not a test on its own (ignored): the "loop" that the adoption test starts as a process and
/// kills.
#[test]
#[ignore = "a child process: run by a_loop_killed_with_kill_9_has_its_running_job_adopted_on_resume"]
fn killed_loop_child() {
    let run = std::env::var("ANYBIPE_SLURM_TEST_CHILD")
        .expect("run only by its parent test, with ANYBIPE_SLURM_TEST_CHILD set");
    let run = PathBuf::from(run);
    let mut s = scheduler(&run);
    s.submit(counted(&run));
    while s.running().is_empty() {
        s.wait(Duration::from_millis(200));
    }
    std::fs::write(run.join("submitted"), "").unwrap();
    std::thread::sleep(Duration::from_secs(600));
}

#[test]
fn a_loop_killed_with_kill_9_has_its_running_job_adopted_on_resume() {
    let _turn = cluster();
    let run = dir("adopt");
    let mut child = Command::new(std::env::current_exe().unwrap())
        .args(["--exact", "--ignored", "killed_loop_child", "--nocapture"])
        .env("ANYBIPE_SLURM_TEST_CHILD", &run)
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    while !run.join("submitted").exists() {
        assert!(
            t0.elapsed() < Duration::from_secs(60),
            "the child loop never got its job running"
        );
        std::thread::sleep(Duration::from_millis(100));
    }
    // SIGKILL: nothing of the child's runs on its way out.
    child.kill().unwrap();
    child.wait().unwrap();
    let id = Ledger::load(&run).jobs[0].slurm_id;
    assert_eq!(squeue_state(id), "RUNNING", "the killed loop's job runs on");
    // The resumed loop asks for the same stage job: it is adopted, and ends once.
    let mut s = scheduler(&run);
    s.submit(counted(&run));
    assert_eq!(s.adopted, vec![id]);
    let d = s.next_done().expect("the adopted job ends");
    assert_eq!(d.outcome, Outcome::Finished);
    assert!(s.next_done().is_none());
    let runs = std::fs::read_to_string(run.join("runs.txt")).unwrap();
    assert_eq!(runs.lines().count(), 1, "one run, not two: {runs:?}");
    let out = std::fs::read_to_string(run.join("logs/counted/stdout.log")).unwrap();
    assert_eq!(out.trim(), "finished");
}
