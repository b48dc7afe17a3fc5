//! The PPO update of one rollout: epochs x shuffled minibatches, adaptive learning rate on the KL,
//! gradient-norm clipping and Adam (rsl_rl `PPO.update`).
use super::actor_critic::ActorCritic;
use super::loss::{LossCoefs, LossParts, LossWorkspace, Minibatch, minibatch_loss};
use super::storage::Rollout;
use crate::config::{AlgorithmConfig, Schedule};
use crate::nn::{Adam, Par};
use anybipe_sim::rng::Rng;

/// Means of the loss components over all minibatches of an update.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct UpdateStats {
    pub surrogate: f32,
    pub value: f32,
    pub entropy: f32,
    pub teacher: f32,
    pub kl: f32,
    pub learning_rate: f32,
    pub grad_norm: f32,
}

/// The learner: optimiser state and scratch buffers.
pub struct Ppo {
    pub cfg: AlgorithmConfig,
    pub adam: Adam,
    ws: LossWorkspace,
    mb: Minibatch,
    grad: Vec<f32>,
}

impl Ppo {
    pub fn new(cfg: AlgorithmConfig, num_params: usize) -> Self {
        Self {
            adam: Adam::new(num_params, cfg.learning_rate),
            cfg,
            ws: LossWorkspace::new(),
            mb: Minibatch::default(),
            grad: vec![0.0; num_params],
        }
    }

    /// Runs the update; `beta` is this iteration's teacher coefficient.
    pub fn update(
        &mut self,
        ac: &mut ActorCritic,
        r: &Rollout,
        beta: f32,
        rng: &mut Rng,
        par: Par,
    ) -> UpdateStats {
        let cfg = self.cfg.clone();
        let n = r.len();
        let mb_size = (n / cfg.num_mini_batches).max(1);
        let coefs = LossCoefs {
            clip_param: cfg.clip_param,
            value_loss_coef: cfg.value_loss_coef,
            entropy_coef: cfg.entropy_coef,
            use_clipped_value_loss: cfg.use_clipped_value_loss,
            beta,
        };
        let mut sum = LossParts::default();
        let mut norms = 0.0f32;
        let mut count = 0usize;
        let mut order: Vec<usize> = (0..n).collect();
        for _ in 0..cfg.num_learning_epochs {
            // Fisher-Yates with our generator: reproducible minibatches.
            for i in (1..n).rev() {
                order.swap(i, rng.below(i + 1));
            }
            for m in 0..cfg.num_mini_batches {
                let idx = &order[m * mb_size..((m + 1) * mb_size).min(n)];
                if idx.is_empty() {
                    continue;
                }
                gather(&mut self.mb, r, idx);
                // KL of the policy as it stands (before this minibatch's step) drives the schedule.
                self.grad.iter_mut().for_each(|g| *g = 0.0);
                let parts = minibatch_loss(
                    ac,
                    &self.mb,
                    &coefs,
                    &mut self.ws,
                    Some(&mut self.grad),
                    par,
                );
                if cfg.schedule == Schedule::Adaptive && parts.kl.is_finite() {
                    let lr = &mut self.adam.lr;
                    if parts.kl > 2.0 * cfg.desired_kl {
                        *lr = (*lr / 1.5).max(1e-5);
                    } else if parts.kl < cfg.desired_kl / 2.0 && parts.kl > 0.0 {
                        *lr = (*lr * 1.5).min(1e-2);
                    }
                }
                norms += self
                    .adam
                    .step(&mut ac.params, &self.grad, Some(cfg.max_grad_norm));
                sum.surrogate += parts.surrogate;
                sum.value += parts.value;
                sum.entropy += parts.entropy;
                sum.teacher += parts.teacher;
                sum.kl += parts.kl;
                count += 1;
            }
        }
        let k = count.max(1) as f32;
        UpdateStats {
            surrogate: sum.surrogate / k,
            value: sum.value / k,
            entropy: sum.entropy / k,
            teacher: sum.teacher / k,
            kl: sum.kl / k,
            learning_rate: self.adam.lr,
            grad_norm: norms / k,
        }
    }
}

/// Copies the rows `idx` of the rollout into the minibatch buffers.
fn gather(mb: &mut Minibatch, r: &Rollout, idx: &[usize]) {
    let rows = |dst: &mut Vec<f32>, src: &[f32], width: usize| {
        dst.clear();
        if src.is_empty() {
            return;
        }
        for &i in idx {
            dst.extend_from_slice(&src[i * width..(i + 1) * width]);
        }
    };
    mb.size = idx.len();
    rows(&mut mb.obs, &r.obs, r.num_obs);
    rows(&mut mb.critic_obs, &r.critic_obs, r.num_critic_obs);
    rows(&mut mb.actions, &r.actions, r.num_actions);
    rows(&mut mb.ref_actions, &r.ref_actions, r.num_actions);
    rows(&mut mb.old_mu, &r.mu, r.num_actions);
    rows(&mut mb.old_log_prob, &r.log_prob, 1);
    rows(&mut mb.old_values, &r.values, 1);
    rows(&mut mb.returns, &r.returns, 1);
    rows(&mut mb.advantages, &r.advantages, 1);
    mb.old_sigma.clone_from(&r.sigma);
}
