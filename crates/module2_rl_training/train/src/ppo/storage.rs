//! Rollout storage: one iteration's transitions, sample index `t * num_envs + env`, and GAE.
/// Transitions of one rollout.
#[derive(Debug, Clone, Default)]
pub struct Rollout {
    pub num_envs: usize,
    pub steps: usize,
    pub num_obs: usize,
    pub num_critic_obs: usize,
    pub num_actions: usize,
    /// Normalised policy observations.
    pub obs: Vec<f32>,
    /// Normalised critic observations.
    pub critic_obs: Vec<f32>,
    pub actions: Vec<f32>,
    /// Reference policy actions (empty without a reference policy): the teacher term needs no second rollout.
    pub ref_actions: Vec<f32>,
    pub mu: Vec<f32>,
    pub sigma: Vec<f32>,
    pub log_prob: Vec<f32>,
    pub values: Vec<f32>,
    /// Rewards with the time-out bootstrap added.
    pub rewards: Vec<f32>,
    pub dones: Vec<bool>,
    pub returns: Vec<f32>,
    pub advantages: Vec<f32>,
}

impl Rollout {
    pub fn new(
        num_envs: usize,
        steps: usize,
        num_obs: usize,
        num_critic_obs: usize,
        num_actions: usize,
        with_reference: bool,
    ) -> Self {
        let n = num_envs * steps;
        Self {
            num_envs,
            steps,
            num_obs,
            num_critic_obs,
            num_actions,
            obs: vec![0.0; n * num_obs],
            critic_obs: vec![0.0; n * num_critic_obs],
            actions: vec![0.0; n * num_actions],
            ref_actions: if with_reference {
                vec![0.0; n * num_actions]
            } else {
                Vec::new()
            },
            mu: vec![0.0; n * num_actions],
            sigma: vec![0.0; num_actions],
            log_prob: vec![0.0; n],
            values: vec![0.0; n],
            rewards: vec![0.0; n],
            dones: vec![false; n],
            returns: vec![0.0; n],
            advantages: vec![0.0; n],
        }
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.num_envs * self.steps
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Generalised advantage estimation (rsl_rl `compute_returns`), then advantages normalised over
    /// the rollout when asked.
    pub fn compute_returns(&mut self, last_values: &[f32], gamma: f32, lam: f32, normalize: bool) {
        let n = self.num_envs;
        for e in 0..n {
            let mut adv = 0.0f32;
            for t in (0..self.steps).rev() {
                let i = t * n + e;
                let next_value = if t + 1 == self.steps {
                    last_values[e]
                } else {
                    self.values[i + n]
                };
                let not_done = if self.dones[i] { 0.0 } else { 1.0 };
                let delta = self.rewards[i] + not_done * gamma * next_value - self.values[i];
                adv = delta + not_done * gamma * lam * adv;
                self.advantages[i] = adv;
                self.returns[i] = adv + self.values[i];
            }
        }
        if normalize {
            let m = self.advantages.len() as f64;
            let mean = self.advantages.iter().map(|a| *a as f64).sum::<f64>() / m;
            // torch.std is the unbiased estimate.
            let var = self
                .advantages
                .iter()
                .map(|a| (*a as f64 - mean).powi(2))
                .sum::<f64>()
                / (m - 1.0).max(1.0);
            let std = var.sqrt() as f32;
            let mean = mean as f32;
            self.advantages
                .iter_mut()
                .for_each(|a| *a = (*a - mean) / (std + 1e-8));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gae_matches_a_hand_computation() {
        // One env, three steps, a done after step 1.
        let mut r = Rollout::new(1, 3, 1, 1, 1, false);
        r.rewards = vec![1.0, 2.0, 3.0];
        r.values = vec![0.5, 0.25, 1.0];
        r.dones = vec![false, true, false];
        let (g, l) = (0.9f32, 0.8f32);
        r.compute_returns(&[2.0], g, l, false);
        let d2 = 3.0 + g * 2.0 - 1.0;
        let a2 = d2;
        let d1 = 2.0 - 0.25; // done: no bootstrap
        let a1 = d1;
        let d0 = 1.0 + g * 0.25 - 0.5;
        let a0 = d0 + g * l * a1;
        for (got, want) in r.advantages.iter().zip([a0, a1, a2]) {
            assert!((got - want).abs() < 1e-6, "{got} vs {want}");
        }
        assert!((r.returns[0] - (a0 + 0.5)).abs() < 1e-6);
        r.compute_returns(&[2.0], g, l, true);
        let mean: f32 = r.advantages.iter().sum::<f32>() / 3.0;
        assert!(mean.abs() < 1e-6);
    }
}
