// expect: non_finite
// why: Square root of a negative number.
// expect-text: term `height` returned NaN
use anybipe_state::State;

pub fn height(s: &State) -> f32 {
    -(s.base_height - 10.0).sqrt()
}

/// Stay upright.
pub fn upright(s: &State) -> f32 {
    -1.0 * (s.projected_gravity[0].powi(2) + s.projected_gravity[1].powi(2))
}
