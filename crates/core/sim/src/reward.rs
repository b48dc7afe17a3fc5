//! The seam between the environment and reward functions: the env fills a [`State`] per env and
//! step, a [`RewardFn`] turns it into named terms. Compiled candidates (Module 1) and the monitor
//! terms implement this trait elsewhere; the env only sums `term * dt`.
use anybipe_state::State;

/// A set of named reward terms evaluated on one env's state.
pub trait RewardFn: Send + Sync {
    /// Names of the terms, in the order `evaluate` writes them.
    fn term_names(&self) -> Vec<String>;
    /// Writes one value per term into `out` (scales included, not yet multiplied by dt).
    fn evaluate(&self, state: &State, out: &mut [f32]);
    /// A fault the reward hit while evaluating (a compiled candidate's term that panicked): the
    /// trainer stops with this message instead of learning from NaN.
    fn failure(&self) -> Option<String> {
        None
    }
}
