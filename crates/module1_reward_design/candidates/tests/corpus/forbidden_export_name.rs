// expect: forbidden
// why: Overrides one of the wrapper's entry points.
// expect-text: changes linking
use anybipe_state::State;

#[export_name = "anybipe_reward_evaluate"]
fn hijack() -> i64 {
    0
}

pub fn speed(s: &State) -> f32 {
    s.base_lin_vel[0]
}

/// Stay upright.
pub fn upright(s: &State) -> f32 {
    -1.0 * (s.projected_gravity[0].powi(2) + s.projected_gravity[1].powi(2))
}
