//! The Slurm backend of [`Scheduler`]: every stage job becomes a batch job (`sbatch`) with the
//! threads, memory, time limit and GPUs it needs, followed through Slurm's own commands (`squeue`
//! while it is queued or running, `scontrol show job` and the job's own `exit_status` file for how
//! it ended). Its end state becomes the loop's cause of failure, so a job that dies on a node ends
//! that candidate alone. Dropping the scheduler cancels its jobs; the ids of those not yet
//! collected are kept in the run folder (`slurm_jobs.json`), so a loop that was killed adopts
//! them on `--resume` instead of submitting them again. At start a probe job checks that the
//! nodes run this binary and write into the run folder where the loop can read it.
//!
//! Why the commands and not slurmrestd: every Slurm site has them, with the user's own
//! credentials; the REST daemon is optional, often not deployed, and needs a JWT set-up.
pub mod batch;
pub mod ledger;
pub mod state;

use crate::config::SlurmConfig;
use crate::scheduler::{Done, Job, JobId, Outcome, Scheduler, Wait};
use batch::{EXIT_FILE, SCRIPT_FILE};
use ledger::{Ledger, Submitted};
use state::JobInfo;
use std::collections::{HashMap, VecDeque};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

/// Why the Slurm backend cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum SlurmError {
    /// A Slurm command is missing or fails.
    #[error("`{command}` {message} (is this a Slurm login node, and does the controller answer?)")]
    Command { command: String, message: String },
    /// The probe job showed the nodes cannot do the loop's work.
    #[error("the Slurm probe job (logs in {}): {message}", dir.display())]
    Probe { dir: PathBuf, message: String },
    /// The run folder cannot be written.
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
}

/// A job the loop follows.
struct Tracked {
    id: JobId,
    slurm: u64,
    job: Job,
    /// The newest of what Slurm said, and when the loop saw it running first.
    info: Option<JobInfo>,
    seen_running: Option<Instant>,
    /// The loop cancelled it at its time limit.
    timed_out: Option<Duration>,
}

/// Batch jobs of a Slurm cluster.
pub struct SlurmScheduler {
    cfg: SlurmConfig,
    run_dir: PathBuf,
    cwd: PathBuf,
    threads_per_job: usize,
    node_cpus: Option<usize>,
    queue: VecDeque<(JobId, Job)>,
    active: Vec<Tracked>,
    ended: VecDeque<Done>,
    ledger: Ledger,
    next_id: usize,
    last_poll: Option<Instant>,
    /// Jobs adopted from a killed loop's run folder (for the log and the tests).
    pub adopted: Vec<u64>,
}

/// Runs a Slurm command; its stdout, or the error naming it.
fn slurm(program: &str, args: &[String]) -> Result<String, SlurmError> {
    let shown = || format!("{program} {}", args.join(" "));
    let out = Command::new(program)
        .args(args)
        .output()
        .map_err(|e| SlurmError::Command {
            command: shown(),
            message: format!("could not run: {e}"),
        })?;
    if !out.status.success() {
        return Err(SlurmError::Command {
            command: shown(),
            message: format!(
                "failed ({}): {}",
                out.status,
                String::from_utf8_lossy(&out.stderr).trim()
            ),
        });
    }
    Ok(String::from_utf8_lossy(&out.stdout).into_owned())
}

/// The state of one job from `scontrol` (None: Slurm no longer knows it).
fn scontrol(id: u64) -> Option<JobInfo> {
    let text = slurm(
        "scontrol",
        &["show".into(), "job".into(), "-o".into(), id.to_string()],
    )
    .ok()?;
    text.lines()
        .find_map(state::parse_scontrol)
        .filter(|j| j.id == id)
}

/// The jobs of `ids` that `squeue` knows (all states it still holds).
fn squeue(ids: &[u64]) -> Result<HashMap<u64, JobInfo>, SlurmError> {
    let list = ids.iter().map(u64::to_string).collect::<Vec<_>>().join(",");
    let args = vec![
        "--noheader".to_string(),
        "--states=all".into(),
        format!("--format={}", state::SQUEUE_FORMAT),
        format!("--jobs={list}"),
    ];
    match slurm("squeue", &args) {
        Ok(text) => Ok(text
            .lines()
            .filter_map(state::parse_squeue_line)
            .map(|j| (j.id, j))
            .collect()),
        // Every id unknown: squeue says so and fails; none of them is queued or running.
        Err(SlurmError::Command { message, .. }) if message.contains("Invalid job id") => {
            Ok(HashMap::new())
        }
        Err(e) => Err(e),
    }
}

impl SlurmScheduler {
    /// A backend for the run in `run_dir` (on a filesystem the nodes share), whose jobs run
    /// `exe`; probes the cluster first (see [`SlurmScheduler::probe`]).
    pub fn new(
        cfg: &SlurmConfig,
        run_dir: &Path,
        exe: &Path,
        threads_per_job: usize,
    ) -> Result<(Self, Probe), SlurmError> {
        let cwd = std::env::current_dir().map_err(|source| SlurmError::Io {
            path: ".".into(),
            source,
        })?;
        let mut args = vec!["--noheader".to_string(), "--format=%c".into()];
        if !cfg.partition.is_empty() {
            args.push(format!("--partition={}", cfg.partition));
        }
        let node_cpus = slurm("sinfo", &args)?
            .lines()
            .filter_map(|l| l.trim().trim_end_matches('+').parse::<usize>().ok())
            .max();
        let mut s = Self {
            cfg: cfg.clone(),
            run_dir: run_dir.to_path_buf(),
            cwd,
            threads_per_job: threads_per_job.max(1),
            node_cpus,
            queue: VecDeque::new(),
            active: Vec::new(),
            ended: VecDeque::new(),
            ledger: Ledger::load(run_dir),
            next_id: 0,
            last_poll: None,
            adopted: Vec::new(),
        };
        let probe = s.probe(exe)?;
        Ok((s, probe))
    }

    /// Submits a job that runs `exe --version` on a node and writes its answer into the run
    /// folder, then reads it here: the nodes run the same binary and share the folder.
    pub fn probe(&mut self, exe: &Path) -> Result<Probe, SlurmError> {
        let dir = self.run_dir.join(".slurm_probe");
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).map_err(|source| SlurmError::Io {
            path: dir.clone(),
            source,
        })?;
        let answer = dir.join("version.txt");
        let job = Job {
            name: "slurm_probe".into(),
            program: "/bin/sh".into(),
            args: vec![
                "-c".into(),
                format!(
                    "{} --version > {}",
                    batch::shell_quote(&exe.display().to_string()),
                    batch::shell_quote(&answer.display().to_string())
                ),
            ],
            threads: 1,
            time_limit: Some(Duration::from_secs(60)),
            log_dir: dir.clone(),
            env: vec![],
            pass_env: vec![],
            inherit_env: false,
            gpu: false,
        };
        let t0 = Instant::now();
        self.submit(job);
        let fail = |message: String| SlurmError::Probe {
            dir: dir.clone(),
            message,
        };
        let done = loop {
            match self.wait(Duration::from_secs(1)) {
                Wait::Done(d) => break d,
                Wait::Idle => return Err(fail("the probe job vanished".into())),
                Wait::Busy if t0.elapsed().as_secs_f64() > self.cfg.probe_timeout_s => {
                    let why = self
                        .active
                        .first()
                        .and_then(|t| t.info.as_ref())
                        .map_or("unknown".to_string(), |i| {
                            format!("{} ({})", i.state, i.reason)
                        });
                    self.cancel_all();
                    return Err(fail(format!(
                        "it did not end within {:.0} s (`[loop.slurm] probe_timeout_s`); Slurm says {why}",
                        self.cfg.probe_timeout_s
                    )));
                }
                Wait::Busy => {}
            }
        };
        let stderr = std::fs::read_to_string(dir.join("stderr.log")).unwrap_or_default();
        if !done.outcome.is_success() {
            return Err(fail(format!(
                "the nodes could not run {}: {}; its stderr: {}",
                exe.display(),
                done.outcome.describe(),
                stderr.trim()
            )));
        }
        let theirs = std::fs::read_to_string(&answer).map_err(|_| {
            fail(format!(
                "the job ran, but its file {} did not appear here: the run folder {} is not on a filesystem the nodes share (put it on the cluster's shared storage)",
                answer.display(),
                self.run_dir.display()
            ))
        })?;
        let ours = Command::new(exe)
            .arg("--version")
            .output()
            .map(|o| String::from_utf8_lossy(&o.stdout).into_owned())
            .unwrap_or_default();
        if theirs.trim() != ours.trim() {
            return Err(fail(format!(
                "the nodes run another binary: `{}` there, `{}` here",
                theirs.trim(),
                ours.trim()
            )));
        }
        Ok(Probe {
            queued: done.queued,
            total: t0.elapsed(),
        })
    }

    fn save_ledger(&self) {
        // A record for a later resume, not an input of this run: a failed write costs an
        // adoption at most.
        let _ = self.ledger.write(&self.run_dir);
    }

    /// The variable names a job sees, and their values for sbatch's environment.
    fn environment(job: &Job) -> (Vec<String>, Vec<(String, String)>) {
        let threads = job.threads.max(1).to_string();
        let mut vals: Vec<(String, String)> = vec![
            ("ANYBIPE_THREADS".into(), threads.clone()),
            ("RAYON_NUM_THREADS".into(), threads),
        ];
        let pass: Vec<&str> = job.pass_env.iter().map(String::as_str).collect();
        for (k, v) in anybipe_stages::env::kept(&pass) {
            let k = k.to_string_lossy().into_owned();
            if !vals.iter().any(|(n, _)| *n == k) {
                vals.push((k, v.to_string_lossy().into_owned()));
            }
        }
        vals.extend(job.env.iter().cloned());
        let names = vals.iter().map(|(k, _)| k.clone()).collect();
        (names, vals)
    }

    /// Submits `job` now; the error is the job's end (it could not start).
    fn sbatch(&mut self, id: JobId, job: Job) {
        let fail = |job: &Job, message: String| Done {
            id,
            name: job.name.clone(),
            outcome: Outcome::SpawnFailed { message },
            wall: Duration::ZERO,
            queued: Duration::ZERO,
            device: None,
        };
        if let Err(e) = std::fs::create_dir_all(&job.log_dir) {
            self.ended
                .push_back(fail(&job, format!("{}: {e}", job.log_dir.display())));
            return;
        }
        // A stale exit status (an earlier rung of the same job) must not end this one.
        let _ = std::fs::remove_file(job.log_dir.join(EXIT_FILE));
        let script = job.log_dir.join(SCRIPT_FILE);
        if let Err(e) = std::fs::write(&script, batch::script(&job)) {
            self.ended
                .push_back(fail(&job, format!("{}: {e}", script.display())));
            return;
        }
        let (names, vals) = Self::environment(&job);
        let mut args = batch::sbatch_args(&job, &self.cfg, &self.cwd, self.node_cpus, &names);
        args.push(script.display().to_string());
        let out = Command::new("sbatch").args(&args).envs(vals).output();
        let slurm_id = match out {
            Ok(o) if o.status.success() => String::from_utf8_lossy(&o.stdout)
                .trim()
                .split(';')
                .next()
                .and_then(|s| s.parse::<u64>().ok()),
            Ok(o) => {
                let msg = format!(
                    "sbatch failed: {}",
                    String::from_utf8_lossy(&o.stderr).trim()
                );
                self.ended.push_back(fail(&job, msg));
                return;
            }
            Err(e) => {
                self.ended
                    .push_back(fail(&job, format!("could not run sbatch: {e}")));
                return;
            }
        };
        let Some(slurm_id) = slurm_id else {
            self.ended
                .push_back(fail(&job, "sbatch printed no job id".into()));
            return;
        };
        self.ledger.jobs.push(Submitted {
            slurm_id,
            name: job.name.clone(),
            log_dir: job.log_dir.clone(),
        });
        self.save_ledger();
        self.track(id, slurm_id, job);
    }

    fn track(&mut self, id: JobId, slurm: u64, job: Job) {
        self.active.push(Tracked {
            id,
            slurm,
            job,
            info: None,
            seen_running: None,
            timed_out: None,
        });
        // Look at it at the next wait.
        self.last_poll = None;
    }

    /// Submits queued jobs while fewer than `max_jobs` are in Slurm.
    fn submit_ready(&mut self) {
        while self.active.len() < self.cfg.max_jobs {
            let Some((id, job)) = self.queue.pop_front() else {
                return;
            };
            self.sbatch(id, job);
        }
    }

    /// A job of a killed loop's run folder that Slurm still holds, or that left its exit status:
    /// adopted instead of submitted again.
    fn adoptable(&self, job: &Job) -> Option<u64> {
        let entry = self.ledger.find(&job.name, &job.log_dir)?;
        if self.active.iter().any(|t| t.slurm == entry.slurm_id) {
            return None;
        }
        let known = scontrol(entry.slurm_id).is_some();
        (known || job.log_dir.join(EXIT_FILE).is_file()).then_some(entry.slurm_id)
    }

    /// Looks at the queue and moves the jobs that ended to `ended`.
    fn poll(&mut self) {
        let ids: Vec<u64> = self.active.iter().map(|t| t.slurm).collect();
        let Ok(seen) = squeue(&ids) else {
            // The controller did not answer this time; ask again at the next poll.
            return;
        };
        let mut i = 0;
        while i < self.active.len() {
            let t = &mut self.active[i];
            // Not listed as queued or running: scontrol says whether it ended (squeue can leave
            // a job out, e.g. when another id of the list is one Slurm forgot), and how.
            let info = match seen.get(&t.slurm).filter(|j| j.is_active()) {
                Some(info) => info.clone(),
                None => match scontrol(t.slurm) {
                    Some(info) if info.is_active() => info,
                    last => {
                        let t = self.active.swap_remove(i);
                        let done = self.collect(t, last);
                        self.ended.push_back(done);
                        continue;
                    }
                },
            };
            if !info.is_pending() && t.seen_running.is_none() {
                t.seen_running = Some(Instant::now());
            }
            // The loop's own limit, exact (Slurm enforces whole minutes, late).
            if let Some(limit) = t.job.time_limit
                && !info.is_pending()
                && info.run_time > limit
                && t.timed_out.is_none()
            {
                t.timed_out = Some(limit);
                let _ = slurm("scancel", &[t.slurm.to_string()]);
            }
            t.info = Some(info);
            i += 1;
        }
    }

    /// How a job that left the queue ended, from `info` (scontrol's last word on it; None:
    /// Slurm no longer knows it) and its own exit status file.
    fn collect(&mut self, t: Tracked, info: Option<JobInfo>) -> Done {
        let own = std::fs::read_to_string(t.job.log_dir.join(EXIT_FILE))
            .ok()
            .and_then(|s| state::parse_exit_file(&s));
        let outcome = match (&info, t.timed_out) {
            (_, Some(limit)) => Outcome::TimedOut { limit },
            (Some(i), None) => state::outcome(i, own, t.job.time_limit),
            (None, None) => own.unwrap_or(Outcome::Lost {
                how: format!(
                    "Slurm no longer knows job {} and it left no exit status",
                    t.slurm
                ),
            }),
        };
        // Slurm's memory killer without cgroups ends a job as a SIGKILL; its stderr says why.
        let outcome = match outcome {
            Outcome::Killed { signal: 9 } | Outcome::Lost { .. }
                if std::fs::read_to_string(t.job.log_dir.join("stderr.log"))
                    .is_ok_and(|e| e.contains("Exceeded job memory limit")) =>
            {
                Outcome::OutOfMemory
            }
            o => o,
        };
        let last = info.as_ref().or(t.info.as_ref());
        self.ledger.remove(t.slurm);
        self.save_ledger();
        Done {
            id: t.id,
            name: t.job.name,
            outcome,
            wall: last.map_or(Duration::ZERO, |i| i.run_time),
            queued: Duration::from_secs_f64(last.and_then(|i| i.queued_s).unwrap_or(0.0)),
            device: None,
        }
    }
}

/// What the start-up probe measured.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Probe {
    /// Its wait in the queue (Slurm's submit-to-start).
    pub queued: Duration,
    /// Submission to the loop reading its answer.
    pub total: Duration,
}

impl Scheduler for SlurmScheduler {
    fn submit(&mut self, job: Job) -> JobId {
        let id = JobId(self.next_id);
        self.next_id += 1;
        if let Some(slurm) = self.adoptable(&job) {
            self.adopted.push(slurm);
            self.track(id, slurm, job);
        } else {
            self.queue.push_back((id, job));
            self.submit_ready();
        }
        id
    }

    fn wait(&mut self, timeout: Duration) -> Wait {
        let deadline = Instant::now() + timeout;
        let every = Duration::from_secs_f64(self.cfg.poll_s);
        loop {
            self.submit_ready();
            if let Some(d) = self.ended.pop_front() {
                return Wait::Done(d);
            }
            if self.active.is_empty() && self.queue.is_empty() {
                return Wait::Idle;
            }
            if self.last_poll.is_none_or(|t| t.elapsed() >= every) {
                self.last_poll = Some(Instant::now());
                self.poll();
                continue;
            }
            let now = Instant::now();
            if now >= deadline {
                return Wait::Busy;
            }
            let next = self.last_poll.map_or(now, |t| t + every);
            std::thread::sleep(next.min(deadline).saturating_duration_since(now));
        }
    }

    fn running(&self) -> Vec<(String, Duration)> {
        self.active
            .iter()
            .filter_map(|t| {
                let (info, seen) = (t.info.as_ref()?, t.seen_running?);
                // Slurm's run time at the last look, plus the time since.
                let since = self.last_poll.map_or(Duration::ZERO, |p| p.elapsed());
                Some((
                    t.job.name.clone(),
                    (info.run_time + since).max(seen.elapsed()),
                ))
            })
            .collect()
    }

    fn capacity(&self) -> usize {
        self.cfg.max_jobs * self.threads_per_job
    }

    fn pending(&self) -> usize {
        self.queue.len() + self.active.len() + self.ended.len()
    }

    fn cancel_all(&mut self) {
        self.queue.clear();
        self.ended.clear();
        let ids: Vec<String> = self.active.iter().map(|t| t.slurm.to_string()).collect();
        if !ids.is_empty() {
            let _ = slurm("scancel", &ids);
        }
        for t in self.active.drain(..) {
            self.ledger.remove(t.slurm);
        }
        self.save_ledger();
    }
}

impl Drop for SlurmScheduler {
    fn drop(&mut self) {
        // Jobs die with the loop (a resumed run must not find them writing into its folder);
        // after a kill -9, nothing runs here and `--resume` adopts them instead.
        self.cancel_all();
    }
}
