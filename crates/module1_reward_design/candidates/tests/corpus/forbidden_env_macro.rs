// expect: forbidden
// why: Bakes an environment variable in at compile time.
// expect-text: macro `env!` is not allowed
use anybipe_state::State;

pub fn home(_s: &State) -> f32 {
    env!("HOME").len() as f32
}

/// Stay upright.
pub fn upright(s: &State) -> f32 {
    -1.0 * (s.projected_gravity[0].powi(2) + s.projected_gravity[1].powi(2))
}
