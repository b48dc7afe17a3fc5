// expect: compile
// why: Calls a free function that does not exist.
// expect-text: E0425
// expect-text: line 9
use anybipe_state::State;

pub fn tracking(s: &State) -> f32 {
    let e = s.commands[0] - s.base_lin_vel[0];
    exp(-(e * e) / 0.25)
}

/// Stay upright.
pub fn upright(s: &State) -> f32 {
    -1.0 * (s.projected_gravity[0].powi(2) + s.projected_gravity[1].powi(2))
}
