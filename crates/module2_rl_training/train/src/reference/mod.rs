//! Reference policies pi_ref for the teacher term: one trait, evaluated on the whole batch each
//! step, with four kinds behind it. Their actions are in the policy's action space
//! (target = default + action_scale * action), so the teacher term compares like with like.
mod controller;
mod learned;
mod sine;

pub use controller::PdBalance;
pub use learned::{CheckpointPolicy, OnnxReference};
pub use sine::SineGait;

use crate::config::ReferenceConfig;
use crate::error::TrainError;
use anybipe_sim::LocomotionEnv;
use std::path::Path;

/// A policy the learner is pulled towards.
pub trait ReferencePolicy: Send {
    /// What it is, for logs.
    fn describe(&self) -> String;
    /// Actions for every env: `obs` is the raw (un-normalised) policy observation batch of `env`;
    /// writes `num_envs x num_actions` into `out`.
    fn act(&mut self, env: &LocomotionEnv, obs: &[f32], out: &mut [f32]) -> Result<(), TrainError>;
}

/// The file a `--reference` spec names (`onnx:<file>`, `checkpoint:<file>`), if it names one
/// (what a sandboxed run must still be able to read).
pub fn spec_file(spec: &str) -> Option<&Path> {
    match spec.split_once(':') {
        Some(("onnx" | "checkpoint", file)) if !file.is_empty() => Some(Path::new(file)),
        _ => None,
    }
}

/// Builds a reference policy from `kind:path` (`onnx:<file>`, `checkpoint:<file>`) or `sine` / `pd`.
pub fn from_spec(
    spec: &str,
    env: &LocomotionEnv,
    cfg: &ReferenceConfig,
) -> Result<Box<dyn ReferencePolicy>, TrainError> {
    let kind = spec.split_once(':').map_or(spec, |(kind, _)| kind);
    let err = |m: String| TrainError::Reference {
        spec: spec.to_string(),
        message: m,
    };
    match (kind, spec_file(spec)) {
        ("onnx", Some(file)) => Ok(Box::new(OnnxReference::load(file, env, &cfg.obs_names)?)),
        ("checkpoint", Some(file)) => Ok(Box::new(CheckpointPolicy::load(file, env)?)),
        ("sine", _) => Ok(Box::new(SineGait::new(env, cfg).map_err(err)?)),
        ("pd" | "controller", _) => Ok(Box::new(PdBalance::new(env))),
        _ => Err(err(
            "expected onnx:<file>, checkpoint:<file>, sine or pd".into()
        )),
    }
}
