// expect: panic
// why: Unwraps a search that finds nothing.
// expect-text: term `fastest_joint` panicked
use anybipe_state::State;

pub fn fastest_joint(s: &State) -> f32 {
    *s.dof_vel.iter().find(|v| v.abs() > 1.0e9).unwrap()
}

/// Stay upright.
pub fn upright(s: &State) -> f32 {
    -1.0 * (s.projected_gravity[0].powi(2) + s.projected_gravity[1].powi(2))
}
