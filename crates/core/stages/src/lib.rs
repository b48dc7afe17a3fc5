//! The contract between the loop and the stage jobs it starts: what a stage is told (its
//! arguments, [`args`]) and what it may see ([`env`]). The `anybipe` command line parses these
//! structs and the orchestrator builds them, so a flag renamed here is renamed for both at
//! compile time; [`args::Stage::to_args`] is the one place that spells the flags.
pub mod args;
pub mod env;
pub mod spec;

pub use args::{DesignArgs, EvalArgs, RenderArgs, Stage, TrainArgs, WALK_CHECK_EVERY};
pub use spec::{ReferenceSpec, RewardSpec, SpecError};
