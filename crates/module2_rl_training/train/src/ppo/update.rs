//! The PPO update of one rollout: epochs x shuffled minibatches, adaptive learning rate on the KL,
//! gradient-norm clipping and Adam (rsl_rl `PPO.update`).
use super::actor_critic::ActorCritic;
use super::loss::{LossCoefs, LossParts, LossWorkspace, Minibatch, minibatch_loss};
use super::storage::Rollout;
use crate::config::{AlgorithmConfig, Schedule};
use crate::nn::{Adam, Par};
use anybipe_rng::Rng;
use anybipe_sim::env::{Mirror, SignedPerm};

/// Means of the loss components over all minibatches of an update.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct UpdateStats {
    pub surrogate: f32,
    pub value: f32,
    pub entropy: f32,
    pub teacher: f32,
    pub kl: f32,
    /// The CAPS terms, unweighted (0 when off).
    pub temporal: f32,
    pub spatial: f32,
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
    /// Symmetry augmentation: each minibatch also trains on its mirror images.
    pub mirror: Option<Mirror>,
}

impl Ppo {
    pub fn new(cfg: AlgorithmConfig, num_params: usize) -> Self {
        Self {
            adam: Adam::new(num_params, cfg.learning_rate),
            cfg,
            ws: LossWorkspace::new(),
            mb: Minibatch::default(),
            grad: vec![0.0; num_params],
            mirror: None,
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
            temporal: cfg.smoothness_cfg.temporal_coef,
            spatial: cfg.smoothness_cfg.spatial_coef,
        };
        let smooth = &cfg.smoothness_cfg;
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
                gather(&mut self.mb, r, idx, smooth.temporal_coef > 0.0);
                if let Some(m) = &self.mirror {
                    augment(&mut self.mb, m);
                }
                if smooth.spatial_coef > 0.0 {
                    let mb = &mut self.mb;
                    mb.noisy_obs.clear();
                    mb.noisy_obs.extend(
                        mb.obs
                            .iter()
                            .map(|x| x + smooth.spatial_noise_std * rng.normal()),
                    );
                }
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
                sum.temporal += parts.temporal;
                sum.spatial += parts.spatial;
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
            temporal: sum.temporal / k,
            spatial: sum.spatial / k,
            learning_rate: self.adam.lr,
            grad_norm: norms / k,
        }
    }
}

/// Copies the rows `idx` of the rollout into the minibatch buffers; with `next`, also each row's
/// next observation in its episode (its own where the episode or the rollout ended there).
fn gather(mb: &mut Minibatch, r: &Rollout, idx: &[usize], next: bool) {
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
    mb.kl_rows = 0;
    mb.next_obs.clear();
    mb.noisy_obs.clear();
    if next {
        let (n, w) = (r.num_envs, r.num_obs);
        for &i in idx {
            let j = if r.dones[i] || i + n >= r.len() {
                i
            } else {
                i + n
            };
            mb.next_obs.extend_from_slice(&r.obs[j * w..(j + 1) * w]);
        }
    }
}

/// Appends the mirror image of every row (rsl_rl's data augmentation): observations and actions
/// reflected, the rest repeated: a mirrored state is worth what its original is worth, and the
/// ratio's old log-probability is the original action's.
fn augment(mb: &mut Minibatch, m: &Mirror) {
    let reflect = |v: &mut Vec<f32>, p: &SignedPerm| {
        let orig = std::mem::take(v);
        v.reserve(2 * orig.len());
        v.extend_from_slice(&orig);
        p.extend_rows(&orig, v);
    };
    let repeat = |v: &mut Vec<f32>| {
        let n = v.len();
        v.extend_from_within(..n);
    };
    reflect(&mut mb.obs, &m.policy);
    if !mb.next_obs.is_empty() {
        reflect(&mut mb.next_obs, &m.policy);
    }
    reflect(&mut mb.critic_obs, &m.privileged);
    reflect(&mut mb.actions, &m.actions);
    reflect(&mut mb.ref_actions, &m.actions);
    reflect(&mut mb.old_mu, &m.actions);
    repeat(&mut mb.old_log_prob);
    repeat(&mut mb.old_values);
    repeat(&mut mb.returns);
    repeat(&mut mb.advantages);
    mb.kl_rows = mb.size;
    mb.size *= 2;
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_temporal_pairs_stay_inside_an_episode_and_the_rollout() {
        // Two envs, three steps, one observation each: sample t * 2 + env has observation 10 t + env.
        let mut r = Rollout::new(2, 3, 1, 1, 1, false);
        r.obs = vec![0.0, 1.0, 10.0, 11.0, 20.0, 21.0];
        // Env 1's episode ends at step 0: its next observation there is a new episode's first.
        r.dones[1] = true;
        let mut mb = Minibatch::default();
        gather(&mut mb, &r, &[0, 1, 2, 3, 4, 5], true);
        // Pairs: (0, 10), (1, 1) cut by the end, (10, 20), (11, 21), then the rollout's last step
        // pairs with itself.
        assert_eq!(mb.next_obs, [10.0, 1.0, 20.0, 21.0, 20.0, 21.0]);
        gather(&mut mb, &r, &[0, 1], false);
        assert!(mb.next_obs.is_empty());
    }

    #[test]
    fn augmentation_appends_mirror_images_and_keeps_the_kl_on_the_originals() {
        let perm = |src: &[usize], sign: &[f32]| SignedPerm {
            src: src.to_vec(),
            sign: sign.to_vec(),
        };
        let m = Mirror {
            policy: perm(&[1, 0, 2], &[1.0, 1.0, -1.0]),
            privileged: perm(&[0, 1], &[-1.0, 1.0]),
            actions: perm(&[1, 0], &[-1.0, -1.0]),
            pairs: vec![],
        };
        let mut mb = Minibatch {
            size: 2,
            obs: vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0],
            critic_obs: vec![1.0, 2.0, 3.0, 4.0],
            actions: vec![0.1, 0.2, 0.3, 0.4],
            ref_actions: vec![],
            old_mu: vec![0.0, 0.5, 1.0, 1.5],
            old_sigma: vec![1.0, 1.0],
            old_log_prob: vec![-1.0, -2.0],
            old_values: vec![0.5, 0.6],
            returns: vec![1.0, 2.0],
            advantages: vec![0.1, -0.1],
            kl_rows: 0,
            next_obs: vec![7.0, 8.0, 9.0, 10.0, 11.0, 12.0],
            noisy_obs: vec![],
        };
        augment(&mut mb, &m);
        assert_eq!((mb.size, mb.kl_rows), (4, 2));
        assert_eq!(mb.obs[6..], [2.0, 1.0, -3.0, 5.0, 4.0, -6.0]);
        assert_eq!(mb.next_obs[6..], [8.0, 7.0, -9.0, 11.0, 10.0, -12.0]);
        assert_eq!(mb.critic_obs[4..], [-1.0, 2.0, -3.0, 4.0]);
        assert_eq!(mb.actions[4..], [-0.2, -0.1, -0.4, -0.3]);
        assert_eq!(mb.old_mu[4..], [-0.5, -0.0, -1.5, -1.0]);
        assert_eq!(mb.advantages, [0.1, -0.1, 0.1, -0.1]);
        assert_eq!(mb.old_log_prob, [-1.0, -2.0, -1.0, -2.0]);
        assert!(mb.ref_actions.is_empty());
    }
}
