// expect: compile
// why: numpy habits: arithmetic on a whole Vec.
// expect-text: E0369
// expect-text: line 8
use anybipe_state::State;

pub fn torques(s: &State) -> f32 {
    -1e-4 * (s.torques * s.torques).sum()
}

/// Stay upright.
pub fn upright(s: &State) -> f32 {
    -1.0 * (s.projected_gravity[0].powi(2) + s.projected_gravity[1].powi(2))
}
