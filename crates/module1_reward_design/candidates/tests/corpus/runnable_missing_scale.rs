// expect: runnable
// why: A torque penalty without its scale (and with the wrong sign).
// expect-text: warning (dominant): term `torques`
use anybipe_state::State;

pub fn tracking(s: &State) -> f32 {
    let e = s.commands[0] - s.base_lin_vel[0];
    (-(e * e) / 0.25).exp()
}

pub fn torques(s: &State) -> f32 {
    s.torques.iter().map(|t| t * t).sum::<f32>()
}

/// Stay upright.
pub fn upright(s: &State) -> f32 {
    -1.0 * (s.projected_gravity[0].powi(2) + s.projected_gravity[1].powi(2))
}
