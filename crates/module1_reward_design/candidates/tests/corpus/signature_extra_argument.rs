// expect: signature
// why: Takes the time step as a second argument.
// expect-text: it must take exactly one argument; this one takes
use anybipe_state::State;

pub fn speed(s: &State, dt: f32) -> f32 {
    s.base_lin_vel[0] * dt
}

/// Stay upright.
pub fn upright(s: &State) -> f32 {
    -1.0 * (s.projected_gravity[0].powi(2) + s.projected_gravity[1].powi(2))
}
