//! The seam between the environment and reward functions, defined beside `State` in
//! `anybipe-state` (the reward side needs no simulator); re-exported here for the env's callers.
pub use anybipe_state::RewardFn;
