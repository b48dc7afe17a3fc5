//! Algorithm 1 over worker processes: per iteration, the design round (LLM or offline designer),
//! the training of every runnable candidate in parallel under the supervisor, the selection score,
//! the twin evaluation and SA of the top ceil(c_bs * K), and the best candidate that passed SA
//! becoming pi_ref for the next iteration, whose design round gets the best candidate's feedback.
//! Every stage is a child process of the `anybipe` binary (training sandboxes itself), and every
//! stage is skipped when its output already exists, so a rerun after a crash continues where the
//! run stopped without redoing work (and the design stage replays the LLM's answers from its cache).
mod evaluate;
mod jobs;
mod reference;

use crate::config::{LoopConfig, SupervisorKind};
use crate::costs::{Costs, JobKind};
use crate::live::Observer;
use crate::manifest::{
    BEST_DIR, BEST_REWARD_FILE, Best, CandidateRecord, DESIGN_DIR, EVAL_DIR, IterationRecord,
    LOGS_DIR, MANIFEST_FILE, Manifest, REFERENCE_DIR, TRAIN_DIR, Training, iteration_dir,
};
use crate::scheduler::Scheduler;
use crate::training_supervisor::{self as supervisor, Decision, Divergence, Progress, Supervision};
use anybipe_runfiles::evaluation::{EVALUATION_FILE, Evaluation, FEEDBACK_FILE, Light};
use anybipe_runfiles::round::{ROUND_FILE, RoundReport, SOURCE_FILE};
use anybipe_runfiles::{
    POLICY_FILE, SELECTION_FILE, Selection, TRAINING_FAILURES_FILE, TrainingFailure,
};
use anybipe_stages::{DesignArgs, ReferenceSpec, RewardSpec, Stage, TrainArgs};
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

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
    stage: JobKind,
    candidate: Option<String>,
    /// For trainings: the folder (its `progress.json`), where it starts and the target.
    dir: Option<PathBuf>,
    from: usize,
    target: Option<usize>,
}

impl Watched {
    /// A job that is not a training.
    fn stage(iteration: Option<usize>, stage: JobKind, candidate: Option<&str>) -> Self {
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
        reward: RewardSpec,
        out: &Path,
        target: usize,
        pi_ref: Option<&ReferenceSpec>,
        threads: usize,
    ) -> Stage {
        let mut a = TrainArgs::new(self.task.clone(), reward, out.to_path_buf());
        a.iterations = Some(target);
        a.threads = Some(threads.max(1));
        a.envs = (self.cfg.envs > 0).then_some(self.cfg.envs);
        a.resume = anybipe_runfiles::checkpoints::latest_checkpoint(out).is_some();
        a.reference = pi_ref.cloned();
        Stage::Train(a)
    }

    /// Runs Algorithm 1 to the end (or continues it), writing `manifest.json` after every stage.
    pub fn run(&mut self) -> Result<Manifest, RunError> {
        std::fs::create_dir_all(&self.out).map_err(|e| file_err(&self.out, e))?;
        self.costs = Costs::load(&self.out);
        let mut st = LoopState {
            manifest: Manifest::default(),
            pi_ref: self.cfg.reference.clone(),
            previous: None,
            failures_file: None,
            reference_feedback: None,
            teacher_walks: false,
            best_walks: false,
        };
        if self.cfg.reference_first {
            let (record, eval) = self.reference_stage(st.pi_ref.as_ref())?;
            let dir = self.out.join(REFERENCE_DIR);
            st.pi_ref = Some(ReferenceSpec::Onnx(dir.join(POLICY_FILE)));
            st.teacher_walks = record.gait.is_some_and(|g| g.walks());
            st.reference_feedback = Some((dir, eval));
            st.manifest.reference = Some(record);
            self.write_manifest(&st.manifest)?;
        }
        for i in 0..self.cfg.iterations {
            self.iteration(i, &mut st)?;
        }
        self.finish(st.manifest)
    }

    fn write_manifest(&self, manifest: &Manifest) -> Result<(), RunError> {
        write_json(&self.out.join(MANIFEST_FILE), manifest)
    }

    /// One iteration of Algorithm 1: design K candidates, train them under the supervisor, send
    /// the failed trainings back, select the top share by score, evaluate them in the twin with
    /// SA (and reality), and pass the best safe policy on as the teacher and the run's best.
    fn iteration(&mut self, i: usize, st: &mut LoopState) -> Result<(), RunError> {
        let dir = iteration_dir(&self.out, i);
        let round = self.design_round(i, &dir, st)?;
        let mut records: BTreeMap<String, CandidateRecord> = round
            .candidates
            .iter()
            .map(|c| {
                (
                    c.name.clone(),
                    CandidateRecord::designed(c.name.clone(), c.category),
                )
            })
            .collect();
        let sources: BTreeMap<String, PathBuf> = round
            .candidates
            .iter()
            .filter(|c| c.category.is_runnable())
            .map(|c| (c.name.clone(), c.dir.join(SOURCE_FILE)))
            .collect();
        if let Some(a) = &round.smoothness {
            (self.observer).event(&format!(
                "iteration {i}: the trainings add CAPS smoothness {} ({})",
                a.coef, a.reason
            ));
        }
        let smoothness = round.smoothness.as_ref().map(|a| a.coef);
        self.train_candidates(
            i,
            &dir,
            &sources,
            &mut records,
            st.pi_ref.as_ref(),
            smoothness,
        )?;
        st.failures_file = Self::record_failures(&dir, &records)?;
        let (best, top) = self.select(&records);
        for name in &top {
            let e = dir.join(EVAL_DIR).join(name);
            let policy = dir.join(TRAIN_DIR).join(name).join(POLICY_FILE);
            let found = self.evaluate(i, name, &policy, &sources[name], &e, &dir.join(LOGS_DIR));
            self.render_twin(Some(i), name, &e, &dir.join(LOGS_DIR));
            let rec = records.get_mut(name).expect("a candidate of the round");
            rec.light = found.light;
            rec.evaluation_error = found.error;
            rec.reality = found.reality;
            rec.gait = read_json::<Evaluation>(&e.join(EVALUATION_FILE))
                .ok()
                .and_then(|e| e.gait());
        }
        let best_safe = choose_best_safe(&top, &records);
        if let Some(b) = &best_safe {
            Self::pass_on(i, b, &dir, &records[b], &sources[b], st);
        }
        if let Some(b) = &best {
            st.previous = Some((
                dir.join(DESIGN_DIR),
                b.clone(),
                dir.join(TRAIN_DIR).join(b),
                dir.join(EVAL_DIR).join(b),
            ));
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
        st.manifest.iterations.truncate(i);
        st.manifest.iterations.push(IterationRecord {
            index: i,
            source: round.source.clone(),
            success_rate: (sr0, sr1),
            candidates: records.into_values().collect(),
            best,
            best_safe,
        });
        self.write_manifest(&st.manifest)
    }

    /// The design round of iteration `i` (skipped when its `round.json` exists): the first
    /// round's feedback is R_ref's training and evaluation, a later one's the previous best's
    /// with the previous iteration's failed trainings.
    fn design_round(
        &mut self,
        i: usize,
        dir: &Path,
        st: &LoopState,
    ) -> Result<RoundReport, RunError> {
        let design = dir.join(DESIGN_DIR);
        if !design.join(ROUND_FILE).exists() {
            (self.observer).event(&format!("iteration {i}: design round (K = {})", self.cfg.k));
            let mut a = DesignArgs::new(self.task.clone(), design.clone());
            a.k = Some(self.cfg.k);
            a.temperature = Some(self.cfg.temperature);
            a.seed = self.cfg.seed + i as u64;
            a.llm = self.llm.clone();
            a.template = self.cfg.template.clone();
            if let Some((pd, best, train, eval)) = &st.previous {
                a.previous = Some(pd.clone());
                a.trained = Some(train.clone());
                a.best = Some(best.clone());
                a.evaluation = eval.join(FEEDBACK_FILE).exists().then(|| eval.clone());
                a.training_failures = st.failures_file.clone();
            } else if let Some((train, eval)) = &st.reference_feedback {
                a.reference_run = Some(train.clone());
                a.evaluation = eval.join(FEEDBACK_FILE).exists().then(|| eval.clone());
            }
            let threads = self.cfg.threads_per_job.max(1);
            let mut job = self.job("design", &Stage::Design(a), threads, &dir.join(LOGS_DIR));
            // The design stage alone talks to the LLM: it alone gets the key.
            job.pass_env = anybipe_stages::env::design_env_vars(&self.task);
            let (outcome, log) = self.run_one(job, Watched::stage(Some(i), JobKind::Design, None));
            if !outcome.is_success() {
                return Err(RunError::Stage {
                    iteration: i,
                    stage: "the design round",
                    cause: outcome.describe(),
                    log,
                });
            }
        }
        read_json(&design.join(ROUND_FILE))
    }

    /// The supervisor's plan for this run's trainings.
    fn supervision(&self) -> Supervision {
        match self.cfg.supervisor {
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
        }
    }

    /// Trains every runnable candidate of iteration `i` rung by rung under the supervisor,
    /// pulled by `pi_ref` and with the round's CAPS `smoothness`, recording in `records` how far
    /// each got and how its training ended.
    fn train_candidates(
        &mut self,
        i: usize,
        dir: &Path,
        sources: &BTreeMap<String, PathBuf>,
        records: &mut BTreeMap<String, CandidateRecord>,
        pi_ref: Option<&ReferenceSpec>,
        smoothness: Option<f32>,
    ) -> Result<(), RunError> {
        let logs = dir.join(LOGS_DIR);
        let train_dir = |name: &str| dir.join(TRAIN_DIR).join(name);
        let supervision = self.supervision();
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
                let from = trained_to(&t);
                if from >= target {
                    continue;
                }
                let threads = self.cfg.threads_per_job;
                let reward = RewardSpec::File(sources[name].clone());
                let mut stage = self.train_stage(reward, &t, target, pi_ref, threads);
                if let Stage::Train(a) = &mut stage {
                    a.smoothness = smoothness;
                }
                let mut job = self.job(&format!("train_{name}"), &stage, threads, &logs);
                job.gpu = true;
                let what = Watched {
                    dir: Some(t.clone()),
                    from,
                    target: Some(target),
                    ..Watched::stage(Some(i), JobKind::Train, Some(name))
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
                let rec = records.get_mut(&name).expect("a candidate of the round");
                match selection(&train_dir(&name)) {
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
        Ok(())
    }

    /// Writes the iteration's `training_failures.json` (trainings that crashed, timed out,
    /// diverged or never scored: they go back to the LLM) and returns it when it lists any.
    fn record_failures(
        dir: &Path,
        records: &BTreeMap<String, CandidateRecord>,
    ) -> Result<Option<PathBuf>, RunError> {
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
        Ok((!failed.is_empty()).then_some(file))
    }

    /// The selection: the best candidate by score, and the top ceil(c_bs * K) by score that go
    /// to the twin and SA.
    fn select(&self, records: &BTreeMap<String, CandidateRecord>) -> (Option<String>, Vec<String>) {
        let mut scored: Vec<(String, f64)> = records
            .values()
            .filter_map(|r| r.score.map(|s| (r.name.clone(), s)))
            .collect();
        scored.sort_by(|a, b| b.1.partial_cmp(&a.1).unwrap_or(std::cmp::Ordering::Equal));
        let top = scored
            .iter()
            .take(self.cfg.evaluated(self.cfg.k))
            .map(|(n, _)| n.clone())
            .collect();
        (scored.first().map(|(n, _)| n.clone()), top)
    }

    /// The best safe candidate `name` of iteration `i` becomes the next teacher and the run's
    /// best, unless it stands where the present one walks.
    fn pass_on(
        i: usize,
        name: &str,
        dir: &Path,
        record: &CandidateRecord,
        source: &Path,
        st: &mut LoopState,
    ) {
        let policy = dir.join(TRAIN_DIR).join(name).join(POLICY_FILE);
        let walks = record.gait.is_some_and(|g| g.walks());
        if walks || !st.teacher_walks {
            st.pi_ref = Some(ReferenceSpec::Onnx(policy.clone()));
            st.teacher_walks = walks;
        }
        if walks || !st.best_walks {
            st.best_walks = walks;
            st.manifest.best = Some(Best {
                iteration: i,
                name: name.to_string(),
                score: record.score.unwrap_or(f64::NAN),
                policy,
                reward: source.to_path_buf(),
                evaluation: Some(dir.join(EVAL_DIR).join(name).join(EVALUATION_FILE)),
            });
        }
    }

    /// Marks the run finished and copies the best policy, its reward and its evaluation to
    /// `best/` (where `anybipe deploy best/policy.onnx` finds the verdict it checks).
    fn finish(&mut self, mut manifest: Manifest) -> Result<Manifest, RunError> {
        manifest.finished = true;
        if let Some(b) = &manifest.best {
            let dest = self.out.join(BEST_DIR);
            std::fs::create_dir_all(&dest).map_err(|e| file_err(&dest, e))?;
            let mut files = vec![(&b.policy, POLICY_FILE), (&b.reward, BEST_REWARD_FILE)];
            if let Some(e) = b.evaluation.as_ref().filter(|e| e.is_file()) {
                files.push((e, EVALUATION_FILE));
            }
            for (from, to) in files {
                let bytes = std::fs::read(from).map_err(|e| file_err(from, e))?;
                anybipe_runfiles::write_atomic(&dest.join(to), &bytes)
                    .map_err(|e| file_err(&dest.join(to), e))?;
            }
        }
        self.write_manifest(&manifest)?;
        Ok(manifest)
    }
}

/// What the loop carries from one iteration to the next.
struct LoopState {
    manifest: Manifest,
    /// The teacher as an `anybipe train --reference` spec: the user's `[loop] reference` until
    /// a policy of this run replaces it.
    pi_ref: Option<ReferenceSpec>,
    /// (design dir, best name, its training dir, its evaluation dir) of the last iteration.
    previous: Option<(PathBuf, String, PathBuf, PathBuf)>,
    /// Its training failures (`training_failures.json`), fed back with them.
    failures_file: Option<PathBuf>,
    /// R_ref's training and evaluation folders: the first iteration's feedback.
    reference_feedback: Option<(PathBuf, PathBuf)>,
    /// Whether pi_ref walks in the twin: a candidate that stands does not replace a teacher
    /// that walks (it would teach standing), and the run's best follows the same rule.
    teacher_walks: bool,
    best_walks: bool,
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
