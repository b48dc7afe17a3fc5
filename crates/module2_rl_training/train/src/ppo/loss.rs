//! The PPO loss of one minibatch and its gradient, derived by hand (rsl_rl's loss plus the teacher
//! term). Kept apart from the update loop so that the gradient can be checked against finite
//! differences of [`minibatch_loss`] itself.
use super::actor_critic::ActorCritic;
use crate::nn::{Par, Workspace};

pub(crate) const LN_SQRT_2PI: f32 = 0.918_938_5;

/// One minibatch, already gathered into contiguous rows.
#[derive(Debug, Clone, Default)]
pub struct Minibatch {
    pub size: usize,
    pub obs: Vec<f32>,
    pub critic_obs: Vec<f32>,
    pub actions: Vec<f32>,
    /// Reference actions, or empty.
    pub ref_actions: Vec<f32>,
    pub old_mu: Vec<f32>,
    pub old_sigma: Vec<f32>,
    pub old_log_prob: Vec<f32>,
    pub old_values: Vec<f32>,
    pub returns: Vec<f32>,
    pub advantages: Vec<f32>,
    /// The KL is measured on the first this many rows (0: all): the originals of an augmented
    /// minibatch, whose mirror images follow them.
    pub kl_rows: usize,
    /// Smoothness (CAPS), temporal: each row's next observation in its episode, or the row's own
    /// observation where the episode ended or the rollout did (a pair that adds nothing). Empty
    /// when the term is off.
    pub next_obs: Vec<f32>,
    /// Smoothness (CAPS), spatial: each row's observation with Gaussian noise added. Empty when
    /// the term is off.
    pub noisy_obs: Vec<f32>,
}

/// Coefficients of the loss.
#[derive(Debug, Clone, Copy)]
pub struct LossCoefs {
    pub clip_param: f32,
    pub value_loss_coef: f32,
    pub entropy_coef: f32,
    pub use_clipped_value_loss: bool,
    /// Teacher coefficient; 0 or no reference actions: no teacher term.
    pub beta: f32,
    /// CAPS weights: of the mean squared change of the mean action between consecutive steps
    /// (`next_obs`) and under observation noise (`noisy_obs`); 0 or no rows: no term.
    pub temporal: f32,
    pub spatial: f32,
}

/// Loss components of one minibatch.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct LossParts {
    pub surrogate: f32,
    pub value: f32,
    pub entropy: f32,
    /// The teacher term (the Gaussian NLL of the reference action), before beta.
    pub teacher: f32,
    /// KL(old || new), averaged over the minibatch: what the adaptive learning rate reads.
    pub kl: f32,
    /// The CAPS terms, before their weights: mean squared change of the mean action per action
    /// dimension, between consecutive steps and under observation noise.
    pub temporal: f32,
    pub spatial: f32,
    pub total: f32,
}

/// Scratch of the loss computation.
#[derive(Default)]
pub struct LossWorkspace {
    pub actor: Workspace,
    pub critic: Workspace,
    d_mu: Vec<f32>,
    d_v: Vec<f32>,
    /// The actor's forwards on the CAPS rows and the gradients on their outputs.
    next: Workspace,
    noisy: Workspace,
    d_next: Vec<f32>,
    d_noisy: Vec<f32>,
}

impl LossWorkspace {
    pub fn new() -> Self {
        Self::default()
    }
}

/// One CAPS term: `(1 / (b na)) sum |mu - mu'|^2` of the rows `mu` and their partners `other`;
/// adds `weight` times its gradient on `mu` into `d_mu` and writes the one on `other` into
/// `d_other`. Returns the unweighted term.
fn caps_term(
    mu: &[f32],
    other: &[f32],
    weight: f32,
    d_mu: &mut [f32],
    d_other: &mut Vec<f32>,
) -> f32 {
    let scale = 1.0 / mu.len().max(1) as f32;
    d_other.clear();
    d_other.resize(mu.len(), 0.0);
    let mut sum = 0.0f64;
    for k in 0..mu.len() {
        let d = mu[k] - other[k];
        sum += (d * d) as f64;
        let g = 2.0 * weight * scale * d;
        d_mu[k] += g;
        d_other[k] = -g;
    }
    (sum * scale as f64) as f32
}

/// Loss of a minibatch and, when `grad` is given, its gradient ADDED into `grad` (layout of `ac.params`).
pub fn minibatch_loss(
    ac: &ActorCritic,
    mb: &Minibatch,
    c: &LossCoefs,
    ws: &mut LossWorkspace,
    grad: Option<&mut [f32]>,
    par: Par,
) -> LossParts {
    let b = mb.size;
    let na = ac.num_actions();
    // With two or more threads the actor and the critic run side by side, each on one thread: a
    // minibatch's matrices are too small for gemm's own threading, which made the update slower at
    // 2 threads than at 1 (`cargo bench -p anybipe-train --bench ppo_update`). Each network then
    // computes exactly what `Par::Seq` computes, at any thread count.
    let (actor_ws, critic_ws) = (&mut ws.actor, &mut ws.critic);
    let (mu, values) = par.join(
        || {
            ac.actor
                .forward(ac.actor_params(), &mb.obs, b, actor_ws, Par::Seq)
        },
        || {
            ac.critic
                .forward(ac.critic_params(), &mb.critic_obs, b, critic_ws, Par::Seq)
        },
    );
    let temporal_on = c.temporal > 0.0 && mb.next_obs.len() == mb.obs.len();
    let spatial_on = c.spatial > 0.0 && mb.noisy_obs.len() == mb.obs.len();
    let mu_next = temporal_on.then(|| {
        ac.actor
            .forward(ac.actor_params(), &mb.next_obs, b, &mut ws.next, Par::Seq)
    });
    let mu_noisy = spatial_on.then(|| {
        ac.actor
            .forward(ac.actor_params(), &mb.noisy_obs, b, &mut ws.noisy, Par::Seq)
    });
    let log_std = ac.log_std();
    let sigma: Vec<f32> = log_std.iter().map(|l| l.exp()).collect();
    let inv_var: Vec<f32> = sigma.iter().map(|s| 1.0 / (s * s)).collect();
    let sum_log_std: f32 = log_std.iter().sum();
    ws.d_mu.clear();
    ws.d_mu.resize(b * na, 0.0);
    ws.d_v.clear();
    ws.d_v.resize(b, 0.0);
    let mut d_log_std = vec![0.0f32; na];
    let inv_b = 1.0 / b as f32;
    let (mut surrogate, mut value_loss, mut kl, mut teacher) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    let teach = c.beta > 0.0 && !mb.ref_actions.is_empty();
    let kl_rows = if mb.kl_rows == 0 {
        b
    } else {
        mb.kl_rows.min(b)
    };
    for i in 0..b {
        let row = i * na..(i + 1) * na;
        let (a, m) = (&mb.actions[row.clone()], &mu[row.clone()]);
        // log pi(a | s) of the current policy.
        let mut logp = -sum_log_std - na as f32 * LN_SQRT_2PI;
        for k in 0..na {
            let d = a[k] - m[k];
            logp -= 0.5 * d * d * inv_var[k];
        }
        let ratio = (logp - mb.old_log_prob[i]).exp();
        let adv = mb.advantages[i];
        let clipped = ratio.clamp(1.0 - c.clip_param, 1.0 + c.clip_param);
        let (s1, s2) = (-adv * ratio, -adv * clipped);
        surrogate += s1.max(s2) as f64;
        // d(max)/d(logp): the unclipped branch carries the gradient; the clipped one is flat.
        let g_logp = if s1 >= s2 { -adv * ratio * inv_b } else { 0.0 };
        for k in 0..na {
            let d = a[k] - m[k];
            ws.d_mu[i * na + k] += g_logp * d * inv_var[k];
            d_log_std[k] += g_logp * (d * d * inv_var[k] - 1.0);
        }
        // KL(old || new) per sample.
        if i < kl_rows {
            let om = &mb.old_mu[row.clone()];
            for k in 0..na {
                let (so, sn) = (mb.old_sigma[k], sigma[k]);
                let dm = om[k] - m[k];
                kl += ((sn / so).ln() + (so * so + dm * dm) / (2.0 * sn * sn) - 0.5) as f64;
            }
        }
        // Value loss.
        let v = values[i];
        let ret = mb.returns[i];
        if c.use_clipped_value_loss {
            let vo = mb.old_values[i];
            let dv = (v - vo).clamp(-c.clip_param, c.clip_param);
            let vc = vo + dv;
            let (l1, l2) = ((v - ret) * (v - ret), (vc - ret) * (vc - ret));
            value_loss += l1.max(l2) as f64;
            ws.d_v[i] = if l1 >= l2 {
                2.0 * (v - ret) * inv_b
            } else if (v - vo).abs() < c.clip_param {
                2.0 * (vc - ret) * inv_b
            } else {
                0.0
            };
        } else {
            value_loss += ((v - ret) * (v - ret)) as f64;
            ws.d_v[i] = 2.0 * (v - ret) * inv_b;
        }
        // Teacher: Gaussian NLL of the reference action, averaged over samples and actions.
        if teach {
            let r = &mb.ref_actions[row];
            let w = c.beta * inv_b / na as f32;
            for k in 0..na {
                let d = r[k] - m[k];
                teacher += (log_std[k] + LN_SQRT_2PI + 0.5 * d * d * inv_var[k]) as f64;
                ws.d_mu[i * na + k] -= w * d * inv_var[k];
                d_log_std[k] += w * (1.0 - d * d * inv_var[k]);
            }
        }
    }
    let surrogate = (surrogate / b as f64) as f32;
    let value = (value_loss / b as f64) as f32;
    let teacher = if teach {
        (teacher / (b * na) as f64) as f32
    } else {
        0.0
    };
    let entropy = sum_log_std + na as f32 * (0.5 + LN_SQRT_2PI);
    let temporal = mu_next.map_or(0.0, |other| {
        caps_term(mu, other, c.temporal, &mut ws.d_mu, &mut ws.d_next)
    });
    let spatial = mu_noisy.map_or(0.0, |other| {
        caps_term(mu, other, c.spatial, &mut ws.d_mu, &mut ws.d_noisy)
    });
    let total = surrogate + c.value_loss_coef * value - c.entropy_coef * entropy
        + c.beta * teacher
        + c.temporal * temporal
        + c.spatial * spatial;
    if let Some(grad) = grad {
        for g in d_log_std.iter_mut() {
            *g -= c.entropy_coef;
        }
        ws.d_v.iter_mut().for_each(|g| *g *= c.value_loss_coef);
        let (ar, cr, lr) = (ac.actor_range(), ac.critic_range(), ac.log_std_range());
        debug_assert!(ar.end == cr.start && cr.end == lr.start);
        let (g_actor, rest) = grad.split_at_mut(ar.end);
        let (g_critic, g_log_std) = rest.split_at_mut(cr.len());
        let LossWorkspace {
            actor,
            critic,
            d_mu,
            d_v,
            next,
            noisy,
            d_next,
            d_noisy,
        } = ws;
        par.join(
            || {
                ac.actor
                    .backward(ac.actor_params(), actor, d_mu, g_actor, Par::Seq);
                if temporal_on {
                    ac.actor
                        .backward(ac.actor_params(), next, d_next, g_actor, Par::Seq);
                }
                if spatial_on {
                    ac.actor
                        .backward(ac.actor_params(), noisy, d_noisy, g_actor, Par::Seq);
                }
            },
            || {
                ac.critic
                    .backward(ac.critic_params(), critic, d_v, g_critic, Par::Seq)
            },
        );
        for (g, d) in g_log_std[..lr.len()].iter_mut().zip(&d_log_std) {
            *g += d;
        }
    }
    LossParts {
        surrogate,
        value,
        entropy,
        teacher,
        kl: (kl / kl_rows as f64) as f32,
        temporal,
        spatial,
        total,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nn::Activation;
    use anybipe_rng::Rng;

    fn batch(rng: &mut Rng, ac: &ActorCritic, b: usize, teacher: bool) -> Minibatch {
        let (no, nc, na) = (
            ac.actor.input_size(),
            ac.critic.input_size(),
            ac.num_actions(),
        );
        fn v(rng: &mut Rng, n: usize, s: f32) -> Vec<f32> {
            (0..n).map(|_| rng.symmetric() * s).collect()
        }
        let obs = v(rng, b * no, 1.0);
        let critic_obs = v(rng, b * nc, 1.0);
        let mut ws = Workspace::new();
        let mu = ac
            .actor
            .forward(ac.actor_params(), &obs, b, &mut ws, Par::Seq)
            .to_vec();
        let sigma: Vec<f32> = ac.log_std().iter().map(|l| l.exp()).collect();
        let actions: Vec<f32> = mu
            .iter()
            .zip(v(rng, b * na, 0.3))
            .map(|(m, n)| m + n)
            .collect();
        // Old log-probs a little off the current policy so that ratios differ from 1 but stay inside the clip.
        let old_log_prob = (0..b)
            .map(|i| {
                let mut lp = -ac.log_std().iter().sum::<f32>() - na as f32 * LN_SQRT_2PI;
                for k in 0..na {
                    let d = actions[i * na + k] - mu[i * na + k];
                    lp -= 0.5 * d * d / (sigma[k] * sigma[k]);
                }
                lp + 0.05 * rng.symmetric()
            })
            .collect();
        let old_values = v(rng, b, 0.5);
        let returns = v(rng, b, 1.0);
        Minibatch {
            size: b,
            obs,
            critic_obs,
            ref_actions: if teacher {
                v(rng, b * na, 1.0)
            } else {
                Vec::new()
            },
            old_mu: mu.iter().map(|m| m + 0.01).collect(),
            old_sigma: sigma.iter().map(|s| s * 1.1).collect(),
            actions,
            old_log_prob,
            old_values,
            returns,
            advantages: v(rng, b, 1.0),
            kl_rows: 0,
            next_obs: Vec::new(),
            noisy_obs: Vec::new(),
        }
    }

    fn check(act: Activation, clipped_value: bool) {
        let mut rng = Rng::new(11, 0);
        let ac = ActorCritic::new(5, 7, 3, &[8, 6], &[9], act, 0.7, &mut rng);
        let mut mb = batch(&mut rng, &ac, 6, true);
        // The CAPS rows: another observation per row, and the row's own with noise.
        mb.next_obs = mb.obs.iter().map(|x| x + 0.5 * rng.symmetric()).collect();
        mb.noisy_obs = mb.obs.iter().map(|x| x + 0.1 * rng.symmetric()).collect();
        let c = LossCoefs {
            clip_param: 0.2,
            value_loss_coef: 1.0,
            entropy_coef: 0.01,
            use_clipped_value_loss: clipped_value,
            beta: 0.5,
            temporal: 0.7,
            spatial: 0.4,
        };
        let mut ws = LossWorkspace::new();
        let mut grad = vec![0.0; ac.params.len()];
        minibatch_loss(&ac, &mb, &c, &mut ws, Some(&mut grad), Par::Seq);
        let mut worst = 0.0f32;
        let mut p = ac.clone();
        for j in 0..ac.params.len() {
            let h = 1e-2f32;
            let x = p.params[j];
            p.params[j] = x + h;
            let up = minibatch_loss(&p, &mb, &c, &mut ws, None, Par::Seq).total as f64;
            p.params[j] = x - h;
            let down = minibatch_loss(&p, &mb, &c, &mut ws, None, Par::Seq).total as f64;
            p.params[j] = x;
            let fd = ((up - down) / (2.0 * h as f64)) as f32;
            let err = (fd - grad[j]).abs() / (fd.abs().max(grad[j].abs()).max(1e-2));
            worst = worst.max(err);
            assert!(
                err < 3e-2,
                "{act:?}: param {j}: analytic {} vs finite difference {fd}",
                grad[j]
            );
        }
        assert!(worst < 3e-2);
    }

    #[test]
    fn the_kl_reads_only_the_first_kl_rows() {
        let mut rng = Rng::new(5, 0);
        let ac = ActorCritic::new(5, 7, 3, &[8], &[9], Activation::Elu, 0.7, &mut rng);
        let mut mb = batch(&mut rng, &ac, 6, false);
        // The last three rows' old policy is further away.
        mb.old_mu[9..].iter_mut().for_each(|m| *m += 0.5);
        let c = LossCoefs {
            clip_param: 0.2,
            value_loss_coef: 1.0,
            entropy_coef: 0.01,
            use_clipped_value_loss: true,
            beta: 0.0,
            temporal: 0.0,
            spatial: 0.0,
        };
        let mut ws = LossWorkspace::new();
        let mut first = mb.clone();
        first.size = 3;
        for (v, w) in [
            (&mut first.obs, 5),
            (&mut first.critic_obs, 7),
            (&mut first.actions, 3),
            (&mut first.old_mu, 3),
            (&mut first.old_log_prob, 1),
            (&mut first.old_values, 1),
            (&mut first.returns, 1),
            (&mut first.advantages, 1),
        ] {
            v.truncate(3 * w);
        }
        let alone = minibatch_loss(&ac, &first, &c, &mut ws, None, Par::Seq).kl;
        let all = minibatch_loss(&ac, &mb, &c, &mut ws, None, Par::Seq).kl;
        mb.kl_rows = 3;
        let head = minibatch_loss(&ac, &mb, &c, &mut ws, None, Par::Seq).kl;
        assert!((head - alone).abs() < 1e-6, "{head} vs {alone}");
        assert!(
            (all - alone).abs() > 1e-4,
            "the rest of the rows change it: {all}"
        );
    }

    #[test]
    fn caps_terms_measure_the_mean_actions_change_and_a_step_on_them_smooths() {
        let mut rng = Rng::new(9, 0);
        let ac = ActorCritic::new(5, 7, 3, &[8, 6], &[9], Activation::Elu, 0.7, &mut rng);
        let mut mb = batch(&mut rng, &ac, 8, false);
        mb.advantages.iter_mut().for_each(|a| *a = 0.0);
        let only_caps = LossCoefs {
            clip_param: 0.2,
            value_loss_coef: 0.0,
            entropy_coef: 0.0,
            use_clipped_value_loss: true,
            beta: 0.0,
            temporal: 1.0,
            spatial: 1.0,
        };
        let mut ws = LossWorkspace::new();
        // Partners equal to the rows: nothing changes, both terms are 0.
        mb.next_obs = mb.obs.clone();
        mb.noisy_obs = mb.obs.clone();
        let same = minibatch_loss(&ac, &mb, &only_caps, &mut ws, None, Par::Seq);
        assert_eq!((same.temporal, same.spatial), (0.0, 0.0));
        // Otherwise the temporal term is the mean squared difference of the two mean actions.
        mb.next_obs = mb.obs.iter().map(|x| x + rng.symmetric()).collect();
        mb.noisy_obs = mb.obs.iter().map(|x| x + 0.2 * rng.symmetric()).collect();
        let mut aws = Workspace::new();
        let mu = ac
            .actor
            .forward(ac.actor_params(), &mb.obs, 8, &mut aws, Par::Seq)
            .to_vec();
        let nx = ac
            .actor
            .forward(ac.actor_params(), &mb.next_obs, 8, &mut aws, Par::Seq)
            .to_vec();
        let want = mu
            .iter()
            .zip(&nx)
            .map(|(a, b)| (a - b) * (a - b))
            .sum::<f32>()
            / mu.len() as f32;
        let mut grad = vec![0.0; ac.params.len()];
        let parts = minibatch_loss(&ac, &mb, &only_caps, &mut ws, Some(&mut grad), Par::Seq);
        assert!(
            (parts.temporal - want).abs() < 1e-6,
            "{} vs {want}",
            parts.temporal
        );
        assert!(parts.spatial > 0.0 && parts.spatial < parts.temporal);
        // Only the actor carries their gradient, and a small step against it lowers both.
        assert!(grad[ac.critic_range()].iter().all(|g| *g == 0.0));
        assert!(grad[ac.log_std_range()].iter().all(|g| *g == 0.0));
        let mut stepped = ac.clone();
        for (p, g) in stepped.params.iter_mut().zip(&grad) {
            *p -= 0.05 * g;
        }
        let after = minibatch_loss(&stepped, &mb, &only_caps, &mut ws, None, Par::Seq);
        assert!(after.temporal < parts.temporal && after.spatial < parts.spatial);
    }

    #[test]
    fn full_ppo_loss_gradient_matches_finite_differences_elu() {
        check(Activation::Elu, true);
    }

    #[test]
    fn full_ppo_loss_gradient_matches_finite_differences_tanh() {
        check(Activation::Tanh, false);
    }

    #[test]
    fn teacher_term_is_the_gaussian_nll_and_does_not_inflate_the_std() {
        // With the reference action equal to the mean, the NLL is minimised by shrinking sigma: its
        // gradient on log-std must be positive (descent lowers sigma). Dropping log(sigma), as the
        // public AnyBipe code does, would leave only -(d^2/sigma^2) <= 0 and grow sigma.
        let mut rng = Rng::new(3, 0);
        let ac = ActorCritic::new(4, 4, 2, &[5], &[5], Activation::Elu, 1.0, &mut rng);
        let mut mb = batch(&mut rng, &ac, 4, true);
        let mut ws = Workspace::new();
        mb.ref_actions = ac
            .actor
            .forward(ac.actor_params(), &mb.obs, 4, &mut ws, Par::Seq)
            .to_vec();
        let only_teacher = LossCoefs {
            clip_param: 0.2,
            value_loss_coef: 0.0,
            entropy_coef: 0.0,
            use_clipped_value_loss: true,
            beta: 1.0,
            temporal: 0.0,
            spatial: 0.0,
        };
        mb.advantages.iter_mut().for_each(|a| *a = 0.0);
        let mut lws = LossWorkspace::new();
        let mut grad = vec![0.0; ac.params.len()];
        let parts = minibatch_loss(&ac, &mb, &only_teacher, &mut lws, Some(&mut grad), Par::Seq);
        assert!(
            (parts.teacher - LN_SQRT_2PI).abs() < 1e-5,
            "NLL at the mean with sigma 1 is ln sqrt(2 pi): {}",
            parts.teacher
        );
        for g in &grad[ac.log_std_range()] {
            assert!(
                *g > 0.0,
                "teacher gradient on log-std {g} must push sigma down"
            );
        }
        // A gradient step on the teacher term alone lowers the mean std.
        let mut stepped = ac.clone();
        for (p, g) in stepped.params.iter_mut().zip(&grad) {
            *p -= 0.1 * g;
        }
        assert!(stepped.mean_std() < ac.mean_std());
    }
}
