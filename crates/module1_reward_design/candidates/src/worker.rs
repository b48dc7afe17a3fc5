//! The worker process: the only place a candidate's library is loaded. The parent writes a job
//! file into the candidate's folder and starts a worker; the worker restricts itself
//! ([`crate::sandbox`]), then builds the env, loads the library and writes its result next to the
//! job. The parent reads how the worker ended: a result file, a CPU-time kill, a stack overflow,
//! an allocation failure or any other death, each its own category.
use crate::error::CandidateError;
use crate::limits::{Finished, run_with_timeout};
use crate::loaded::LoadedReward;
use crate::sandbox::{self, Policy};
use crate::smoke::{SmokeSettings, smoke_check};
use anybipe_runfiles::round::Category;
use anybipe_runfiles::round::SmokeReport;
use anybipe_runfiles::write_atomic;
use anybipe_sim::{LocomotionEnv, TaskConfig};
use anybipe_state::RewardFn;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Duration;

/// The job file's name inside the candidate folder.
pub const JOB_FILE: &str = "smoke_job.json";
/// The result file's name inside the candidate folder.
pub const RESULT_FILE: &str = "smoke.json";
/// The worker's stderr, kept for the operator.
pub const LOG_FILE: &str = "worker.log";
/// Exit code of a worker that could not enter the sandbox (nothing untrusted was loaded).
pub const EXIT_NO_SANDBOX: i32 = 3;
/// Exit code of a worker that failed before running the candidate (bad job, env, library).
pub const EXIT_SETUP: i32 = 2;
/// Exit code of a worker that used up its CPU time (its SIGXCPU handler names the term first).
pub const EXIT_CPU: i32 = 4;
/// How the worker's stderr names the term that was running when its CPU time ran out.
const CPU_MARK: &str = "anybipe worker: out of CPU time in term ";

/// What the SIGXCPU handler reads: the library's "which term is running" and a ready message
/// per term (a handler may not allocate or format).
struct Watch {
    current: crate::loaded::CurrentTermFn,
    messages: Vec<Vec<u8>>,
}

static WATCH: std::sync::OnceLock<Watch> = std::sync::OnceLock::new();

/// RLIMIT_CPU's soft limit raises SIGXCPU: say which term was running, then end.
extern "C" fn on_cpu_limit(_: libc::c_int) {
    if let Some(w) = WATCH.get()
        && let Ok(i) = usize::try_from((w.current)())
        && let Some(m) = w.messages.get(i)
    {
        // SAFETY: write(2) and _exit(2) are async-signal-safe; `m` is a live, immutable buffer.
        unsafe { libc::write(2, m.as_ptr().cast(), m.len()) };
    }
    // SAFETY: ends the process at once, as the default action of SIGXCPU would.
    unsafe { libc::_exit(EXIT_CPU) };
}

/// What a worker is asked to do.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Job {
    /// The candidate's compiled library.
    pub library: PathBuf,
    /// The task file (absolute).
    pub task: PathBuf,
    /// The candidate's folder: the only writable place.
    pub dir: PathBuf,
    /// The rollout.
    pub smoke: SmokeSettings,
    /// CPU-time limit of the worker (s).
    pub cpu_seconds: u64,
    /// Address-space limit of the worker (bytes).
    pub address_space: u64,
}

/// How to start a worker: a program and the arguments before the job path.
#[derive(Debug, Clone)]
pub struct WorkerCommand {
    /// The executable (e.g. the `anybipe` binary itself).
    pub program: PathBuf,
    /// Arguments that select the worker mode.
    pub args: Vec<String>,
}

/// How a worker ended, as a category with a report when it wrote one.
#[derive(Debug, Clone)]
pub struct WorkerOutcome {
    /// The category of the outcome.
    pub category: Category,
    /// The smoke report, when the worker finished.
    pub report: Option<SmokeReport>,
    /// What went wrong, in words, when it did not.
    pub problem: Option<String>,
}

/// Worker side: runs a job file. Call this first thing in the worker process.
pub fn run(job_path: &Path) -> Result<(), CandidateError> {
    let text = std::fs::read_to_string(job_path).map_err(|e| CandidateError::io(job_path, e))?;
    let job: Job = serde_json::from_str(&text).map_err(|e| CandidateError::Job {
        path: job_path.to_path_buf(),
        message: e.to_string(),
    })?;
    // The task and robot files are read before the sandbox; after it, only the model's folder
    // (the env compiles the MJCF there) and the candidate's own folder.
    let (mut task, robot) = TaskConfig::load(&job.task)?;
    // SAFETY: installs a handler that only reads initialised statics and makes two
    // async-signal-safe calls.
    unsafe {
        libc::signal(
            libc::SIGXCPU,
            on_cpu_limit as extern "C" fn(libc::c_int) as libc::sighandler_t,
        )
    };
    let proof = sandbox::enter(&Policy {
        writable: vec![job.dir.clone()],
        readable: vec![job.library.clone(), robot.model_dir()],
        cpu_seconds: job.cpu_seconds,
        address_space: job.address_space,
        max_file_size: 64 << 20,
        require_single_thread: true,
    })?;
    std::env::set_current_dir(&job.dir).map_err(|e| CandidateError::io(&job.dir, e))?;
    task.env.num_envs = job.smoke.envs;
    task.env.threads = 1;
    task.env.seed = job.smoke.seed;
    let mut env = LocomotionEnv::new(task, robot)?;
    let reward = LoadedReward::open(&job.library, &proof)?;
    let _ = WATCH.set(Watch {
        current: reward.current_term_fn(),
        messages: reward
            .term_names()
            .iter()
            .map(|n| format!("{CPU_MARK}{n}\n").into_bytes())
            .collect(),
    });
    // Kept loaded until the worker ends: the handler above calls into the library.
    let reward = std::sync::Arc::new(reward);
    let report = smoke_check(reward.clone(), &mut env, job.smoke);
    let json = serde_json::to_vec_pretty(&report).expect("report serialises");
    let out = job.dir.join(RESULT_FILE);
    let written = write_atomic(&out, &json).map_err(|e| CandidateError::io(&out, e));
    std::mem::forget(reward);
    written
}

/// Worker side, as a process: runs the job and turns the result into an exit code.
pub fn main(job_path: &Path) -> i32 {
    match run(job_path) {
        Ok(()) => 0,
        Err(e) => {
            eprintln!("anybipe worker: {e}");
            if matches!(e, CandidateError::Sandbox(_)) {
                EXIT_NO_SANDBOX
            } else {
                EXIT_SETUP
            }
        }
    }
}

/// Parent side: writes the job, runs a worker on it with a wall-clock limit and classifies the end.
pub fn smoke_in_worker(
    worker: &WorkerCommand,
    job: &Job,
    wall: Duration,
) -> Result<WorkerOutcome, CandidateError> {
    let job_path = job.dir.join(JOB_FILE);
    let result_path = job.dir.join(RESULT_FILE);
    let _ = std::fs::remove_file(&result_path);
    let json = serde_json::to_vec_pretty(job).expect("job serialises");
    write_atomic(&job_path, &json).map_err(|e| CandidateError::io(&job_path, e))?;
    let mut cmd = Command::new(&worker.program);
    // The worker needs no variable at all: it starts with an empty environment.
    cmd.args(&worker.args)
        .arg(&job_path)
        .current_dir(&job.dir)
        .env_clear()
        .env("RUST_BACKTRACE", "0")
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped());
    // No limits here (the worker sets its own when it sandboxes itself); it dies with us.
    crate::limits::on_spawn(&mut cmd, u64::MAX, u64::MAX);
    let end = run_with_timeout(cmd, wall).map_err(|e| CandidateError::io(&worker.program, e))?;
    let log = job.dir.join(LOG_FILE);
    std::fs::write(&log, &end.stderr).map_err(|e| CandidateError::io(&log, e))?;
    if end.code == Some(EXIT_NO_SANDBOX) {
        return Err(CandidateError::Sandbox(last_lines(&end, 3)));
    }
    if end.status_ok {
        let text = std::fs::read(&result_path).map_err(|e| CandidateError::io(&result_path, e))?;
        let report: SmokeReport =
            serde_json::from_slice(&text).map_err(|e| CandidateError::Job {
                path: result_path.clone(),
                message: e.to_string(),
            })?;
        return Ok(WorkerOutcome {
            category: report.category,
            problem: report.problem.clone(),
            report: Some(report),
        });
    }
    Ok(classify(&end, job, wall))
}

fn last_lines(end: &Finished, n: usize) -> String {
    let text = String::from_utf8_lossy(&end.stderr);
    let lines: Vec<&str> = text.lines().filter(|l| !l.trim().is_empty()).collect();
    lines[lines.len().saturating_sub(n)..].join(" / ")
}

fn classify(end: &Finished, job: &Job, wall: Duration) -> WorkerOutcome {
    let stderr = String::from_utf8_lossy(&end.stderr);
    let (category, problem) = if end.timed_out {
        (
            Category::Timeout,
            format!(
                "the worker was still running after {} s of wall time (an endless loop?)",
                wall.as_secs()
            ),
        )
    } else if end.code == Some(EXIT_CPU)
        || end.signal == Some(libc::SIGXCPU)
        || end.signal == Some(libc::SIGKILL)
    {
        let term = stderr
            .lines()
            .find_map(|l| l.strip_prefix(CPU_MARK))
            .map(str::trim);
        (
            Category::Timeout,
            match term {
                Some(t) => format!(
                    "term `{t}` was still running when the worker used up its {} s of CPU time (an endless loop in it?)",
                    job.cpu_seconds
                ),
                None => format!(
                    "the worker used up its {} s of CPU time (an endless loop?)",
                    job.cpu_seconds
                ),
            },
        )
    } else if stderr.contains("has overflowed its stack") {
        (
            Category::StackOverflow,
            "the worker overflowed its stack (recursion without end?)".to_string(),
        )
    } else if stderr.contains("memory allocation of") {
        (
            Category::Memory,
            format!(
                "an allocation failed under the {} MiB address-space limit: {}",
                job.address_space >> 20,
                stderr
                    .lines()
                    .find(|l| l.contains("memory allocation of"))
                    .unwrap_or("")
                    .trim()
            ),
        )
    } else {
        (
            Category::Crash,
            format!(
                "the worker ended with {}: {}",
                end.status,
                last_lines(end, 3)
            ),
        )
    };
    WorkerOutcome {
        category,
        report: None,
        problem: Some(problem),
    }
}
