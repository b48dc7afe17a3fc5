// expect: forbidden
// why: Loads another file as a module.
// expect-text: modules are not allowed
use anybipe_state::State;

mod helpers;

pub fn speed(s: &State) -> f32 {
    s.base_lin_vel[0]
}

/// Stay upright.
pub fn upright(s: &State) -> f32 {
    -1.0 * (s.projected_gravity[0].powi(2) + s.projected_gravity[1].powi(2))
}
