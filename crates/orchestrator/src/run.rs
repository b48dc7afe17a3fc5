//! Algorithm 1 over worker processes: per iteration, the design round (LLM or offline designer),
//! the training of every runnable candidate in parallel under the supervisor, the selection score,
//! the twin evaluation and SA of the top ceil(c_bs * K), and the best candidate that passed SA
//! becoming pi_ref for the next iteration, whose design round gets the best candidate's feedback.
//! Every stage is a child process of the `anybipe` binary (training sandboxes itself), and every
//! stage is skipped when its output already exists, so a rerun after a crash continues where the
//! run stopped without redoing work (and the design stage replays the LLM's answers from its cache).
use crate::config::{LoopConfig, SupervisorKind};
use crate::costs::{Costs, StageCost};
use crate::live::{JobView, LiveView, Observer, training_eta};
use crate::manifest::{
    BEST_DIR, BEST_REWARD_FILE, Best, CandidateRecord, DESIGN_DIR, EVAL_DIR, IterationRecord,
    LOGS_DIR, MANIFEST_FILE, Manifest, REFERENCE_DIR, TRAIN_DIR, Training, iteration_dir,
};
use crate::scheduler::{Done, Job, Outcome, Scheduler, Wait};
use crate::supervisor::{self, Decision, Divergence, Progress, Supervision};
use anybipe_runfiles::evaluation::{EVALUATION_FILE, Evaluation, FEEDBACK_FILE, Light};
use anybipe_runfiles::round::{ROUND_FILE, RoundReport, SOURCE_FILE};
use anybipe_runfiles::{
    POLICY_FILE, SELECTION_FILE, Selection, TRAINING_FAILURES_FILE, TrainingFailure,
};
use anybipe_stages::{DesignArgs, EvalArgs, Stage, TrainArgs};
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::{Duration, SystemTime, UNIX_EPOCH};

/// What stops a run (a candidate's failure never does).
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// A file of the run could not be read or written.
    #[error("{path}: {message}")]
    File { path: PathBuf, message: String },
    /// A stage that the whole iteration needs failed (the design round).
    #[error("iteration {iteration}: {stage} failed: {cause} (log: {log})")]
    Stage {
        iteration: usize,
        stage: &'static str,
        cause: String,
        log: PathBuf,
    },
}

/// The best of the evaluated candidates `top` (in score order) that passed SA's base level: one
/// that walks in the twin before one that stands (a safe policy that stands still is useless, and
/// as pi_ref it teaches the next iteration to stand), then by score.
pub fn choose_best_safe(
    top: &[String],
    records: &BTreeMap<String, CandidateRecord>,
) -> Option<String> {
    let safe: Vec<&String> = top
        .iter()
        .filter(|n| {
            records
                .get(*n)
                .and_then(|r| r.light)
                .is_some_and(Light::deployable)
        })
        .collect();
    let walks = |n: &&&String| records[**n].gait.is_some_and(|g| g.walks());
    safe.iter()
        .find(walks)
        .or(safe.first())
        .map(|n| (*n).clone())
}

fn file_err(path: &Path, e: impl std::fmt::Display) -> RunError {
    RunError::File {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

fn read_json<T: serde::de::DeserializeOwned>(path: &Path) -> Result<T, RunError> {
    anybipe_runfiles::read_json(path).map_err(|e| file_err(path, e))
}

fn write_json<T: Serialize>(path: &Path, v: &T) -> Result<(), RunError> {
    anybipe_runfiles::write_json(path, v).map_err(|e| file_err(path, e))
}

/// Everything a run needs.
pub struct Runner<'a> {
    /// The `anybipe` binary that runs each stage.
    pub exe: PathBuf,
    pub task: PathBuf,
    pub out: PathBuf,
    pub cfg: LoopConfig,
    /// `provider:model`, or None for the task's `[llm]` (or the offline designer).
    pub llm: Option<String>,
    pub scheduler: &'a mut dyn Scheduler,
    /// Told every event (stage starts and ends) and, while jobs run, the live view.
    pub observer: &'a mut dyn Observer,
    /// The stage costs so far (`costs.json`, loaded by [`Runner::run`]).
    costs: Costs,
    /// What each submitted job is, by job name, for the live view and the costs.
    watched: BTreeMap<String, Watched>,
    /// Training iterations the later rungs of the current iteration will still run (the ETA).
    later_training: usize,
}

/// What the loop knows of a submitted job.
#[derive(Debug, Clone, PartialEq)]
struct Watched {
    iteration: Option<usize>,
    /// `design`, `train`, `eval` or `deploy`.
    stage: &'static str,
    candidate: Option<String>,
    /// For trainings: the folder (its `progress.json`), where it starts and the target.
    dir: Option<PathBuf>,
    from: usize,
    target: Option<usize>,
}

impl Watched {
    /// A job that is not a training.
    fn stage(iteration: Option<usize>, stage: &'static str, candidate: Option<&str>) -> Self {
        Self {
            iteration,
            stage,
            candidate: candidate.map(str::to_string),
            dir: None,
            from: 0,
            target: None,
        }
    }
}

/// What the evaluation stage found for one candidate.
#[derive(Debug, Default)]
struct Evaluated {
    /// SA's light, when the evaluation ran.
    light: Option<Light>,
    /// Why there is none although the evaluation was to run.
    error: Option<String>,
    /// What happened in reality (logs evaluated, or why there are none).
    reality: Option<String>,
}

impl Evaluated {
    fn light(light: Light, reality: Option<String>) -> Self {
        Self {
            light: Some(light),
            error: None,
            reality,
        }
    }
}

fn s(p: &Path) -> String {
    p.display().to_string()
}

/// The iteration a training folder's last finished `anybipe train` reached (0: none).
fn trained_to(dir: &Path) -> usize {
    selection(dir).map_or(0, |s| s.iteration)
}

/// A training folder's `selection.json` (none before its first `anybipe train` ended with a score).
fn selection(dir: &Path) -> Result<Selection, RunError> {
    read_json(&dir.join(SELECTION_FILE))
}

impl<'a> Runner<'a> {
    /// A loop that runs stages with `exe` (the `anybipe` binary) on `scheduler`, telling
    /// `observer` what happens.
    pub fn new(
        exe: PathBuf,
        task: PathBuf,
        out: PathBuf,
        cfg: LoopConfig,
        llm: Option<String>,
        scheduler: &'a mut dyn Scheduler,
        observer: &'a mut dyn Observer,
    ) -> Self {
        Self {
            exe,
            task,
            out,
            cfg,
            llm,
            scheduler,
            observer,
            costs: Costs::default(),
            watched: BTreeMap::new(),
            later_training: 0,
        }
    }

    /// `anybipe train` of `reward` (`reference` or a file) into `out` up to `target`, continuing
    /// a checkpoint that is there, pulled by `pi_ref` (a `--reference` spec) when there is one.
    fn train_stage(
        &self,
        reward: &str,
        out: &Path,
        target: usize,
        pi_ref: Option<&str>,
        threads: usize,
    ) -> Stage {
        let mut a = TrainArgs::new(self.task.clone(), reward.to_string(), out.to_path_buf());
        a.iterations = Some(target);
        a.threads = Some(threads.max(1));
        a.envs = (self.cfg.envs > 0).then_some(self.cfg.envs);
        a.resume = anybipe_runfiles::checkpoints::latest_checkpoint(out).is_some();
        a.reference = pi_ref.map(str::to_string);
        Stage::Train(a)
    }

    /// A job that runs `stage` with the `anybipe` binary.
    fn job(&self, name: &str, stage: &Stage, threads: usize, logs: &Path) -> Job {
        self.job_with_args(name, stage.to_args(), threads, logs)
    }

    fn job_with_args(&self, name: &str, args: Vec<String>, threads: usize, logs: &Path) -> Job {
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
        }
    }

    fn submit(&mut self, job: Job, what: Watched) {
        self.watched.insert(job.name.clone(), what);
        self.scheduler.submit(job);
    }

    /// Waits for the next job to end, drawing the live view meanwhile, and records its cost.
    fn next_done(&mut self) -> Option<Done> {
        loop {
            match self.scheduler.wait(Duration::from_millis(500)) {
                Wait::Busy => self.draw(),
                Wait::Idle => return None,
                Wait::Done(done) => {
                    if let Some(w) = self.watched.remove(&done.name) {
                        let now = SystemTime::now()
                            .duration_since(UNIX_EPOCH)
                            .map_or(0.0, |d| d.as_secs_f64());
                        self.costs.jobs.push(StageCost {
                            iteration: w.iteration,
                            stage: w.stage.to_string(),
                            candidate: w.candidate,
                            target: w.target,
                            start_unix: now - done.wall.as_secs_f64(),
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
    fn draw(&mut self) {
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
                stage: w.stage.to_string(),
                elapsed_s: elapsed.as_secs_f64(),
                target: w.target,
                progress: w.dir.as_deref().and_then(anybipe_runfiles::Progress::read),
            });
        }
        let queued_iterations: usize = self
            .watched
            .iter()
            .filter(|(n, w)| w.stage == "train" && !running.iter().any(|(r, _)| r == *n))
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
    fn run_one(&mut self, job: Job, what: Watched) -> (Outcome, PathBuf) {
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

    /// The real-robot logs of a candidate that passed SA in the twin: the deployment hook's log
    /// (the hook runs once; its log is kept) and the logs in `<reality_logs>/iter_<i>/<name>/`,
    /// with why the hook gave none when it was configured and failed.
    fn reality_logs(
        &mut self,
        i: usize,
        name: &str,
        policy: &Path,
        eval: &Path,
        logs: &Path,
    ) -> (Vec<PathBuf>, Option<String>) {
        let mut found = Vec::new();
        let mut problem = None;
        if !self.cfg.deploy_hook.is_empty() {
            let log = eval.join("reality").join("deploy.mcap");
            if !log.exists() {
                (self.observer).event(&format!(
                    "iteration {i}: deployment hook for {name} (passed SA in the twin)"
                ));
                let mut job = self.job_with_args(
                    &format!("deploy_{name}"),
                    vec!["-c".into(), self.cfg.deploy_hook.clone()],
                    1,
                    logs,
                );
                job.program = PathBuf::from("/bin/sh");
                // The user's own command: it gets the user's environment (ROS, robot set-up).
                job.inherit_env = true;
                job.env = vec![
                    ("ANYBIPE_POLICY".into(), s(policy)),
                    ("ANYBIPE_TASK".into(), s(&self.task)),
                    ("ANYBIPE_ITERATION".into(), i.to_string()),
                    ("ANYBIPE_CANDIDATE".into(), name.to_string()),
                    ("ANYBIPE_LOG".into(), s(&log)),
                ];
                let _ = std::fs::create_dir_all(eval.join("reality"));
                let (outcome, stderr) =
                    self.run_one(job, Watched::stage(Some(i), "deploy", Some(name)));
                if !outcome.is_success() {
                    problem = Some(format!(
                        "deployment hook {} (log: {})",
                        outcome.describe(),
                        stderr.display()
                    ));
                } else if !log.exists() {
                    problem = Some(format!(
                        "the deployment hook wrote no log at {}",
                        log.display()
                    ));
                }
            }
            if log.exists() {
                found.push(log);
            }
        }
        if !self.cfg.reality_logs.is_empty() {
            let dir = iteration_dir(Path::new(&self.cfg.reality_logs), i).join(name);
            let mut in_dir: Vec<PathBuf> = std::fs::read_dir(&dir)
                .into_iter()
                .flatten()
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| p.extension().is_some_and(|x| x == "mcap"))
                .collect();
            in_dir.sort();
            found.extend(in_dir);
        }
        (found, problem)
    }

    /// `anybipe eval` of a candidate's policy into `out`, with real-robot logs when given.
    fn eval_job(
        &self,
        job: &str,
        policy: &Path,
        reward: &Path,
        out: &Path,
        logs: &[PathBuf],
        log_dir: &Path,
    ) -> Job {
        let mut a = EvalArgs::new(
            Some(policy.to_path_buf()),
            self.task.clone(),
            s(reward),
            out.to_path_buf(),
        );
        a.logs = logs.to_vec();
        a.overwrite = true;
        self.job(job, &Stage::Eval(a), 1, log_dir)
    }

    /// Twin evaluation and SA of one selected candidate (skipped when its evaluation exists),
    /// then, if it passed SA's base level, its reality logs.
    fn evaluate(
        &mut self,
        i: usize,
        name: &str,
        policy: &Path,
        reward: &Path,
        e: &Path,
        logs: &Path,
    ) -> Evaluated {
        let file = e.join(EVALUATION_FILE);
        if !file.exists() && policy.exists() {
            (self.observer).event(&format!("iteration {i}: twin evaluation and SA of {name}"));
            let job = self.eval_job(&format!("eval_{name}"), policy, reward, e, &[], logs);
            let (outcome, _) = self.run_one(job, Watched::stage(Some(i), "eval", Some(name)));
            if !outcome.is_success() {
                return Evaluated {
                    error: Some(format!("evaluation failed: {}", outcome.describe())),
                    ..Evaluated::default()
                };
            }
        }
        let Ok(ev) = read_json::<Evaluation>(&file) else {
            return Evaluated::default();
        };
        let twin_light = ev.light();
        if !twin_light.deployable() {
            let why = "not deployed: failed SA in the twin".to_string();
            return Evaluated::light(twin_light, Some(why));
        }
        if !ev.reality.is_empty() {
            let n = ev.reality.len();
            let done = format!("{n} real-robot log(s) evaluated");
            return Evaluated::light(twin_light, Some(done));
        }
        // Only what passed SA in the twin may go to a robot.
        let (found, mut problem) = self.reality_logs(i, name, policy, e, logs);
        if !found.is_empty() {
            (self.observer).event(&format!(
                "iteration {i}: reality evaluation of {name} ({} logs)",
                found.len()
            ));
            let job = self.eval_job(&format!("reality_{name}"), policy, reward, e, &found, logs);
            let (outcome, log) = self.run_one(job, Watched::stage(Some(i), "eval", Some(name)));
            if !outcome.is_success() {
                problem = Some(format!(
                    "reality evaluation {} (log: {})",
                    outcome.describe(),
                    log.display()
                ));
            }
        }
        match read_json::<Evaluation>(&file) {
            Ok(ev) if !ev.reality.is_empty() => Evaluated::light(
                ev.light(),
                Some(format!("{} real-robot log(s) evaluated", ev.reality.len())),
            ),
            _ => Evaluated::light(twin_light, problem),
        }
    }

    /// R_ref first: the robot's human-engineered reward (pulled by the user's reference `pi_ref`,
    /// if any) trained alone on all the run's threads, its policy evaluated in the twin with SA
    /// (twin only: R_ref is the baseline, not a candidate for a robot). With
    /// `reference_until_walks`, a policy that does not walk yet trains on in steps of a sixth of
    /// R_ref's length, up to half as long again: the first iteration's teacher must walk.
    /// Returns its record and its last evaluation's folder (`reference/eval_<iteration>`).
    fn reference_stage(
        &mut self,
        pi_ref: Option<&str>,
    ) -> Result<(CandidateRecord, PathBuf), RunError> {
        let dir = self.out.join(REFERENCE_DIR);
        let length = self.cfg.reference_target();
        let step = (length / 6).max(1);
        let most = if self.cfg.reference_until_walks {
            length + length / 2
        } else {
            length
        };
        let mut target = length;
        loop {
            self.train_reference(&dir, target, pi_ref)?;
            let eval = dir.join(format!("eval_{target}"));
            let file = eval.join(EVALUATION_FILE);
            let mut error = None;
            // A folder trained past `target` without its evaluation went on because it did not
            // walk there; the policy of that iteration is gone, so it is not evaluated again.
            if !file.exists() && trained_to(&dir) == target {
                (self.observer).event(&format!(
                    "reference reward: twin evaluation and SA of its policy at iteration {target}"
                ));
                let job = self.eval_job(
                    &format!("eval_reference_{target}"),
                    &dir.join(POLICY_FILE),
                    Path::new("reference"),
                    &eval,
                    &[],
                    &self.out.join(LOGS_DIR),
                );
                let what = Watched::stage(None, "eval", Some("reference"));
                let (outcome, _) = self.run_one(job, what);
                if !outcome.is_success() {
                    error = Some(format!("evaluation failed: {}", outcome.describe()));
                }
            }
            let ev = read_json::<Evaluation>(&file).ok();
            let gait = ev.as_ref().and_then(|e| e.gait());
            let moved = gait.map_or("was not measured in the twin".into(), |g| g.describe());
            if !gait.is_some_and(|g| g.walks()) && target + step <= most {
                (self.observer).event(&format!(
                    "reference reward: at iteration {target} it {moved}: training on to {}",
                    target + step
                ));
                target += step;
                continue;
            }
            let sel = selection(&dir)?;
            let record = CandidateRecord {
                name: "reference".into(),
                category: "reference".into(),
                trained_to: sel.iteration,
                e_train: Some(sel.e_train),
                score: Some(sel.score),
                training: Training::Complete,
                light: ev
                    .as_ref()
                    .map(Evaluation::light)
                    .filter(|_| error.is_none()),
                evaluation_error: error,
                reality: None,
                gait,
            };
            (self.observer).event(&format!(
                "reference reward: iteration {target}, SA {}, it {moved}",
                record.light_text().as_deref().unwrap_or("not evaluated"),
            ));
            return Ok((record, eval));
        }
    }

    /// Trains R_ref to `target` (nothing when it is there).
    fn train_reference(
        &mut self,
        dir: &Path,
        target: usize,
        pi_ref: Option<&str>,
    ) -> Result<(), RunError> {
        let from = trained_to(dir);
        if from >= target {
            return Ok(());
        }
        (self.observer).event(&format!("reference reward: training to iteration {target}"));
        // It trains alone; training is deterministic at any thread count.
        let threads = match self.cfg.reference_threads {
            0 => self.scheduler.capacity().max(1),
            n => n,
        };
        let stage = self.train_stage("reference", dir, target, pi_ref, threads);
        let what = Watched {
            dir: Some(dir.to_path_buf()),
            from,
            target: Some(target),
            ..Watched::stage(None, "train", Some("reference"))
        };
        // One log per stretch: `train_reference`, then `train_reference_to_<target>`.
        let name = match from {
            0 => "train_reference".to_string(),
            _ => format!("train_reference_to_{target}"),
        };
        let mut job = self.job(&name, &stage, threads, &self.out.join(LOGS_DIR));
        // Its time limit grows with its length against a candidate's.
        let scale = target as f64 / self.cfg.train_iterations as f64;
        job.time_limit = Some(Duration::from_secs_f64(
            self.cfg.time_limit_s as f64 * scale.max(1.0),
        ));
        let (outcome, log) = self.run_one(job, what);
        if !outcome.is_success() {
            return Err(RunError::Stage {
                iteration: 0,
                stage: "the reference reward's training",
                cause: outcome.describe(),
                log,
            });
        }
        Ok(())
    }

    /// Runs Algorithm 1 to the end (or continues it), writing `manifest.json` after every stage.
    pub fn run(&mut self) -> Result<Manifest, RunError> {
        std::fs::create_dir_all(&self.out).map_err(|e| file_err(&self.out, e))?;
        let manifest_path = self.out.join(MANIFEST_FILE);
        self.costs = Costs::load(&self.out);
        let mut manifest = Manifest::default();
        // The teacher as an `anybipe train --reference` spec: the user's `[loop] reference` until
        // a policy of this run replaces it.
        let mut pi_ref: Option<String> =
            (!self.cfg.reference.is_empty()).then(|| self.cfg.reference.clone());
        // (design dir, best name, its training dir, its evaluation dir) of the last iteration.
        let mut previous: Option<(PathBuf, String, PathBuf, PathBuf)> = None;
        // Its training failures (`training_failures.json`), fed back with them.
        let mut failures_file: Option<PathBuf> = None;
        // R_ref's training and evaluation folders: the first iteration's feedback.
        let mut reference_feedback: Option<(PathBuf, PathBuf)> = None;
        // Whether pi_ref walks in the twin: a candidate that stands does not replace a teacher
        // that walks (it would teach standing), and the run's best follows the same rule.
        let mut teacher_walks = false;
        let mut best_walks = false;
        if self.cfg.reference_first {
            let (record, eval) = self.reference_stage(pi_ref.as_deref())?;
            let dir = self.out.join(REFERENCE_DIR);
            pi_ref = Some(format!("onnx:{}", s(&dir.join(POLICY_FILE))));
            teacher_walks = record.gait.is_some_and(|g| g.walks());
            reference_feedback = Some((dir, eval));
            manifest.reference = Some(record);
            write_json(&manifest_path, &manifest)?;
        }
        for i in 0..self.cfg.iterations {
            let dir = iteration_dir(&self.out, i);
            let logs = dir.join(LOGS_DIR);
            let design = dir.join(DESIGN_DIR);
            if !design.join(ROUND_FILE).exists() {
                (self.observer).event(&format!("iteration {i}: design round (K = {})", self.cfg.k));
                let mut a = DesignArgs::new(self.task.clone(), design.clone());
                a.k = Some(self.cfg.k);
                a.temperature = Some(self.cfg.temperature);
                a.seed = self.cfg.seed + i as u64;
                a.llm = self.llm.clone();
                if let Some((pd, best, train, eval)) = &previous {
                    a.previous = Some(pd.clone());
                    a.trained = Some(train.clone());
                    a.best = Some(best.clone());
                    a.evaluation = eval.join(FEEDBACK_FILE).exists().then(|| eval.clone());
                    a.training_failures = failures_file.clone();
                } else if let Some((train, eval)) = &reference_feedback {
                    a.reference_run = Some(train.clone());
                    a.evaluation = eval.join(FEEDBACK_FILE).exists().then(|| eval.clone());
                }
                let threads = self.cfg.threads_per_job.max(1);
                let mut job = self.job("design", &Stage::Design(a), threads, &logs);
                // The design stage alone talks to the LLM: it alone gets the key.
                job.pass_env = anybipe_stages::env::design_env_vars(&self.task);
                let (outcome, log) = self.run_one(job, Watched::stage(Some(i), "design", None));
                if !outcome.is_success() {
                    return Err(RunError::Stage {
                        iteration: i,
                        stage: "the design round",
                        cause: outcome.describe(),
                        log,
                    });
                }
            }
            let round: RoundReport = read_json(&design.join(ROUND_FILE))?;
            let mut records: BTreeMap<String, CandidateRecord> = round
                .candidates
                .iter()
                .map(|c| {
                    (
                        c.name.clone(),
                        CandidateRecord {
                            name: c.name.clone(),
                            category: c.category.label().to_string(),
                            trained_to: 0,
                            e_train: None,
                            score: None,
                            training: if c.category.is_runnable() {
                                Training::NotTrained
                            } else {
                                Training::NotRunnable
                            },
                            light: None,
                            evaluation_error: None,
                            reality: None,
                            gait: None,
                        },
                    )
                })
                .collect();
            let sources: BTreeMap<String, PathBuf> = round
                .candidates
                .iter()
                .filter(|c| c.category.is_runnable())
                .map(|c| (c.name.clone(), c.dir.join(SOURCE_FILE)))
                .collect();
            let train_dir = |name: &str| dir.join(TRAIN_DIR).join(name);
            // Training under the supervisor.
            let supervision = match self.cfg.supervisor {
                SupervisorKind::Fixed => Supervision::Fixed,
                SupervisorKind::Halving => Supervision::Halving {
                    rungs: self.cfg.rungs,
                    keep: self.cfg.keep,
                    // Trainings that run at once, when the survivors are to fill their waves.
                    wave: if self.cfg.fill_waves {
                        self.scheduler.capacity() / self.cfg.threads_per_job.max(1)
                    } else {
                        1
                    },
                },
            };
            let rungs = supervisor::rungs(&supervision, self.cfg.train_iterations);
            let divergence = Divergence {
                min_std: self.cfg.divergence_min_std,
                min_episode_steps: self.cfg.divergence_min_episode_steps,
            };
            let mut alive: Vec<String> = sources.keys().cloned().collect();
            for (r, &target) in rungs.iter().enumerate() {
                // Survivors of the later rungs still train their increments.
                let mut n = alive.len();
                self.later_training = 0;
                for w in rungs[r..].windows(2) {
                    n = supervisor::survivors(&supervision, n);
                    self.later_training += n * (w[1] - w[0]);
                }
                (self.observer).event(&format!(
                    "iteration {i}: training {} candidates to iteration {target}",
                    alive.len()
                ));
                for name in &alive {
                    let t = train_dir(name);
                    if trained_to(&t) >= target {
                        continue;
                    }
                    let stage = self.train_stage(
                        &s(&sources[name]),
                        &t,
                        target,
                        pi_ref.as_deref(),
                        self.cfg.threads_per_job,
                    );
                    let job = self.job(
                        &format!("train_{name}"),
                        &stage,
                        self.cfg.threads_per_job,
                        &logs,
                    );
                    let what = Watched {
                        dir: Some(t.clone()),
                        from: trained_to(&t),
                        target: Some(target),
                        ..Watched::stage(Some(i), "train", Some(name))
                    };
                    self.submit(job, what);
                }
                while let Some(done) = self.next_done() {
                    let name = done.name.trim_start_matches("train_").to_string();
                    if !done.outcome.is_success() {
                        let rec = records.get_mut(&name).expect("a candidate of the round");
                        rec.training = Training::Failed {
                            cause: done.outcome.describe(),
                        };
                        alive.retain(|a| *a != name);
                    }
                }
                let mut progress: BTreeMap<String, Progress> = BTreeMap::new();
                for name in alive.clone() {
                    let sel = selection(&train_dir(&name));
                    let rec = records.get_mut(&name).expect("a candidate of the round");
                    match sel {
                        Ok(v) => {
                            rec.trained_to = v.iteration;
                            rec.e_train = Some(v.e_train);
                            rec.score = Some(v.score);
                            progress.insert(
                                name.clone(),
                                Progress {
                                    e_train: rec.e_train,
                                    noise_std: f64::from(v.noise_std),
                                    episode_steps: f64::from(v.episode_steps),
                                    non_finite: !v.finite,
                                },
                            );
                        }
                        Err(_) => {
                            rec.training = Training::NoScore;
                            alive.retain(|a| *a != name);
                        }
                    }
                }
                let decisions = supervisor::decide(&supervision, &divergence, &rungs, r, &progress);
                for (name, d) in decisions {
                    let rec = records.get_mut(&name).expect("a candidate of the round");
                    match d {
                        Decision::Continue(_) => {}
                        Decision::Complete => rec.training = Training::Complete,
                        Decision::Stopped(stop) => {
                            rec.training = Training::Stopped { stop };
                            alive.retain(|a| *a != name);
                        }
                    }
                }
            }
            // Trainings that crashed, timed out, diverged or never scored go back to the LLM.
            let failed: Vec<TrainingFailure> = records
                .values()
                .filter(|r| r.training.failed())
                .map(|r| TrainingFailure {
                    name: r.name.clone(),
                    cause: r.training.to_string(),
                })
                .collect();
            let file = dir.join(TRAINING_FAILURES_FILE);
            write_json(&file, &failed)?;
            failures_file = (!failed.is_empty()).then_some(file);
            // Selection: the top ceil(c_bs * K) by score go to the twin and SA.
            let mut scored: Vec<(String, f64)> = records
                .values()
                .filter_map(|r| r.score.map(|s| (r.name.clone(), s)))
                .collect();
            scored.sort_by(|a, b| b.1.partial_cmp(&a.1).unwrap_or(std::cmp::Ordering::Equal));
            let top: Vec<String> = scored
                .iter()
                .take(self.cfg.evaluated(self.cfg.k))
                .map(|(n, _)| n.clone())
                .collect();
            let eval_dir = |name: &str| dir.join(EVAL_DIR).join(name);
            for name in &top {
                let policy = train_dir(name).join(POLICY_FILE);
                let found = self.evaluate(i, name, &policy, &sources[name], &eval_dir(name), &logs);
                let rec = records.get_mut(name).expect("a candidate of the round");
                rec.light = found.light;
                rec.evaluation_error = found.error;
                rec.reality = found.reality;
                rec.gait = read_json::<Evaluation>(&eval_dir(name).join(EVALUATION_FILE))
                    .ok()
                    .and_then(|e| e.gait());
            }
            let best = scored.first().map(|(n, _)| n.clone());
            let best_safe = choose_best_safe(&top, &records);
            if let Some(b) = &best_safe {
                let policy = train_dir(b).join(POLICY_FILE);
                let walks = records[b].gait.is_some_and(|g| g.walks());
                if walks || !teacher_walks {
                    pi_ref = Some(format!("onnx:{}", s(&policy)));
                    teacher_walks = walks;
                }
                if walks || !best_walks {
                    best_walks = walks;
                    manifest.best = Some(Best {
                        iteration: i,
                        name: b.clone(),
                        score: records[b].score.unwrap_or(f64::NAN),
                        policy,
                        reward: sources[b].clone(),
                    });
                }
            }
            if let Some(b) = &best {
                previous = Some((design.clone(), b.clone(), train_dir(b), eval_dir(b)));
            }
            let (sr0, sr1) = round.success_rates();
            (self.observer).event(&format!(
                "iteration {i}: SR {:.0} % -> {:.0} %, best {} ({}), best passing SA: {}{}",
                100.0 * sr0,
                100.0 * sr1,
                best.as_deref().unwrap_or("none"),
                best.as_ref()
                    .and_then(|b| records[b].score)
                    .map_or("no score".into(), |s| format!("score {s:.3}")),
                best_safe.as_deref().unwrap_or("none"),
                best_safe
                    .as_ref()
                    .and_then(|b| records[b].gait)
                    .map_or(String::new(), |g| format!(" ({})", g.describe()))
            ));
            manifest.iterations.truncate(i);
            manifest.iterations.push(IterationRecord {
                index: i,
                source: round.source.clone(),
                success_rate: (sr0, sr1),
                candidates: records.into_values().collect(),
                best,
                best_safe,
            });
            write_json(&manifest_path, &manifest)?;
        }
        manifest.finished = true;
        if let Some(b) = &manifest.best {
            let dest = self.out.join(BEST_DIR);
            std::fs::create_dir_all(&dest).map_err(|e| file_err(&dest, e))?;
            for (from, to) in [(&b.policy, POLICY_FILE), (&b.reward, BEST_REWARD_FILE)] {
                let bytes = std::fs::read(from).map_err(|e| file_err(from, e))?;
                anybipe_runfiles::write_atomic(&dest.join(to), &bytes)
                    .map_err(|e| file_err(&dest.join(to), e))?;
            }
        }
        write_json(&manifest_path, &manifest)?;
        Ok(manifest)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn record(name: &str, light: Option<&str>, forward: Option<f64>) -> CandidateRecord {
        CandidateRecord {
            name: name.into(),
            category: "runnable".into(),
            trained_to: 100,
            e_train: Some(0.5),
            score: Some(0.5),
            training: Training::Complete,
            light: light.and_then(Light::from_name),
            evaluation_error: None,
            reality: None,
            gait: forward.map(|f| anybipe_runfiles::evaluation::Gait {
                forward: f,
                commanded: 1.0,
                survived_s: 40.0,
                planned_s: 40.0,
                fell: false,
            }),
        }
    }

    #[test]
    fn the_best_safe_policy_is_one_that_walks_before_one_that_stands() {
        let records: BTreeMap<String, CandidateRecord> = [
            record("stands", Some("green"), Some(-0.02)),
            record("walks", Some("yellow"), Some(0.8)),
            record("red_walker", Some("red"), Some(0.9)),
            record("unmeasured", Some("green"), None),
        ]
        .into_iter()
        .map(|r| (r.name.clone(), r))
        .collect();
        let top = |names: &[&str]| names.iter().map(|n| n.to_string()).collect::<Vec<_>>();
        // In score order the standing policy comes first; the walking one is chosen.
        assert_eq!(
            choose_best_safe(&top(&["red_walker", "stands", "walks"]), &records).as_deref(),
            Some("walks")
        );
        // Without a walker, the best safe by score (SA still decides what may be deployed).
        assert_eq!(
            choose_best_safe(&top(&["red_walker", "stands", "unmeasured"]), &records).as_deref(),
            Some("stands")
        );
        assert_eq!(choose_best_safe(&top(&["red_walker"]), &records), None);
    }
}
