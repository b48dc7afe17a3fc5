//! `--until-walks`: the run stops at the first checkpoint whose policy walks in the sim-to-sim
//! twin. The trainer only decides when to ask and what to do with the answer; who answers (a
//! child process running the twin, in the binary) is the caller's, so training links no
//! evaluation code.
use std::path::{Path, PathBuf};

/// Folder of a run that holds the checked policies and their evaluations.
pub const WALK_CHECKS_DIR: &str = "walk_checks";

/// The checked policy of iteration `it` inside a run folder.
pub fn policy_path(out_dir: &Path, it: usize) -> PathBuf {
    out_dir
        .join(WALK_CHECKS_DIR)
        .join(format!("policy_{it}.onnx"))
}

/// The evaluation folder of iteration `it`'s check inside a run folder.
pub fn eval_dir(out_dir: &Path, it: usize) -> PathBuf {
    out_dir.join(WALK_CHECKS_DIR).join(format!("eval_{it}"))
}

/// What one check found.
#[derive(Debug, Clone, PartialEq)]
pub struct WalkVerdict {
    /// The policy walks: no fall, forward tracking at least `WALKING_TRACKING` of the command.
    pub walks: bool,
    /// One line for the user: the gait and SA's light, or why the check could not say.
    pub summary: String,
}

/// Answers whether the ONNX policy of an iteration walks. A check that fails (a crashed
/// child) answers `walks: false` with the reason: a broken check never ends a training.
pub type WalkCheck = dyn FnMut(usize, &Path) -> WalkVerdict + Send;
