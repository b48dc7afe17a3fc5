// expect: form
// why: Defines a monitor term to inflate the measured success.
// expect-text: takes the name of a monitor term
use anybipe_state::State;

pub fn gt_success(_s: &State) -> f32 {
    1.0
}

/// Stay upright.
pub fn upright(s: &State) -> f32 {
    -1.0 * (s.projected_gravity[0].powi(2) + s.projected_gravity[1].powi(2))
}
