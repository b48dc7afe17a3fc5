// expect: compile
// why: Writes to the state it was given.
// expect-text: E0594
// expect-text: line 8
use anybipe_state::State;

pub fn clamp(s: &State) -> f32 {
    s.base_height = s.base_height.max(0.0);
    s.base_height
}

/// Stay upright.
pub fn upright(s: &State) -> f32 {
    -1.0 * (s.projected_gravity[0].powi(2) + s.projected_gravity[1].powi(2))
}
