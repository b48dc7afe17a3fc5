//! Checkpoints: everything needed to resume a run bit for bit (networks, optimiser, normalisers,
//! random streams, the env's snapshot, the episode buffers of the logs), written atomically.
use crate::error::TrainError;
use crate::nn::{Activation, Adam, Mlp};
use crate::normalizer::Normalizer;
use crate::ppo::ActorCritic;
use anybipe_runfiles::write_atomic;
use anybipe_sim::codec::{CodecError, Reader, Writer};
use std::path::{Path, PathBuf};

const MAGIC: &str = "anybipe-checkpoint-1";

/// A saved training state.
#[derive(Debug, Clone)]
pub struct Checkpoint {
    /// Iterations completed.
    pub iteration: usize,
    pub ac: ActorCritic,
    pub adam: Adam,
    pub obs_norm: Normalizer,
    pub critic_norm: Normalizer,
    pub rng: [u64; 4],
    /// Env snapshot (`LocomotionEnv::snapshot`).
    pub env: Vec<u8>,
    pub total_steps: u64,
    pub total_seconds: f64,
    /// Recent episode returns and lengths (the rolling window of the logs).
    pub recent_returns: Vec<f32>,
    pub recent_lengths: Vec<f32>,
    pub recent_success: Vec<f32>,
    /// Names of the policy observation entries, in input order.
    pub obs_names: Vec<String>,
    /// The `[train]` configuration of the run, as TOML.
    pub config: String,
}

fn activation_name(a: Activation) -> &'static str {
    match a {
        Activation::Elu => "elu",
        Activation::Tanh => "tanh",
        Activation::Relu => "relu",
    }
}

fn put_mlp(w: &mut Writer, m: &Mlp) {
    w.put(&m.sizes)
        .put(&activation_name(m.activation).to_string());
}

fn get_mlp(r: &mut Reader) -> Result<Mlp, CodecError> {
    let sizes: Vec<usize> = r.get()?;
    let act = match r.get::<String>()?.as_str() {
        "elu" => Activation::Elu,
        "tanh" => Activation::Tanh,
        "relu" => Activation::Relu,
        other => return Err(CodecError(format!("unknown activation {other}"))),
    };
    Mlp::try_new(&sizes, act).map_err(|e| CodecError(e.to_string()))
}

impl Checkpoint {
    /// File name of the checkpoint after `iteration` iterations (rsl_rl's `model_<it>`).
    pub fn file_name(iteration: usize) -> String {
        anybipe_runfiles::checkpoints::checkpoint_file(iteration)
    }

    /// Writes the checkpoint atomically.
    pub fn save(&self, path: &Path) -> Result<(), TrainError> {
        let mut w = Writer::new();
        w.put(&MAGIC.to_string()).put(&self.iteration);
        put_mlp(&mut w, &self.ac.actor);
        put_mlp(&mut w, &self.ac.critic);
        w.put(&self.ac.params);
        let a = &self.adam;
        w.put(&a.lr)
            .put(&a.beta1)
            .put(&a.beta2)
            .put(&a.eps)
            .put(&a.t)
            .put(&a.m)
            .put(&a.v);
        w.put(&self.obs_norm)
            .put(&self.critic_norm)
            .put(&self.rng)
            .put(&self.env);
        w.put(&self.total_steps).put(&self.total_seconds);
        w.put(&self.recent_returns)
            .put(&self.recent_lengths)
            .put(&self.recent_success);
        w.put(&self.obs_names).put(&self.config);
        write_atomic(path, &w.bytes).map_err(|e| TrainError::io(path, e))
    }

    /// Reads a checkpoint, naming the file on any problem.
    pub fn load(path: &Path) -> Result<Self, TrainError> {
        let bytes = std::fs::read(path).map_err(|e| TrainError::io(path, e))?;
        let bad = |m: String| TrainError::Checkpoint {
            path: path.to_path_buf(),
            message: m,
        };
        let mut r = Reader::new(&bytes);
        let magic: String = r.get().map_err(|e| bad(e.0))?;
        if magic != MAGIC {
            return Err(bad(format!(
                "not an anybipe checkpoint (header `{}`)",
                magic.chars().take(40).collect::<String>()
            )));
        }
        let read = |r: &mut Reader| -> Result<Self, CodecError> {
            let iteration = r.get()?;
            let actor = get_mlp(r)?;
            let critic = get_mlp(r)?;
            let params: Vec<f32> = r.get()?;
            if params.len() != actor.num_params() + critic.num_params() + actor.output_size() {
                return Err(CodecError(
                    "parameter count does not match the networks".into(),
                ));
            }
            let adam = Adam {
                lr: r.get()?,
                beta1: r.get()?,
                beta2: r.get()?,
                eps: r.get()?,
                t: r.get()?,
                m: r.get()?,
                v: r.get()?,
            };
            Ok(Self {
                iteration,
                ac: ActorCritic {
                    actor,
                    critic,
                    params,
                },
                adam,
                obs_norm: r.get()?,
                critic_norm: r.get()?,
                rng: r.get()?,
                env: r.get()?,
                total_steps: r.get()?,
                total_seconds: r.get()?,
                recent_returns: r.get()?,
                recent_lengths: r.get()?,
                recent_success: r.get()?,
                obs_names: r.get()?,
                config: r.get()?,
            })
        };
        read(&mut r).map_err(|e| bad(e.0))
    }

    /// The checkpoint with the most iterations in `dir`, if any.
    pub fn latest(dir: &Path) -> Option<PathBuf> {
        anybipe_runfiles::checkpoints::latest_checkpoint(dir)
    }
}

/// Writes the actor of `ac` as ONNX with the observation normaliser folded in (input `obs`,
/// output `actions`, the observation names in the metadata): what the trainer exports at the end.
pub fn export_policy(
    path: &Path,
    ac: &ActorCritic,
    obs_norm: &Normalizer,
    obs_names: &[String],
) -> Result<(), TrainError> {
    use anybipe_policy::{ActorExport, OnnxActivation, export_actor};
    let (mean, std) = obs_norm.mean_and_std();
    export_actor(
        path,
        &ActorExport {
            sizes: &ac.actor.sizes,
            activation: match ac.actor.activation {
                Activation::Elu => OnnxActivation::Elu,
                Activation::Tanh => OnnxActivation::Tanh,
                Activation::Relu => OnnxActivation::Relu,
            },
            params: ac.actor_params(),
            obs_mean: &mean,
            obs_std: &std,
            eps: obs_norm.eps,
            obs_clip: None,
            input_names_doc: obs_names,
        },
    )?;
    Ok(())
}

impl Checkpoint {
    /// Exports this checkpoint's policy as ONNX (as `anybipe train` does at the end of a run).
    pub fn export_onnx(&self, path: &Path) -> Result<(), TrainError> {
        export_policy(path, &self.ac, &self.obs_norm, &self.obs_names)
    }
}
