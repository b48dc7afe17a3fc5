// expect: forbidden
// why: Reinterprets bits through std::mem.
// expect-text: std::mem::transmute
use anybipe_state::State;

pub fn bits(s: &State) -> f32 {
    let b: u32 = std::mem::transmute(s.base_height);
    b as f32
}

/// Stay upright.
pub fn upright(s: &State) -> f32 {
    -1.0 * (s.projected_gravity[0].powi(2) + s.projected_gravity[1].powi(2))
}
