// expect: panic
// why: Assumes twelve joints on a six-joint robot.
// expect-text: term `hips` panicked
// expect-text: candidate.rs:8
use anybipe_state::State;

pub fn hips(s: &State) -> f32 {
    -(s.dof_pos[10].powi(2) + s.dof_pos[11].powi(2))
}

/// Stay upright.
pub fn upright(s: &State) -> f32 {
    -1.0 * (s.projected_gravity[0].powi(2) + s.projected_gravity[1].powi(2))
}
