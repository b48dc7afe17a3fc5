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

/// Builds a reference policy from `kind:path` (`onnx:<file>`, `checkpoint:<file>`) or `sine` / `pd`.
pub fn from_spec(
    spec: &str,
    env: &LocomotionEnv,
    cfg: &ReferenceConfig,
) -> Result<Box<dyn ReferencePolicy>, TrainError> {
    let (kind, arg) = spec.split_once(':').unwrap_or((spec, ""));
    let err = |m: String| TrainError::Reference {
        spec: spec.to_string(),
        message: m,
    };
    match kind {
        "onnx" if !arg.is_empty() => Ok(Box::new(OnnxReference::load(
            Path::new(arg),
            env,
            &cfg.obs_names,
        )?)),
        "checkpoint" if !arg.is_empty() => {
            Ok(Box::new(CheckpointPolicy::load(Path::new(arg), env)?))
        }
        "sine" => Ok(Box::new(SineGait::new(env, cfg).map_err(err)?)),
        "pd" | "controller" => Ok(Box::new(PdBalance::new(env))),
        _ => Err(err(
            "expected onnx:<file>, checkpoint:<file>, sine or pd".into()
        )),
    }
}
