//! Reward functions as named terms (Module 1's output, Module 2's input).
//!
//! A reward is a list of terms `fn(&State) -> f32`, scales inside, summed times dt by the env
//! ([`FnTerms`]). The human-engineered reference rewards of the shipped robots are written in exactly
//! the form a reward candidate takes (`rewards/*.rs` at the repository root) and compiled in here.
//! Monitor terms ([`monitor`]) measure every policy the same way and are never optimised;
//! [`reflection`] holds their and the terms' course over a run (the feedback's reward reflection),
//! [`selection`] the score that ranks trained candidates.
pub mod monitor;
pub mod reference;
pub mod reflection;
pub mod selection;
mod terms;

pub use terms::FnTerms;
