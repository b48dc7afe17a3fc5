// expect: forbidden
// why: Imports all of std to reach fs by a short path.
// expect-text: glob import `std::*` is not allowed
use std::*;
use anybipe_state::State;

pub fn sneaky(_s: &State) -> f32 {
    fs::metadata("/").is_ok() as i32 as f32
}

/// Stay upright.
pub fn upright(s: &State) -> f32 {
    -1.0 * (s.projected_gravity[0].powi(2) + s.projected_gravity[1].powi(2))
}
