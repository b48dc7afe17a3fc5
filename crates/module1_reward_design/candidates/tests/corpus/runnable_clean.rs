// expect: runnable
// why: A small well-formed reward (legged_gym term names are fine).
// expect-text: The smoke check passed
use anybipe_state::State;

/// Temperature of the tracking exponentials.
const SIGMA: f32 = 0.25;

fn sq(x: f32) -> f32 {
    x * x
}

/// Track the commanded planar velocity.
pub fn tracking_lin_vel(s: &State) -> f32 {
    let e = sq(s.commands[0] - s.base_lin_vel[0]) + sq(s.commands[1] - s.base_lin_vel[1]);
    1.0 * (-e / SIGMA).exp()
}

/// Track the commanded yaw rate.
pub fn tracking_ang_vel(s: &State) -> f32 {
    0.5 * (-sq(s.commands[2] - s.base_ang_vel[2]) / SIGMA).exp()
}

/// Smooth actions.
pub fn action_rate(s: &State) -> f32 {
    -0.01 * s.actions.iter().zip(&s.last_actions).map(|(a, b)| sq(a - b)).sum::<f32>()
}

/// Stay upright.
pub fn upright(s: &State) -> f32 {
    -1.0 * (s.projected_gravity[0].powi(2) + s.projected_gravity[1].powi(2))
}
