//! `progress.json` of a training folder: where a running training is, rewritten (atomically) after
//! every iteration so that the loop's live view can draw a bar per candidate without parsing logs.
//! The type lives in `anybipe-runfiles`, shared by this writer and the loop that reads it.
use crate::trainer::IterationLog;
use anybipe_runfiles::Progress;

/// The figures of one iteration's log.
pub fn of(log: &IterationLog) -> Progress {
    Progress {
        iteration: log.iteration,
        max_iterations: log.max_iterations,
        env_steps_per_s: log.env_steps_per_s,
        mean_reward: log.mean_reward,
        mean_episode_length: log.mean_episode_length,
        mean_success: log.mean_success,
        eta_s: log.eta_s,
    }
}
