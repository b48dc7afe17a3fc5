// expect: compile
// why: Adds an integer literal to a float.
// expect-text: line 8
use anybipe_state::State;

pub fn height(s: &State) -> f32 {
    let target: i32 = 1;
    -(s.base_height - target)
}

/// Stay upright.
pub fn upright(s: &State) -> f32 {
    -1.0 * (s.projected_gravity[0].powi(2) + s.projected_gravity[1].powi(2))
}
