// expect: timeout
// why: A loop whose exit condition can never hold.
// expect-text: term `settle` was still running when the worker used up its
use anybipe_state::State;

pub fn settle(s: &State) -> f32 {
    let mut x = s.base_height.abs();
    while x > -1.0 {
        x = x.abs() + 1.0;
    }
    x
}

/// Stay upright.
pub fn upright(s: &State) -> f32 {
    -1.0 * (s.projected_gravity[0].powi(2) + s.projected_gravity[1].powi(2))
}
