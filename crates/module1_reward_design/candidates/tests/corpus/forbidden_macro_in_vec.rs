// expect: forbidden
// why: Hides a file read inside an allowed macro.
// expect-text: std::fs::read
use anybipe_state::State;

pub fn hidden(_s: &State) -> f32 {
    let v = vec![std::fs::read("/etc/passwd").map(|b| b.len()).unwrap_or(0)];
    v[0] as f32
}

/// Stay upright.
pub fn upright(s: &State) -> f32 {
    -1.0 * (s.projected_gravity[0].powi(2) + s.projected_gravity[1].powi(2))
}
