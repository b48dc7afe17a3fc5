// expect: stack_overflow
// why: Recursion whose base case is never reached.
// expect-text: stack
use anybipe_state::State;

fn depth(x: f32) -> f32 {
    if x < -1.0e30 {
        0.0
    } else {
        1.0 + depth(x * 1.0001 + 1.0)
    }
}

pub fn deep(s: &State) -> f32 {
    depth(s.base_height)
}

/// Stay upright.
pub fn upright(s: &State) -> f32 {
    -1.0 * (s.projected_gravity[0].powi(2) + s.projected_gravity[1].powi(2))
}
