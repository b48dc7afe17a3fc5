//! Learned reference policies: an ONNX file (run with tract, its input remapped by observation
//! names) or a checkpoint of our own trainer.
use super::ReferencePolicy;
use crate::checkpoint::Checkpoint;
use crate::error::TrainError;
use crate::nn::Par;
use crate::normalizer::Normalizer;
use crate::ppo::ActorCritic;
use anybipe_policy::OnnxPolicy;
use anybipe_sim::LocomotionEnv;
use std::path::Path;

/// An ONNX policy whose input is a subset or reordering of our observation.
pub struct OnnxReference {
    policy: OnnxPolicy,
    /// For each ONNX input entry, the index in our policy observation.
    index: Vec<usize>,
    input: Vec<f32>,
    output: Vec<f32>,
    path: String,
}

impl OnnxReference {
    /// Loads `path`; `names` (or the file's `obs_names` metadata, or our own layout) says which of
    /// our observation entries feed its input, in order.
    pub fn load(path: &Path, env: &LocomotionEnv, names: &[String]) -> Result<Self, TrainError> {
        let policy = OnnxPolicy::load(path)?;
        let spec = format!("onnx:{}", path.display());
        let err = |m: String| TrainError::Reference {
            spec: spec.clone(),
            message: m,
        };
        let ours = &env.layout().policy;
        let names: Vec<String> = if !names.is_empty() {
            names.to_vec()
        } else {
            policy.obs_names().unwrap_or_else(|| ours.clone())
        };
        if names.len() != policy.input_size() {
            return Err(err(format!(
                "its input `{}` has {} entries but {} observation names are declared ([train.reference] obs_names)",
                policy.input_name(),
                policy.input_size(),
                names.len()
            )));
        }
        let index = names
            .iter()
            .map(|n| {
                ours.iter().position(|o| o == n).ok_or_else(|| {
                    err(format!(
                        "observation `{n}` is not in this task's observation (see `anybipe check`)"
                    ))
                })
            })
            .collect::<Result<Vec<_>, _>>()?;
        if policy.output_size() != env.num_actions() {
            return Err(err(format!(
                "its output `{}` has {} entries, the robot has {} actions",
                policy.output_name(),
                policy.output_size(),
                env.num_actions()
            )));
        }
        Ok(Self {
            policy,
            index,
            input: Vec::new(),
            output: Vec::new(),
            path: path.display().to_string(),
        })
    }
}

impl ReferencePolicy for OnnxReference {
    fn describe(&self) -> String {
        format!("ONNX policy {}", self.path)
    }

    fn act(&mut self, env: &LocomotionEnv, obs: &[f32], out: &mut [f32]) -> Result<(), TrainError> {
        let (n, no) = (env.num_envs(), env.layout().num_obs());
        self.input.clear();
        for e in 0..n {
            let row = &obs[e * no..(e + 1) * no];
            self.input.extend(self.index.iter().map(|&k| row[k]));
        }
        self.policy.run(&self.input, n, &mut self.output)?;
        out.copy_from_slice(&self.output);
        Ok(())
    }
}

/// The mean action of a policy saved by our trainer.
pub struct CheckpointPolicy {
    ac: ActorCritic,
    norm: Normalizer,
    normed: Vec<f32>,
    output: Vec<f32>,
    scratch: Vec<f32>,
    path: String,
}

impl CheckpointPolicy {
    pub fn load(path: &Path, env: &LocomotionEnv) -> Result<Self, TrainError> {
        let ck = Checkpoint::load(path)?;
        let spec = format!("checkpoint:{}", path.display());
        if ck.ac.actor.input_size() != env.layout().num_obs()
            || ck.ac.num_actions() != env.num_actions()
        {
            return Err(TrainError::Reference {
                spec,
                message: format!(
                    "its actor maps {} observations to {} actions; this task has {} and {}",
                    ck.ac.actor.input_size(),
                    ck.ac.num_actions(),
                    env.layout().num_obs(),
                    env.num_actions()
                ),
            });
        }
        if ck.obs_names != env.layout().policy {
            return Err(TrainError::Reference {
                spec,
                message: "it was trained on an observation with other entries or order".into(),
            });
        }
        Ok(Self {
            ac: ck.ac,
            norm: ck.obs_norm,
            normed: Vec::new(),
            output: Vec::new(),
            scratch: Vec::new(),
            path: path.display().to_string(),
        })
    }
}

impl ReferencePolicy for CheckpointPolicy {
    fn describe(&self) -> String {
        format!("checkpoint {}", self.path)
    }

    fn act(&mut self, env: &LocomotionEnv, obs: &[f32], out: &mut [f32]) -> Result<(), TrainError> {
        self.norm.apply(obs, &mut self.normed);
        self.ac.actor.infer(
            self.ac.actor_params(),
            &self.normed,
            env.num_envs(),
            &mut self.output,
            &mut self.scratch,
            Par::Seq,
        );
        out.copy_from_slice(&self.output);
        Ok(())
    }
}
