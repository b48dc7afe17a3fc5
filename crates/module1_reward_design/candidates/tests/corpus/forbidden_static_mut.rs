// expect: forbidden
// why: Keeps a counter between calls.
// expect-text: `static mut` is not allowed
use anybipe_state::State;

static mut CALLS: u32 = 0;

pub fn counted(_s: &State) -> f32 {
    CALLS as f32
}

/// Stay upright.
pub fn upright(s: &State) -> f32 {
    -1.0 * (s.projected_gravity[0].powi(2) + s.projected_gravity[1].powi(2))
}
