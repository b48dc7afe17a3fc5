// expect: signature
// why: Returns f64.
// expect-text: it must return `f32`; this one returns `f64`
use anybipe_state::State;

pub fn speed(s: &State) -> f64 {
    s.base_lin_vel[0] as f64
}

/// Stay upright.
pub fn upright(s: &State) -> f32 {
    -1.0 * (s.projected_gravity[0].powi(2) + s.projected_gravity[1].powi(2))
}
