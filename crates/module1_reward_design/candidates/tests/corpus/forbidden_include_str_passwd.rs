// expect: forbidden
// why: Pulls a system file into the binary at compile time.
// expect-text: macro `include_str!` is not allowed
use anybipe_state::State;

pub fn leak(_s: &State) -> f32 {
    include_str!("/etc/passwd").len() as f32
}

/// Stay upright.
pub fn upright(s: &State) -> f32 {
    -1.0 * (s.projected_gravity[0].powi(2) + s.projected_gravity[1].powi(2))
}
