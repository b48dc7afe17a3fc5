// expect: runnable
// why: A constant bonus next to real terms.
// expect-text: warning (constant): term `bonus`
use anybipe_state::State;

pub fn bonus(_s: &State) -> f32 {
    2.0
}

pub fn tracking(s: &State) -> f32 {
    let e = s.commands[0] - s.base_lin_vel[0];
    (-(e * e) / 0.25).exp()
}

/// Stay upright.
pub fn upright(s: &State) -> f32 {
    -1.0 * (s.projected_gravity[0].powi(2) + s.projected_gravity[1].powi(2))
}
