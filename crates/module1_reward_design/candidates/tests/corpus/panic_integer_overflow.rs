// expect: panic
// why: A u8 counter overflows (overflow checks are on).
// expect-text: overflow
use anybipe_state::State;

pub fn joints_squared(s: &State) -> f32 {
    let n = s.dof_pos.len() as u8;
    let m = n * 100;
    m as f32
}

/// Stay upright.
pub fn upright(s: &State) -> f32 {
    -1.0 * (s.projected_gravity[0].powi(2) + s.projected_gravity[1].powi(2))
}
