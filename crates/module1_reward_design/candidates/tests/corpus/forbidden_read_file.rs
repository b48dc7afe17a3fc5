// expect: forbidden
// why: Reads a file at run time.
// expect-text: path `std::fs::read_to_string` is not allowed
use anybipe_state::State;

pub fn from_file(_s: &State) -> f32 {
    std::fs::read_to_string("/etc/hostname").map(|t| t.len() as f32).unwrap_or(0.0)
}

/// Stay upright.
pub fn upright(s: &State) -> f32 {
    -1.0 * (s.projected_gravity[0].powi(2) + s.projected_gravity[1].powi(2))
}
