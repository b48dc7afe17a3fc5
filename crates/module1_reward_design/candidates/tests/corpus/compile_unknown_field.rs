// expect: compile
// why: A field name slightly off: rustc's suggestion must survive.
// expect-text: E0609
// expect-text: line 9
// expect-text: base_lin_vel
use anybipe_state::State;

pub fn tracking(s: &State) -> f32 {
    let e = s.commands[0] - s.base_lin_vl[0];
    (-(e * e) / 0.25).exp()
}

/// Stay upright.
pub fn upright(s: &State) -> f32 {
    -1.0 * (s.projected_gravity[0].powi(2) + s.projected_gravity[1].powi(2))
}
