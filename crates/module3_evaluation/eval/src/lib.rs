//! Module 3 (evaluation and safety): the sim-to-sim twin ([`twin`]) runs the exported ONNX policy
//! in a world set up like a deployment and records it with the state tracker ([`tracker`], MCAP);
//! the homomorphic estimator F ([`homomorphic`]) re-measures every reward term on what the
//! deployment can measure ([`mapping`], [`estimator`]); the safety criterion SA ([`safety`]) says
//! red, yellow or green; [`evaluation`] assembles Table 2 and [`feedback`] the next prompt's text.
pub mod config;
pub mod error;
pub mod estimator;
pub mod evaluation;
pub mod feedback;
pub mod foxglove;
pub mod homomorphic;
pub mod mapping;
pub mod observe;
pub mod safety;
pub mod sweep;
pub mod tracker;
pub mod twin;

pub use config::{SafetyConfig, TwinConfig};
pub use error::EvalError;
pub use evaluation::{EvaluationFiles, Request, evaluate};
pub use mapping::{Mapping, Source};
pub use tracker::{
    Event, EventKind, Imu, Log, LogError, Meta, PolicyRecord, SCHEMA_VERSION, SimTruth, StepRecord,
    TrackerWriter,
};
