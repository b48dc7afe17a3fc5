// expect: non_finite
// why: Logarithm of zero.
// expect-text: term `log_air` returned
use anybipe_state::State;

pub fn log_air(s: &State) -> f32 {
    s.feet_air_time[0].min(0.0).ln()
}

/// Stay upright.
pub fn upright(s: &State) -> f32 {
    -1.0 * (s.projected_gravity[0].powi(2) + s.projected_gravity[1].powi(2))
}
