//! The run folder's contract: every file that one `anybipe` process writes and another reads has
//! its name and its typed contents here, once, for the writer and the reader alike (a renamed
//! field is then a compile error or a clear parse error, never a silent default), and every such
//! file is written by the one [`write_atomic`]. The crate is light on purpose (serde only): the
//! loop reads these files without linking MuJoCo or the networks.
mod atomic;
pub mod checkpoints;
pub mod digest;
pub mod evaluation;
pub mod ledger;
pub mod round;
pub mod video;

pub use atomic::{RunFileError, commit_atomic, read_json, write_atomic, write_json};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// `selection.json` of a training folder: the selection score at the end of training.
pub const SELECTION_FILE: &str = "selection.json";
/// `progress.json` of a training folder: where a running training is (see [`Progress`]).
pub const PROGRESS_FILE: &str = "progress.json";
/// `reward_reflection.json` of a training folder: ten samples of every reward term.
pub const REFLECTION_FILE: &str = "reward_reflection.json";
/// The exported policy of a training folder.
pub const POLICY_FILE: &str = "policy.onnx";
/// `iter_<i>/training_failures.json` of a loop run (see [`TrainingFailure`]).
pub const TRAINING_FAILURES_FILE: &str = "training_failures.json";
/// `walked.json` of a training folder: written when `--until-walks` stopped it (see [`Walked`]).
pub const WALKED_FILE: &str = "walked.json";

/// The first checked policy of a `--until-walks` training that walked in the twin: the run
/// stopped there, and a resumed or repeated stage knows it is done.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Walked {
    /// The iteration whose checkpoint and `policy.onnx` walk.
    pub iteration: usize,
    /// Env steps and seconds of training (collection + learning) up to it, over the whole run
    /// (a resumed run counts its earlier sessions); the walk checks' own time is apart.
    pub env_steps: u64,
    pub train_seconds: f64,
    /// The check's words: the gait and SA's light.
    pub summary: String,
}

/// What `anybipe train` writes at its end to `selection.json`: the selection score
/// `c_e * E_train + sum(c_obs * obs)` and the run's state, for the loop's supervisor.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Selection {
    /// E_train per episode (rolling mean) at the end.
    pub e_train: f64,
    /// The selection score.
    pub score: f64,
    /// The weights it was computed with.
    pub c_e: f64,
    pub c_obs: BTreeMap<String, f64>,
    /// The human-factor metrics of the last reflection point.
    pub metrics: BTreeMap<String, f64>,
    /// The last iteration trained.
    pub iteration: usize,
    /// Mean action noise std at the end.
    pub noise_std: f32,
    /// Mean episode length (steps) at the end.
    pub episode_steps: f32,
    /// Whether the losses, the noise and the reward were all finite.
    pub finite: bool,
}

/// The last finished iteration of a running (or ended) training, rewritten after every
/// iteration so that the loop's live view can draw a bar per job without parsing logs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Progress {
    pub iteration: usize,
    pub max_iterations: usize,
    pub env_steps_per_s: f64,
    pub mean_reward: f32,
    pub mean_episode_length: f32,
    /// E_train per episode (rolling mean).
    pub mean_success: f32,
    /// The trainer's estimate of the seconds left.
    pub eta_s: f64,
}

impl Progress {
    /// Writes `<dir>/progress.json` atomically (one line: it is rewritten every iteration).
    pub fn write(&self, dir: &std::path::Path) -> std::io::Result<()> {
        let json = serde_json::to_vec(self).expect("plain numbers serialise");
        write_atomic(&dir.join(PROGRESS_FILE), &json)
    }

    /// Reads `<dir>/progress.json`; `None` when there is none yet (or it cannot be read).
    pub fn read(dir: &std::path::Path) -> Option<Self> {
        read_json(&dir.join(PROGRESS_FILE)).ok()
    }
}

/// One training of an iteration that crashed, timed out, diverged or never scored: the next
/// design round shows it to the LLM with its code.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainingFailure {
    /// The candidate's name in its round.
    pub name: String,
    /// Why its training ended.
    pub cause: String,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_selection_with_a_renamed_or_missing_key_is_an_error_not_a_default() {
        let good = r#"{"e_train": 0.4, "score": 0.4, "c_e": 1.0, "c_obs": {}, "metrics": {"gt_survival": 1.0},
            "iteration": 500, "noise_std": 0.3, "episode_steps": 900.0, "finite": true}"#;
        let s: Selection = serde_json::from_str(good).unwrap();
        assert_eq!((s.iteration, s.finite), (500, true));
        let renamed = good.replace("\"finite\"", "\"is_finite\"");
        let e = serde_json::from_str::<Selection>(&renamed)
            .unwrap_err()
            .to_string();
        assert!(e.contains("is_finite") || e.contains("finite"), "{e}");
        let f: Vec<TrainingFailure> =
            serde_json::from_str(r#"[{"name": "offline01", "cause": "timed out"}]"#).unwrap();
        assert_eq!(f[0].name, "offline01");
    }
}
