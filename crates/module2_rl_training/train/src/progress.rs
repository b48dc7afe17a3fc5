//! `progress.json` of a training folder: where a running training is, rewritten (atomically) after
//! every iteration so that the loop's live view can draw a bar per candidate without parsing logs.
use crate::trainer::IterationLog;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Name of the file in the training folder.
pub const PROGRESS_FILE: &str = "progress.json";

/// The last finished iteration of a running (or ended) training.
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
    /// The figures of one iteration's log.
    pub fn of(log: &IterationLog) -> Self {
        Self {
            iteration: log.iteration,
            max_iterations: log.max_iterations,
            env_steps_per_s: log.env_steps_per_s,
            mean_reward: log.mean_reward,
            mean_episode_length: log.mean_episode_length,
            mean_success: log.mean_success,
            eta_s: log.eta_s,
        }
    }

    /// Writes `<dir>/progress.json` atomically.
    pub fn write(&self, dir: &Path) -> std::io::Result<()> {
        let json = serde_json::to_vec(self).expect("serialisable");
        anybipe_sim::codec::write_atomic(&dir.join(PROGRESS_FILE), &json)
    }

    /// Reads `<dir>/progress.json`; `None` when there is none yet (or it cannot be read).
    pub fn read(dir: &Path) -> Option<Self> {
        let bytes = std::fs::read(dir.join(PROGRESS_FILE)).ok()?;
        serde_json::from_slice(&bytes).ok()
    }
}
