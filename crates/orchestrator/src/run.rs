//! Algorithm 1 over worker processes: per iteration, the design round (LLM or offline designer),
//! the training of every runnable candidate in parallel under the supervisor, the selection score,
//! the twin evaluation and SA of the top ceil(c_bs * K), and the best candidate that passed SA
//! becoming pi_ref for the next iteration, whose design round gets the best candidate's feedback.
//! Every stage is a child process of the `anybipe` binary (training sandboxes itself), and every
//! stage is skipped when its output already exists, so a rerun after a crash continues where the
//! run stopped without redoing work (and the design stage replays the LLM's answers from its cache).
use crate::config::{LoopConfig, SupervisorKind};
use crate::scheduler::{Job, Outcome, Scheduler};
use crate::supervisor::{self, Decision, Divergence, Progress, Supervision};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Duration;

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

/// One candidate's record in the manifest.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CandidateRecord {
    pub name: String,
    /// Module 1's category (`runnable`, `compile`, ...).
    pub category: String,
    /// Iterations trained, E_train and selection score at the end of its training.
    pub trained_to: usize,
    pub e_train: Option<f64>,
    pub score: Option<f64>,
    /// How its training ended: `complete`, a supervisor stop, or a job's failure.
    pub training: String,
    /// SA light of its twin evaluation, when it was among the evaluated.
    pub light: Option<String>,
}

/// One iteration's record.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct IterationRecord {
    pub index: usize,
    /// Where the candidates came from (`llm:<model>` or the offline designer).
    pub source: String,
    /// The paper's SR before and after repair.
    pub success_rate: (f64, f64),
    pub candidates: Vec<CandidateRecord>,
    /// The best candidate by score, and the best that passed SA's base level.
    pub best: Option<String>,
    pub best_safe: Option<String>,
}

/// The run's manifest (`manifest.json`): what is done.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    pub iterations: Vec<IterationRecord>,
    /// The final best policy (the last best that passed SA), when any did.
    pub best: Option<Best>,
    pub finished: bool,
}

/// The run's result.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Best {
    pub iteration: usize,
    pub name: String,
    pub score: f64,
    pub policy: PathBuf,
    pub reward: PathBuf,
}

/// Name of the manifest file.
pub const MANIFEST_FILE: &str = "manifest.json";

fn file_err(path: &Path, e: impl std::fmt::Display) -> RunError {
    RunError::File {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

fn read_json<T: serde::de::DeserializeOwned>(path: &Path) -> Result<T, RunError> {
    let bytes = std::fs::read(path).map_err(|e| file_err(path, e))?;
    serde_json::from_slice(&bytes).map_err(|e| file_err(path, e))
}

fn write_json<T: Serialize>(path: &Path, v: &T) -> Result<(), RunError> {
    let bytes = serde_json::to_vec_pretty(v).expect("serialisable");
    anybipe_sim::codec::write_atomic(path, &bytes).map_err(|e| file_err(path, e))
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
    /// Called with one line per event (stage starts and ends), for the terminal.
    pub progress: &'a mut dyn FnMut(&str),
}

fn s(p: &Path) -> String {
    p.display().to_string()
}

/// The iteration a training folder's last finished `anybipe train` reached (0: none).
fn trained_to(dir: &Path) -> usize {
    read_json::<serde_json::Value>(&dir.join("selection.json"))
        .ok()
        .and_then(|v| v["iteration"].as_u64())
        .unwrap_or(0) as usize
}

impl Runner<'_> {
    /// `anybipe train` of `reward` (`reference` or a file) into `out` up to `target`, continuing
    /// a checkpoint that is there, pulled by `pi_ref` when there is one.
    fn train_args(
        &self,
        reward: &str,
        out: &Path,
        target: usize,
        pi_ref: Option<&Path>,
    ) -> Vec<String> {
        let mut args: Vec<String> = vec![
            "train".into(),
            "--task".into(),
            s(&self.task),
            "--reward".into(),
            reward.to_string(),
            "--out".into(),
            s(out),
            "--iterations".into(),
            target.to_string(),
            "--threads".into(),
            self.cfg.threads_per_job.max(1).to_string(),
        ];
        if self.cfg.envs > 0 {
            args.extend(["--envs".into(), self.cfg.envs.to_string()]);
        }
        if anybipe_train::checkpoint::Checkpoint::latest(out).is_some() {
            args.push("--resume".into());
        }
        if let Some(p) = pi_ref {
            args.extend(["--reference".into(), format!("onnx:{}", s(p))]);
        }
        args
    }

    fn job(&self, name: &str, args: Vec<String>, threads: usize, logs: &Path) -> Job {
        Job {
            name: name.to_string(),
            program: self.exe.clone(),
            args,
            threads,
            time_limit: Some(Duration::from_secs(self.cfg.time_limit_s)),
            log_dir: logs.join(name),
            env: vec![],
        }
    }

    /// Runs one job alone and waits for it.
    fn run_one(&mut self, job: Job) -> (Outcome, PathBuf) {
        let log = job.log_dir.join("stderr.log");
        self.scheduler.submit(job);
        let mut last = Outcome::SpawnFailed {
            message: "no result".into(),
        };
        while let Some(done) = self.scheduler.next_done() {
            last = done.outcome;
        }
        (last, log)
    }

    /// Runs Algorithm 1 to the end (or continues it), writing `manifest.json` after every stage.
    pub fn run(&mut self) -> Result<Manifest, RunError> {
        std::fs::create_dir_all(&self.out).map_err(|e| file_err(&self.out, e))?;
        let manifest_path = self.out.join(MANIFEST_FILE);
        let mut manifest = Manifest::default();
        let mut pi_ref: Option<PathBuf> = None;
        // (design dir, best name, its training dir, its evaluation dir) of the last iteration.
        let mut previous: Option<(PathBuf, String, PathBuf, PathBuf)> = None;
        if self.cfg.reference_first {
            // R_ref first: the robot's human-engineered reward, whose policy is the first pi_ref.
            let dir = self.out.join("reference");
            let target = self.cfg.train_iterations;
            if trained_to(&dir) < target {
                (self.progress)(&format!("reference reward: training to iteration {target}"));
                let args = self.train_args("reference", &dir, target, None);
                let threads = self.cfg.threads_per_job.max(1);
                let (outcome, log) = self.run_one(self.job(
                    "train_reference",
                    args,
                    threads,
                    &self.out.join("logs"),
                ));
                if !outcome.is_success() {
                    return Err(RunError::Stage {
                        iteration: 0,
                        stage: "the reference reward's training",
                        cause: outcome.describe(),
                        log,
                    });
                }
            }
            pi_ref = Some(dir.join("policy.onnx"));
        }
        for i in 0..self.cfg.iterations {
            let dir = self.out.join(format!("iter_{i}"));
            let logs = dir.join("logs");
            let design = dir.join("design");
            if !design.join("round.json").exists() {
                (self.progress)(&format!("iteration {i}: design round (K = {})", self.cfg.k));
                let mut args: Vec<String> = vec![
                    "design".into(),
                    "--task".into(),
                    s(&self.task),
                    "--k".into(),
                    self.cfg.k.to_string(),
                    "--temperature".into(),
                    self.cfg.temperature.to_string(),
                    "--seed".into(),
                    (self.cfg.seed + i as u64).to_string(),
                    "--out".into(),
                    s(&design),
                ];
                if let Some(llm) = &self.llm {
                    args.extend(["--llm".into(), llm.clone()]);
                }
                if let Some((pd, best, train, eval)) = &previous {
                    args.extend([
                        "--previous".into(),
                        s(pd),
                        "--trained".into(),
                        s(train),
                        "--best".into(),
                        best.clone(),
                    ]);
                    if eval.join("feedback.md").exists() {
                        args.extend(["--evaluation".into(), s(eval)]);
                    }
                }
                let threads = self.cfg.threads_per_job.max(1);
                let (outcome, log) = self.run_one(self.job("design", args, threads, &logs));
                if !outcome.is_success() {
                    return Err(RunError::Stage {
                        iteration: i,
                        stage: "the design round",
                        cause: outcome.describe(),
                        log,
                    });
                }
            }
            let round: anybipe_llm::round::RoundReport = read_json(&design.join("round.json"))?;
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
                                "not trained".into()
                            } else {
                                "not runnable".into()
                            },
                            light: None,
                        },
                    )
                })
                .collect();
            let sources: BTreeMap<String, PathBuf> = round
                .candidates
                .iter()
                .filter(|c| c.category.is_runnable())
                .map(|c| (c.name.clone(), c.dir.join("source.rs")))
                .collect();
            let train_dir = |name: &str| dir.join("train").join(name);
            // Training under the supervisor.
            let supervision = match self.cfg.supervisor {
                SupervisorKind::Fixed => Supervision::Fixed,
                SupervisorKind::Halving => Supervision::Halving {
                    rungs: self.cfg.rungs,
                    keep: self.cfg.keep,
                },
            };
            let rungs = supervisor::rungs(&supervision, self.cfg.train_iterations);
            let mut alive: Vec<String> = sources.keys().cloned().collect();
            for (r, &target) in rungs.iter().enumerate() {
                (self.progress)(&format!(
                    "iteration {i}: training {} candidates to iteration {target}",
                    alive.len()
                ));
                for name in &alive {
                    let t = train_dir(name);
                    if trained_to(&t) >= target {
                        continue;
                    }
                    let args = self.train_args(&s(&sources[name]), &t, target, pi_ref.as_deref());
                    let job = self.job(
                        &format!("train_{name}"),
                        args,
                        self.cfg.threads_per_job,
                        &logs,
                    );
                    self.scheduler.submit(job);
                }
                while let Some(done) = self.scheduler.next_done() {
                    let name = done.name.trim_start_matches("train_").to_string();
                    if !done.outcome.is_success() {
                        let rec = records.get_mut(&name).expect("a candidate of the round");
                        rec.training = format!("failed: {}", done.outcome.describe());
                        alive.retain(|a| *a != name);
                    }
                }
                let mut progress: BTreeMap<String, Progress> = BTreeMap::new();
                for name in alive.clone() {
                    let sel =
                        read_json::<serde_json::Value>(&train_dir(&name).join("selection.json"));
                    let rec = records.get_mut(&name).expect("a candidate of the round");
                    match sel {
                        Ok(v) => {
                            rec.trained_to = v["iteration"].as_u64().unwrap_or(0) as usize;
                            rec.e_train = v["e_train"].as_f64();
                            rec.score = v["score"].as_f64();
                            progress.insert(
                                name.clone(),
                                Progress {
                                    e_train: rec.e_train,
                                    noise_std: v["noise_std"].as_f64().unwrap_or(f64::NAN),
                                    episode_steps: v["episode_steps"].as_f64().unwrap_or(0.0),
                                    non_finite: !v["finite"].as_bool().unwrap_or(true),
                                },
                            );
                        }
                        Err(_) => {
                            rec.training =
                                "no score: no episode finished by the end of training".into();
                            alive.retain(|a| *a != name);
                        }
                    }
                }
                let decisions =
                    supervisor::decide(&supervision, &Divergence::default(), &rungs, r, &progress);
                for (name, d) in decisions {
                    let rec = records.get_mut(&name).expect("a candidate of the round");
                    match d {
                        Decision::Continue(_) => {}
                        Decision::Complete => rec.training = "complete".into(),
                        Decision::Stopped(why) => {
                            rec.training = why;
                            alive.retain(|a| *a != name);
                        }
                    }
                }
            }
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
            let eval_dir = |name: &str| dir.join("eval").join(name);
            for name in &top {
                let e = eval_dir(name);
                let policy = train_dir(name).join("policy.onnx");
                if !e.join("evaluation.json").exists() && policy.exists() {
                    (self.progress)(&format!("iteration {i}: twin evaluation and SA of {name}"));
                    let args = vec![
                        "eval".into(),
                        s(&policy),
                        "--task".into(),
                        s(&self.task),
                        "--reward".into(),
                        s(&sources[name]),
                        "--out".into(),
                        s(&e),
                        "--overwrite".into(),
                    ];
                    let job = self.job(&format!("eval_{name}"), args, 1, &logs);
                    let (outcome, _) = self.run_one(job);
                    if !outcome.is_success() {
                        records.get_mut(name).expect("candidate").light =
                            Some(format!("evaluation failed: {}", outcome.describe()));
                        continue;
                    }
                }
                if let Ok(ev) = read_json::<anybipe_eval::Evaluation>(&e.join("evaluation.json")) {
                    records.get_mut(name).expect("candidate").light =
                        Some(ev.light().name().to_string());
                }
            }
            let best = scored.first().map(|(n, _)| n.clone());
            let best_safe = top
                .iter()
                .find(|n| matches!(records[*n].light.as_deref(), Some("green") | Some("yellow")))
                .cloned();
            if let Some(b) = &best_safe {
                let policy = train_dir(b).join("policy.onnx");
                pi_ref = Some(policy.clone());
                manifest.best = Some(Best {
                    iteration: i,
                    name: b.clone(),
                    score: records[b].score.unwrap_or(f64::NAN),
                    policy,
                    reward: sources[b].clone(),
                });
            }
            if let Some(b) = &best {
                previous = Some((design.clone(), b.clone(), train_dir(b), eval_dir(b)));
            }
            let (sr0, sr1) = round.success_rates();
            (self.progress)(&format!(
                "iteration {i}: SR {:.0} % -> {:.0} %, best {} ({}), best passing SA: {}",
                100.0 * sr0,
                100.0 * sr1,
                best.as_deref().unwrap_or("none"),
                best.as_ref()
                    .and_then(|b| records[b].score)
                    .map_or("no score".into(), |s| format!("score {s:.3}")),
                best_safe.as_deref().unwrap_or("none")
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
            let dest = self.out.join("best");
            std::fs::create_dir_all(&dest).map_err(|e| file_err(&dest, e))?;
            for (from, to) in [(&b.policy, "policy.onnx"), (&b.reward, "reward.rs")] {
                let bytes = std::fs::read(from).map_err(|e| file_err(from, e))?;
                anybipe_sim::codec::write_atomic(&dest.join(to), &bytes)
                    .map_err(|e| file_err(&dest.join(to), e))?;
            }
        }
        write_json(&manifest_path, &manifest)?;
        Ok(manifest)
    }
}
