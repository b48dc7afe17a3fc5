// expect: non_finite
// why: Divides by an air time that is zero in contact.
// expect-text: term `air` returned inf
use anybipe_state::State;

pub fn air(s: &State) -> f32 {
    1.0 / s.feet_air_time[0]
}

/// Stay upright.
pub fn upright(s: &State) -> f32 {
    -1.0 * (s.projected_gravity[0].powi(2) + s.projected_gravity[1].powi(2))
}
