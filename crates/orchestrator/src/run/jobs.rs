//! The loop's jobs: a stage as a job of the scheduler, waiting for jobs while the live view is
//! drawn, and the cost of every job that ended.
use super::{Runner, Watched};
use crate::costs::{JobKind, StageCost};
use crate::live::{JobView, LiveView, training_eta};
use crate::scheduler::{Done, Job, Outcome, Wait};
use anybipe_stages::Stage;
use std::path::{Path, PathBuf};
use std::time::{Duration, SystemTime, UNIX_EPOCH};

impl Runner<'_> {
    /// A job that runs `stage` with the `anybipe` binary.
    pub(super) fn job(&self, name: &str, stage: &Stage, threads: usize, logs: &Path) -> Job {
        self.job_with_args(name, stage.to_args(), threads, logs)
    }

    pub(super) fn job_with_args(
        &self,
        name: &str,
        args: Vec<String>,
        threads: usize,
        logs: &Path,
    ) -> Job {
        Job {
            name: name.to_string(),
            program: self.exe.clone(),
            args,
            threads,
            time_limit: Some(Duration::from_secs(self.cfg.time_limit_s)),
            log_dir: logs.join(name),
            env: vec![],
            pass_env: vec![],
            inherit_env: false,
            gpu: false,
        }
    }

    pub(super) fn submit(&mut self, job: Job, what: Watched) {
        self.watched.insert(job.name.clone(), what);
        self.scheduler.submit(job);
    }

    /// Waits for the next job to end, drawing the live view meanwhile, and records its cost.
    pub(super) fn next_done(&mut self) -> Option<Done> {
        loop {
            match self.scheduler.wait(Duration::from_millis(500)) {
                Wait::Busy => self.draw(),
                Wait::Idle => return None,
                Wait::Done(done) => {
                    if let Some(w) = self.watched.remove(&done.name) {
                        let now = SystemTime::now()
                            .duration_since(UNIX_EPOCH)
                            .map_or(0.0, |d| d.as_secs_f64());
                        let start = now - done.wall.as_secs_f64();
                        // A cluster's queue wait is a stage cost of its own, before the job's.
                        if !done.queued.is_zero() {
                            self.costs.jobs.push(StageCost {
                                iteration: w.iteration,
                                stage: JobKind::Queue,
                                candidate: w.candidate.clone(),
                                target: w.target,
                                start_unix: start - done.queued.as_secs_f64(),
                                wall_s: done.queued.as_secs_f64(),
                                outcome: format!("{} started", w.stage),
                            });
                        }
                        self.costs.jobs.push(StageCost {
                            iteration: w.iteration,
                            stage: w.stage,
                            candidate: w.candidate,
                            target: w.target,
                            start_unix: start,
                            wall_s: done.wall.as_secs_f64(),
                            outcome: done.outcome.describe(),
                        });
                        // A record, not an input: a failed write costs the report a row only.
                        let _ = self.costs.write(&self.out);
                    }
                    return Some(done);
                }
            }
        }
    }

    /// Hands the observer the jobs running now.
    pub(super) fn draw(&mut self) {
        let running = self.scheduler.running();
        let mut jobs = Vec::new();
        let mut iteration = None;
        for (name, elapsed) in &running {
            let Some(w) = self.watched.get(name) else {
                continue;
            };
            iteration = w.iteration;
            jobs.push(JobView {
                name: w.candidate.clone().unwrap_or_else(|| name.clone()),
                stage: w.stage,
                elapsed_s: elapsed.as_secs_f64(),
                target: w.target,
                progress: w.dir.as_deref().and_then(anybipe_runfiles::Progress::read),
            });
        }
        let queued_iterations: usize = self
            .watched
            .iter()
            .filter(|(n, w)| w.stage == JobKind::Train && !running.iter().any(|(r, _)| r == *n))
            .map(|(_, w)| w.target.unwrap_or(0).saturating_sub(w.from))
            .sum();
        let view = LiveView {
            iteration,
            eta_s: training_eta(&jobs, queued_iterations, self.later_training),
            queued: self.scheduler.pending().saturating_sub(running.len()),
            jobs,
        };
        self.observer.live(&view);
    }

    /// Runs one job alone and waits for it.
    pub(super) fn run_one(&mut self, job: Job, what: Watched) -> (Outcome, PathBuf) {
        let log = job.log_dir.join("stderr.log");
        self.submit(job, what);
        let mut last = Outcome::SpawnFailed {
            message: "no result".into(),
        };
        while let Some(done) = self.next_done() {
            last = done.outcome;
        }
        (last, log)
    }
}
