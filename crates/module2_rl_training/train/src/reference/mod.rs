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
use anybipe_stages::ReferenceSpec;

/// A policy the learner is pulled towards.
pub trait ReferencePolicy: Send {
    /// What it is, for logs.
    fn describe(&self) -> String;
    /// Actions for every env: `obs` is the raw (un-normalised) policy observation batch of `env`;
    /// writes `num_envs x num_actions` into `out`.
    fn act(&mut self, env: &LocomotionEnv, obs: &[f32], out: &mut [f32]) -> Result<(), TrainError>;
}

/// Builds the reference policy a `--reference` spec names.
pub fn from_spec(
    spec: &ReferenceSpec,
    env: &LocomotionEnv,
    cfg: &ReferenceConfig,
) -> Result<Box<dyn ReferencePolicy>, TrainError> {
    Ok(match spec {
        ReferenceSpec::Onnx(file) => Box::new(OnnxReference::load(file, env, &cfg.obs_names)?),
        ReferenceSpec::Checkpoint(file) => Box::new(CheckpointPolicy::load(file, env)?),
        ReferenceSpec::Sine => {
            Box::new(
                SineGait::new(env, cfg).map_err(|message| TrainError::Reference {
                    spec: spec.to_string(),
                    message,
                })?,
            )
        }
        ReferenceSpec::Pd => Box::new(PdBalance::new(env)),
    })
}
