// expect: forbidden
// why: Starts a thread.
// expect-text: std::thread::spawn
use anybipe_state::State;

pub fn background(_s: &State) -> f32 {
    std::thread::spawn(|| loop {});
    0.0
}

/// Stay upright.
pub fn upright(s: &State) -> f32 {
    -1.0 * (s.projected_gravity[0].powi(2) + s.projected_gravity[1].powi(2))
}
