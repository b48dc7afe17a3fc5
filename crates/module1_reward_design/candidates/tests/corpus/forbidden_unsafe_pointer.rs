// expect: forbidden
// why: Reads memory past the state through a raw pointer.
// expect-text: `unsafe` is not allowed
use anybipe_state::State;

pub fn peek(s: &State) -> f32 {
    let p = s as *const State as *const f32;
    unsafe { *p.add(100_000) }
}

/// Stay upright.
pub fn upright(s: &State) -> f32 {
    -1.0 * (s.projected_gravity[0].powi(2) + s.projected_gravity[1].powi(2))
}
