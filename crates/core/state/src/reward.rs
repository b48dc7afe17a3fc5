//! The seam between the environment and reward functions: the env fills a [`State`] per env and
//! step, a [`RewardFn`] turns it into named terms. It lives beside `State` so that the reward
//! side (Module 1) needs no simulator: compiled candidates and the monitor terms implement it,
//! the env (anybipe-sim) only sums `term * dt`.
use crate::State;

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
