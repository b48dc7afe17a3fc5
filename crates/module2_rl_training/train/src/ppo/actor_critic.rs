//! The actor-critic: actor MLP -> action means, one learned log-std per action, critic MLP -> value.
//! All parameters live in one flat vector `[actor | critic | log_std]` so that gradient clipping and
//! Adam run over everything in one pass, as rsl_rl does over `policy.parameters()`.
use crate::nn::{Activation, Mlp};
use anybipe_rng::Rng;
use std::ops::Range;

/// Networks and parameters of the policy.
#[derive(Debug, Clone, PartialEq)]
pub struct ActorCritic {
    pub actor: Mlp,
    pub critic: Mlp,
    pub params: Vec<f32>,
}

impl ActorCritic {
    /// Fresh networks (PyTorch's default Linear init) with log-std at `ln(init_noise_std)`.
    #[allow(clippy::too_many_arguments)] // rsl_rl's ActorCritic takes the same, by name.
    pub fn new(
        num_obs: usize,
        num_critic_obs: usize,
        num_actions: usize,
        actor_hidden: &[usize],
        critic_hidden: &[usize],
        activation: Activation,
        init_noise_std: f32,
        rng: &mut Rng,
    ) -> Self {
        let sizes = |input: usize, hidden: &[usize], out: usize| {
            let mut s = vec![input];
            s.extend_from_slice(hidden);
            s.push(out);
            s
        };
        let actor = Mlp::new(&sizes(num_obs, actor_hidden, num_actions), activation);
        let critic = Mlp::new(&sizes(num_critic_obs, critic_hidden, 1), activation);
        let mut ac = Self {
            params: vec![0.0; actor.num_params() + critic.num_params() + num_actions],
            actor,
            critic,
        };
        let (ar, cr, lr) = (ac.actor_range(), ac.critic_range(), ac.log_std_range());
        let mut u = || rng.unit();
        ac.actor.init(&mut ac.params[ar], &mut u);
        ac.critic.init(&mut ac.params[cr], &mut u);
        ac.params[lr]
            .iter_mut()
            .for_each(|x| *x = init_noise_std.ln());
        ac
    }

    /// Actions per env.
    pub fn num_actions(&self) -> usize {
        self.actor.output_size()
    }

    pub fn actor_range(&self) -> Range<usize> {
        0..self.actor.num_params()
    }

    pub fn critic_range(&self) -> Range<usize> {
        let a = self.actor.num_params();
        a..a + self.critic.num_params()
    }

    pub fn log_std_range(&self) -> Range<usize> {
        let c = self.actor.num_params() + self.critic.num_params();
        c..c + self.num_actions()
    }

    pub fn actor_params(&self) -> &[f32] {
        &self.params[self.actor_range()]
    }

    pub fn critic_params(&self) -> &[f32] {
        &self.params[self.critic_range()]
    }

    pub fn log_std(&self) -> &[f32] {
        &self.params[self.log_std_range()]
    }

    /// Mean of the policy's standard deviations (`Policy/mean_noise_std`).
    pub fn mean_std(&self) -> f32 {
        self.log_std().iter().map(|l| l.exp()).sum::<f32>() / self.num_actions() as f32
    }
}

/// A standard normal sample (Box-Muller on our own generator, so runs are reproducible).
pub fn normal(rng: &mut Rng) -> f32 {
    let u1 = (rng.unit() as f64).max(1e-12);
    let u2 = rng.unit() as f64;
    ((-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()) as f32
}
