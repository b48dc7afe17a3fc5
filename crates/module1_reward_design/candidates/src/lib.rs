//! Module 1, from text to a loaded reward: a reward candidate is Rust source in the candidate form
//! (`pub fn <term>(s: &State) -> f32`, see `docs/reward-form.md`). It is
//! 1. checked by [`validate`] (syn, allow-lists, located messages),
//! 2. wrapped and compiled by [`compile`] (rustc, cdylib, against the state catalog only), with
//!    rustc's diagnostics mapped back to the candidate's lines ([`diagnostics`]),
//! 3. loaded ([`loaded`]) only in a worker process ([`worker`]) that has entered the [`sandbox`],
//! 4. smoke-checked on a random-action rollout ([`smoke`]).
//!
//! [`pipeline::check_batch`] runs K candidates through all of it, in parallel.
pub mod compile;
pub mod diagnostics;
pub mod environment;
mod error;
pub mod feedback;
pub mod limits;
pub mod loaded;
pub mod pipeline;
pub mod reads;
pub mod sandbox;
pub mod smoke;
pub mod validate;
pub mod worker;

pub use error::CandidateError;

/// The guide to the reward form (`docs/reward-form.md`), quoted by the prompts.
pub const GUIDE: &str = include_str!("../../../../docs/reward-form.md");
pub use feedback::Located;
pub use pipeline::{BatchOptions, BatchReport, CandidateInput, Prepared, check_batch, prepare};
