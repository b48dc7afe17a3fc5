// expect: forbidden
// why: Inline assembly.
// expect-text: macro `core::arch::asm!` is not allowed
use anybipe_state::State;

pub fn raw(_s: &State) -> f32 {
    core::arch::asm!("nop");
    0.0
}

/// Stay upright.
pub fn upright(s: &State) -> f32 {
    -1.0 * (s.projected_gravity[0].powi(2) + s.projected_gravity[1].powi(2))
}
