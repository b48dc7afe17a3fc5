//! The `[train]` section of a task file. Defaults are rsl_rl's (its `OnPolicyRunner` and `PPO`, as
//! legged_gym's `LeggedRobotCfgPPO` sets them); every key is logged at the
//! start of a run; unknown keys are errors that name the task file.
use crate::error::TrainError;
use crate::nn::Activation;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Everything the trainer reads from `[train]`.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct TrainConfig {
    /// Steps collected per env per iteration.
    pub num_steps_per_env: usize,
    /// Iterations of a run.
    pub max_iterations: usize,
    /// A checkpoint every this many iterations (and at the end).
    pub save_interval: usize,
    /// Seed of the policy initialisation, action noise and minibatch shuffling.
    pub seed: u64,
    /// Threads of the learner's matrix products (0: the env's thread count).
    pub threads: usize,
    /// Normalise observations with running mean and variance (rsl_rl EmpiricalNormalization).
    pub empirical_normalization: bool,
    pub policy: PolicyConfig,
    pub algorithm: AlgorithmConfig,
    pub reference: ReferenceConfig,
}

impl Default for TrainConfig {
    fn default() -> Self {
        Self {
            num_steps_per_env: 24,
            max_iterations: 1500,
            save_interval: 50,
            seed: 1,
            threads: 0,
            empirical_normalization: true,
            policy: PolicyConfig::default(),
            algorithm: AlgorithmConfig::default(),
            reference: ReferenceConfig::default(),
        }
    }
}

/// Actor and critic networks.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct PolicyConfig {
    /// Hidden layer widths of the actor (the exported policy).
    pub actor_hidden_dims: Vec<usize>,
    /// Hidden layer widths of the critic (training only).
    pub critic_hidden_dims: Vec<usize>,
    /// Activation of every hidden layer (`elu`, `relu`, `tanh`, ...; rsl_rl's `activation`).
    pub activation: Activation,
    /// Initial standard deviation of the Gaussian policy (one learned std per action).
    pub init_noise_std: f32,
}

impl Default for PolicyConfig {
    fn default() -> Self {
        Self {
            actor_hidden_dims: vec![512, 256, 128],
            critic_hidden_dims: vec![512, 256, 128],
            activation: Activation::Elu,
            init_noise_std: 1.0,
        }
    }
}

/// Learning-rate schedule.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum Schedule {
    /// rsl_rl's: divide by 1.5 when the KL exceeds twice its target, multiply by 1.5 below half of it.
    Adaptive,
    Fixed,
}

/// PPO (rsl_rl `algorithm`).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct AlgorithmConfig {
    /// Weight of the value loss against the surrogate.
    pub value_loss_coef: f32,
    /// Clip the value prediction's change like the policy ratio (PPO2's value clipping).
    pub use_clipped_value_loss: bool,
    /// PPO's epsilon: the probability ratio is clipped to [1 - eps, 1 + eps].
    pub clip_param: f32,
    /// Weight of the entropy bonus (higher: the action noise shrinks more slowly).
    pub entropy_coef: f32,
    /// Passes over the rollout per iteration.
    pub num_learning_epochs: usize,
    /// Minibatches per pass (each is the rollout's samples / this many).
    pub num_mini_batches: usize,
    /// Adam's step size (the start value under the adaptive schedule).
    pub learning_rate: f32,
    /// How the step size moves: `adaptive` (by the policy's KL) or `fixed`.
    pub schedule: Schedule,
    /// Discount factor.
    pub gamma: f32,
    /// GAE's lambda.
    pub lam: f32,
    /// The KL per minibatch step that the adaptive schedule aims at.
    pub desired_kl: f32,
    /// Global gradient norm clip.
    pub max_grad_norm: f32,
    /// Normalise advantages over the rollout.
    pub normalize_advantage: bool,
    /// Left-right mirror symmetry (rsl_rl's `symmetry_cfg`).
    pub symmetry_cfg: SymmetryConfig,
    /// Smoothness regularisation of the policy (CAPS).
    pub smoothness_cfg: SmoothnessConfig,
}

/// CAPS (Mysore et al., "Regularizing action policies for smooth control", 2021) on the policy's
/// mean action, added to the PPO loss (`[train.algorithm.smoothness_cfg]`). It trains the policy
/// itself to be smooth, so nothing changes in what runs on the robot: the twin, the ONNX file and
/// `anybipe deploy` run the same network as without it.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct SmoothnessConfig {
    /// lambda_T: weight of the mean squared change of the mean action from one step of an episode
    /// to the next (per action dimension). 0: off.
    pub temporal_coef: f32,
    /// lambda_S: weight of the mean squared change of the mean action when Gaussian noise is added
    /// to the normalised observation. 0: off.
    pub spatial_coef: f32,
    /// The spatial term's noise, in units of the normalised observation (one standard deviation
    /// of each entry's running statistics).
    pub spatial_noise_std: f32,
}

impl Default for SmoothnessConfig {
    fn default() -> Self {
        Self {
            temporal_coef: 0.0,
            spatial_coef: 0.0,
            spatial_noise_std: 0.05,
        }
    }
}

/// Mirror-symmetry augmentation of a biped's samples (`[train.algorithm.symmetry_cfg]`).
#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct SymmetryConfig {
    /// Every minibatch also trains on its samples reflected left-right (observations, actions,
    /// teacher actions; advantages and returns kept), and the normalisers see both, so their
    /// statistics stay symmetric. The joint pairs come from the model (`anybipe_sim::env::Mirror`).
    /// The KL of the adaptive schedule is measured on the original samples, as in rsl_rl.
    pub use_data_augmentation: bool,
}

impl Default for AlgorithmConfig {
    fn default() -> Self {
        Self {
            value_loss_coef: 1.0,
            use_clipped_value_loss: true,
            clip_param: 0.2,
            entropy_coef: 0.01,
            num_learning_epochs: 5,
            num_mini_batches: 4,
            learning_rate: 1e-3,
            schedule: Schedule::Adaptive,
            gamma: 0.99,
            lam: 0.95,
            desired_kl: 0.01,
            max_grad_norm: 1.0,
            normalize_advantage: true,
            symmetry_cfg: SymmetryConfig::default(),
            smoothness_cfg: SmoothnessConfig::default(),
        }
    }
}

/// The teacher term `beta * KL[pi_ref || pi_theta]` (the paper's cold-start remedy). With a
/// reference that gives one action per state (its mean), the KL is, up to a constant the policy
/// cannot change, the Gaussian negative log-likelihood of that action under pi_theta: the code
/// computes that NLL.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct ReferenceConfig {
    /// Teacher coefficient (the paper uses 0.5); 0 disables the term even with a reference policy.
    pub beta: f32,
    /// Decay beta linearly to zero over this many iterations; 0 keeps it constant.
    pub beta_decay_iterations: usize,
    /// For an ONNX reference: our observation entries (names from the env's layout) in the order
    /// the ONNX input expects; empty means the ONNX file's own `obs_names` metadata, else our layout.
    pub obs_names: Vec<String>,
    /// Sine-gait reference: frequency (Hz).
    pub sine_frequency: f32,
    /// Sine-gait reference: amplitude per joint (rad), around the default pose.
    pub sine_amplitudes: Vec<f32>,
    /// Sine-gait reference: phase offset per joint (cycles, 0..1).
    pub sine_phases: Vec<f32>,
}

impl Default for ReferenceConfig {
    fn default() -> Self {
        Self {
            beta: 0.5,
            beta_decay_iterations: 0,
            obs_names: Vec::new(),
            sine_frequency: 1.25,
            sine_amplitudes: Vec::new(),
            sine_phases: Vec::new(),
        }
    }
}

impl ReferenceConfig {
    /// Beta at iteration `it`.
    pub fn beta_at(&self, it: usize) -> f32 {
        if self.beta_decay_iterations == 0 {
            self.beta
        } else {
            self.beta * (1.0 - it as f32 / self.beta_decay_iterations as f32).max(0.0)
        }
    }
}

impl TrainConfig {
    /// Parses the `[train]` table of the task file at `path` (absent: all defaults).
    pub fn from_task(path: &Path, table: Option<&toml::Table>) -> Result<Self, TrainError> {
        let cfg: TrainConfig =
            anybipe_sim::config::parse_section(table).map_err(|m| TrainError::Config {
                path: path.to_path_buf(),
                message: format!("[train]: {m}"),
            })?;
        cfg.check(path)?;
        Ok(cfg)
    }

    fn check(&self, path: &Path) -> Result<(), TrainError> {
        let bad = |key: &str, msg: &str| {
            Err(TrainError::Config {
                path: path.to_path_buf(),
                message: format!("`train.{key}`: {msg}"),
            })
        };
        if self.num_steps_per_env == 0 {
            return bad("num_steps_per_env", "must be at least 1");
        }
        if self.algorithm.num_mini_batches == 0 || self.algorithm.num_learning_epochs == 0 {
            return bad(
                "algorithm.num_mini_batches",
                "epochs and minibatches must be at least 1",
            );
        }
        if self.policy.actor_hidden_dims.contains(&0) || self.policy.critic_hidden_dims.contains(&0)
        {
            return bad("policy.actor_hidden_dims", "layer widths must be positive");
        }
        if !(self.policy.init_noise_std > 0.0) {
            return bad("policy.init_noise_std", "must be positive");
        }
        if !(self.algorithm.learning_rate > 0.0) {
            return bad("algorithm.learning_rate", "must be positive");
        }
        if !(0.0..=1.0).contains(&self.algorithm.gamma)
            || !(0.0..=1.0).contains(&self.algorithm.lam)
        {
            return bad("algorithm.gamma", "gamma and lam must lie in [0, 1]");
        }
        if self.reference.beta < 0.0 {
            return bad("reference.beta", "must not be negative");
        }
        Ok(())
    }

    /// The whole configuration as TOML text, for the log at the start of a run.
    pub fn to_toml(&self) -> String {
        toml::to_string(self).unwrap_or_default()
    }
}
