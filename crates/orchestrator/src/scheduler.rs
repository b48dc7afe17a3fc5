//! Scheduling of candidate trainings. The loop hands jobs (a program, its arguments, a thread
//! share, a time limit) to a [`Scheduler`] and takes back how each ended; the local backend runs
//! them as child processes of this machine, as many at once as the CPU threads allow, each with its
//! own GPU when there are any (the paper's GPU allocator, through `CUDA_VISIBLE_DEVICES`). A crash,
//! a timeout or a non-zero exit ends that job alone, with its cause. A cluster backend implements
//! the same trait.
use std::collections::VecDeque;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// One unit of work: a process to run.
#[derive(Debug, Clone, PartialEq)]
pub struct Job {
    /// Name for logs and reports (a candidate's name).
    pub name: String,
    pub program: PathBuf,
    pub args: Vec<String>,
    /// CPU threads the job may use; it is told through `ANYBIPE_THREADS` and `RAYON_NUM_THREADS`.
    pub threads: usize,
    /// Wall-clock limit; the job is killed when it passes it.
    pub time_limit: Option<Duration>,
    /// Folder of its `stdout.log` and `stderr.log`.
    pub log_dir: PathBuf,
    /// Extra environment variables.
    pub env: Vec<(String, String)>,
    /// Variables passed through from the loop's own environment by name, besides
    /// [`anybipe_stages::env::KEPT`] (the design stage's LLM key): a job starts from
    /// a cleared environment, so a training that runs a candidate's code never sees a key.
    pub pass_env: Vec<String>,
    /// Keep the loop's whole environment instead: only for the user's own command (the
    /// deployment hook, which runs no candidate code and may need the lab's robot set-up).
    pub inherit_env: bool,
    /// A training: on a cluster it asks for the configured GPUs (`[loop.slurm] gpus`); this
    /// machine's backend gives every job a free GPU when it has any.
    pub gpu: bool,
}

/// Handle of a submitted job.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct JobId(pub usize);

/// How a job ended.
#[derive(Debug, Clone, PartialEq)]
pub enum Outcome {
    /// Exit status 0.
    Finished,
    /// A non-zero exit status.
    Failed { code: i32 },
    /// Ended by a signal it did not expect (a crash: SIGSEGV, SIGABRT, the OOM killer's SIGKILL).
    Killed { signal: i32 },
    /// Killed by the scheduler at its time limit.
    TimedOut { limit: Duration },
    /// The process could not be started (or its logs could not be created).
    SpawnFailed { message: String },
    /// A cluster ended it for using more memory than it asked for.
    OutOfMemory,
    /// A cluster lost it: its node failed, another job preempted it, someone cancelled it.
    Lost { how: String },
}

impl Outcome {
    /// Whether the job did its work.
    pub fn is_success(&self) -> bool {
        *self == Outcome::Finished
    }

    /// The cause in words, for the report and the feedback.
    pub fn describe(&self) -> String {
        match self {
            Outcome::Finished => "finished".into(),
            Outcome::Failed { code } => format!("exited with status {code}"),
            Outcome::Killed { signal } => {
                format!("killed by signal {signal} ({})", signal_name(*signal))
            }
            Outcome::TimedOut { limit } => format!("timed out after {:.1} s", limit.as_secs_f64()),
            Outcome::SpawnFailed { message } => format!("could not start: {message}"),
            Outcome::OutOfMemory => "killed for running out of memory (its memory request)".into(),
            Outcome::Lost { how } => format!("lost on the cluster: {how}"),
        }
    }
}

fn signal_name(s: i32) -> &'static str {
    match s {
        libc::SIGSEGV => "segmentation fault",
        libc::SIGABRT => "abort",
        libc::SIGKILL => "killed, e.g. out of memory",
        libc::SIGXCPU => "CPU time limit",
        libc::SIGBUS => "bus error",
        libc::SIGFPE => "arithmetic fault",
        libc::SIGTERM => "terminated",
        _ => "signal",
    }
}

/// A job that ended.
#[derive(Debug, Clone, PartialEq)]
pub struct Done {
    pub id: JobId,
    pub name: String,
    pub outcome: Outcome,
    /// Wall time from start to end.
    pub wall: Duration,
    /// Time it waited in a cluster's queue before it started (zero on this machine).
    pub queued: Duration,
    /// The GPU it was given, if any.
    pub device: Option<String>,
}

/// What [`Scheduler::wait`] saw.
#[derive(Debug, Clone, PartialEq)]
pub enum Wait {
    /// A job ended.
    Done(Done),
    /// The time passed with jobs still running or queued.
    Busy,
    /// Nothing is queued or running.
    Idle,
}

/// Where jobs run.
pub trait Scheduler {
    /// Queues a job; it starts as soon as there is room.
    fn submit(&mut self, job: Job) -> JobId;
    /// Waits at most `timeout` for the next job to end (the loop's live view redraws between).
    fn wait(&mut self, timeout: Duration) -> Wait;
    /// The jobs running now: name and how long each has run.
    fn running(&self) -> Vec<(String, Duration)>;
    /// CPU threads it shares out among jobs.
    fn capacity(&self) -> usize;
    /// Waits for the next job to end; `None` when nothing is queued or running.
    fn next_done(&mut self) -> Option<Done> {
        loop {
            match self.wait(Duration::from_secs(3600)) {
                Wait::Done(d) => return Some(d),
                Wait::Busy => continue,
                Wait::Idle => return None,
            }
        }
    }
    /// Jobs queued or running.
    fn pending(&self) -> usize;
    /// Kills every running job and drops the queue (an interrupted run).
    fn cancel_all(&mut self);
}

struct Running {
    id: JobId,
    job: Job,
    child: Child,
    started: Instant,
    device: Option<String>,
}

/// Child processes on this machine.
pub struct LocalProcesses {
    cpu_threads: usize,
    devices: Vec<String>,
    queue: VecDeque<(JobId, Job)>,
    running: Vec<Running>,
    /// Jobs that ended before they ran (could not start), reported by the next `next_done`.
    ended: VecDeque<Done>,
    next_id: usize,
    poll: Duration,
}

impl LocalProcesses {
    /// A backend with `cpu_threads` to share and these GPUs (see [`detect_gpus`]).
    pub fn new(cpu_threads: usize, devices: Vec<String>) -> Self {
        Self {
            cpu_threads: cpu_threads.max(1),
            devices,
            queue: VecDeque::new(),
            running: Vec::new(),
            ended: VecDeque::new(),
            next_id: 0,
            poll: Duration::from_millis(10),
        }
    }

    fn used_threads(&self) -> usize {
        self.running.iter().map(|r| r.job.threads.max(1)).sum()
    }

    fn free_device(&self) -> Option<String> {
        self.devices
            .iter()
            .find(|d| !self.running.iter().any(|r| r.device.as_ref() == Some(*d)))
            .cloned()
    }

    /// Starts queued jobs while there is room: threads left (a job always runs alone if it asks
    /// for more than the machine has) and, where GPUs exist, a free GPU.
    fn start_ready(&mut self) {
        while let Some((_, job)) = self.queue.front() {
            let fits = self.running.is_empty()
                || self.used_threads() + job.threads.max(1) <= self.cpu_threads;
            let device = self.free_device();
            if !fits || (!self.devices.is_empty() && device.is_none()) {
                return;
            }
            let (id, job) = self.queue.pop_front().expect("front exists");
            match spawn(&job, device.as_deref()) {
                Ok(child) => self.running.push(Running {
                    id,
                    job,
                    child,
                    started: Instant::now(),
                    device,
                }),
                Err(message) => self.ended.push_back(Done {
                    id,
                    name: job.name,
                    outcome: Outcome::SpawnFailed { message },
                    wall: Duration::ZERO,
                    queued: Duration::ZERO,
                    device,
                }),
            }
        }
    }
}

fn log_file(dir: &Path, name: &str) -> Result<std::fs::File, String> {
    let path = dir.join(name);
    std::fs::File::create(&path).map_err(|e| format!("{}: {e}", path.display()))
}

fn spawn(job: &Job, device: Option<&str>) -> Result<Child, String> {
    std::fs::create_dir_all(&job.log_dir).map_err(|e| format!("{}: {e}", job.log_dir.display()))?;
    let mut cmd = Command::new(&job.program);
    if !job.inherit_env {
        let pass: Vec<&str> = job.pass_env.iter().map(String::as_str).collect();
        cmd.env_clear().envs(anybipe_stages::env::kept(&pass));
    }
    cmd.args(&job.args)
        .stdin(Stdio::null())
        .stdout(log_file(&job.log_dir, "stdout.log")?)
        .stderr(log_file(&job.log_dir, "stderr.log")?)
        .env("ANYBIPE_THREADS", job.threads.max(1).to_string())
        .env("RAYON_NUM_THREADS", job.threads.max(1).to_string());
    if let Some(d) = device {
        cmd.env("CUDA_VISIBLE_DEVICES", d);
    }
    for (k, v) in &job.env {
        cmd.env(k, v);
    }
    // A job dies with the loop that started it (a `kill -9` of the run must not leave trainings
    // writing into the run folder while a resumed run starts them again).
    // SAFETY: prctl is async-signal-safe and touches only the calling (child) process.
    unsafe {
        use std::os::unix::process::CommandExt;
        cmd.pre_exec(|| {
            if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            Ok(())
        });
    }
    cmd.spawn()
        .map_err(|e| format!("{}: {e}", job.program.display()))
}

impl Scheduler for LocalProcesses {
    fn submit(&mut self, job: Job) -> JobId {
        let id = JobId(self.next_id);
        self.next_id += 1;
        self.queue.push_back((id, job));
        self.start_ready();
        id
    }

    fn capacity(&self) -> usize {
        self.cpu_threads
    }

    fn running(&self) -> Vec<(String, Duration)> {
        self.running
            .iter()
            .map(|r| (r.job.name.clone(), r.started.elapsed()))
            .collect()
    }

    fn wait(&mut self, timeout: Duration) -> Wait {
        let deadline = Instant::now() + timeout;
        loop {
            self.start_ready();
            if let Some(failed) = self.ended.pop_front() {
                return Wait::Done(failed);
            }
            if self.running.is_empty() {
                return Wait::Idle;
            }
            for i in 0..self.running.len() {
                let r = &mut self.running[i];
                let status = match r.child.try_wait() {
                    Ok(s) => s,
                    Err(e) => {
                        let r = self.running.swap_remove(i);
                        return Wait::Done(Done {
                            id: r.id,
                            name: r.job.name,
                            outcome: Outcome::SpawnFailed {
                                message: format!("waiting for it failed: {e}"),
                            },
                            wall: r.started.elapsed(),
                            queued: Duration::ZERO,
                            device: r.device,
                        });
                    }
                };
                let timed_out = r.job.time_limit.filter(|l| r.started.elapsed() > *l);
                if status.is_none() && timed_out.is_none() {
                    continue;
                }
                let mut r = self.running.swap_remove(i);
                let outcome = match (status, timed_out) {
                    (Some(s), _) => exit_outcome(s),
                    (None, Some(limit)) => {
                        let _ = r.child.kill();
                        let _ = r.child.wait();
                        Outcome::TimedOut { limit }
                    }
                    (None, None) => unreachable!("skipped above"),
                };
                return Wait::Done(Done {
                    id: r.id,
                    name: r.job.name,
                    outcome,
                    wall: r.started.elapsed(),
                    queued: Duration::ZERO,
                    device: r.device,
                });
            }
            if Instant::now() >= deadline {
                return Wait::Busy;
            }
            std::thread::sleep(self.poll);
        }
    }

    fn pending(&self) -> usize {
        self.queue.len() + self.running.len() + self.ended.len()
    }

    fn cancel_all(&mut self) {
        self.queue.clear();
        self.ended.clear();
        for r in &mut self.running {
            let _ = r.child.kill();
            let _ = r.child.wait();
        }
        self.running.clear();
    }
}

impl Drop for LocalProcesses {
    fn drop(&mut self) {
        self.cancel_all();
    }
}

fn exit_outcome(s: std::process::ExitStatus) -> Outcome {
    use std::os::unix::process::ExitStatusExt;
    match (s.code(), s.signal()) {
        (Some(0), _) => Outcome::Finished,
        (Some(code), _) => Outcome::Failed { code },
        (None, Some(signal)) => Outcome::Killed { signal },
        (None, None) => Outcome::Failed { code: -1 },
    }
}

/// The GPUs of this machine: `ANYBIPE_GPUS` (comma-separated ids; empty for none) when set, else
/// the NVIDIA driver's list in `/proc/driver/nvidia/gpus`, else none.
pub fn detect_gpus() -> Vec<String> {
    if let Ok(list) = std::env::var("ANYBIPE_GPUS") {
        return list
            .split(',')
            .map(str::trim)
            .filter(|s| !s.is_empty())
            .map(String::from)
            .collect();
    }
    match std::fs::read_dir("/proc/driver/nvidia/gpus") {
        Ok(entries) => (0..entries.count()).map(|i| i.to_string()).collect(),
        Err(_) => Vec::new(),
    }
}
