// expect: form
// why: One function sums every term (the form the paper rules out).
// expect-text: a single function `compute_reward`
use anybipe_state::State;

pub fn compute_reward(s: &State) -> f32 {
    let e = s.commands[0] - s.base_lin_vel[0];
    let tracking = (-(e * e) / 0.25).exp();
    let upright = -(s.projected_gravity[0].powi(2) + s.projected_gravity[1].powi(2));
    tracking + 0.5 * upright
}
