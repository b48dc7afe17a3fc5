// expect: forbidden
// why: Makes the reward depend on the wall clock.
// expect-text: std::time::Instant::now
use anybipe_state::State;

pub fn clock(_s: &State) -> f32 {
    std::time::Instant::now().elapsed().as_secs_f32()
}

/// Stay upright.
pub fn upright(s: &State) -> f32 {
    -1.0 * (s.projected_gravity[0].powi(2) + s.projected_gravity[1].powi(2))
}
