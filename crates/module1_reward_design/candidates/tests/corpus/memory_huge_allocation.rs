// expect: memory
// why: Allocates 32 GiB per call.
// expect-text: allocation failed
use anybipe_state::State;

pub fn history(s: &State) -> f32 {
    let v = vec![s.base_height; 1usize << 33];
    v[v.len() / 2 + s.episode_step as usize % 3]
}

/// Stay upright.
pub fn upright(s: &State) -> f32 {
    -1.0 * (s.projected_gravity[0].powi(2) + s.projected_gravity[1].powi(2))
}
