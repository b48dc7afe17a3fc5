//! `manifest.json` of a loop run: what is done, per iteration and candidate, with how each
//! training ended and what SA said. The loop writes it after every stage; the report and
//! `anybipe run` read it.
use crate::training_supervisor::Stop;
use anybipe_runfiles::evaluation::{Gait, Light};
use anybipe_runfiles::round::Category;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// Name of the manifest file.
pub const MANIFEST_FILE: &str = "manifest.json";
/// The run's configuration as resolved at its start (`[loop]` and the task), in the run folder.
pub const CONFIG_FILE: &str = "config.toml";
/// The best policy's folder in the run folder (`policy.onnx` and [`BEST_REWARD_FILE`]).
pub const BEST_DIR: &str = "best";
/// The best policy's reward source in [`BEST_DIR`].
pub const BEST_REWARD_FILE: &str = "reward.rs";
/// R_ref's training folder (its evaluations in `eval_<iteration>/` inside it).
pub const REFERENCE_DIR: &str = "reference";
/// Stage logs (one folder per job) of the run and of each iteration.
pub const LOGS_DIR: &str = "logs";
/// In an iteration's folder: the design round, one training and one evaluation folder per
/// candidate.
pub const DESIGN_DIR: &str = "design";
pub const TRAIN_DIR: &str = "train";
pub const EVAL_DIR: &str = "eval";

/// The folder of iteration `i` (0-based) in the run folder `out`.
pub fn iteration_dir(out: &std::path::Path, i: usize) -> PathBuf {
    out.join(format!("iter_{i}"))
}

/// How a candidate's training ended.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "ended")]
pub enum Training {
    /// Module 1 stopped it before training (its category says why).
    NotRunnable,
    /// Runnable, not trained (yet).
    NotTrained,
    /// Trained to the full length.
    Complete,
    /// The supervisor stopped it early.
    Stopped { stop: Stop },
    /// Its job failed (crash, time limit, killed): the scheduler's description.
    Failed { cause: String },
    /// It trained but no episode finished, so it has no score.
    NoScore,
}

impl Training {
    /// Whether the next design round hears of it as a failed training (a crash, a time-out, a
    /// divergence, no score); a candidate halving stopped was fine, only not among the best.
    pub fn failed(&self) -> bool {
        match self {
            Training::Failed { .. } | Training::NoScore => true,
            Training::Stopped { stop } => matches!(stop, Stop::Diverged { .. }),
            _ => false,
        }
    }
}

impl std::fmt::Display for Training {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Training::NotRunnable => write!(f, "not runnable"),
            Training::NotTrained => write!(f, "not trained"),
            Training::Complete => write!(f, "complete"),
            Training::Stopped { stop } => write!(f, "{stop}"),
            Training::Failed { cause } => write!(f, "failed: {cause}"),
            Training::NoScore => write!(f, "no score: no episode finished by the end of training"),
        }
    }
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
    /// How its training ended: complete, a supervisor stop, or a job's failure.
    pub training: Training,
    /// SA light of its evaluation (twin, and reality when there were logs), when it was among
    /// the evaluated and its evaluation ran.
    pub light: Option<Light>,
    /// Why its evaluation gave no light (the evaluation job failed), when it was to be evaluated.
    #[serde(default)]
    pub evaluation_error: Option<String>,
    /// Its reality evaluation: how many logs, or why there is none (only candidates that passed
    /// SA in the twin go to a robot).
    #[serde(default)]
    pub reality: Option<String>,
    /// How its policy moved in the twin (tracked against commanded forward velocity, survival),
    /// when it was evaluated: a policy that passes SA but stands still is not the best.
    #[serde(default)]
    pub gait: Option<Gait>,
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
    /// R_ref's training and twin evaluation, when the loop trained it first: the teacher of the
    /// first iteration and the baseline the report compares with.
    #[serde(default)]
    pub reference: Option<CandidateRecord>,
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
    /// Its `evaluation.json` (SA's verdict on this policy file, which `anybipe deploy` checks);
    /// absent in manifests written before it was recorded.
    #[serde(default)]
    pub evaluation: Option<PathBuf>,
}

impl CandidateRecord {
    /// A candidate as its design round left it: runnable (not trained yet) or not.
    pub fn designed(name: String, category: Category) -> Self {
        Self {
            name,
            category: category.label().to_string(),
            trained_to: 0,
            e_train: None,
            score: None,
            training: if category.is_runnable() {
                Training::NotTrained
            } else {
                Training::NotRunnable
            },
            light: None,
            evaluation_error: None,
            reality: None,
            gait: None,
        }
    }

    /// Its SA light's name, or why it has none although it was to be evaluated.
    pub fn light_text(&self) -> Option<String> {
        match (&self.light, &self.evaluation_error) {
            (Some(l), _) => Some(l.name().to_string()),
            (None, Some(e)) => Some(e.clone()),
            (None, None) => None,
        }
    }

    /// Whether it was among the evaluated (with a light or a failed evaluation).
    pub fn evaluated(&self) -> bool {
        self.light.is_some() || self.evaluation_error.is_some()
    }
}
