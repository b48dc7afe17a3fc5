// expect: forbidden
// why: Reads an API key from the environment.
// expect-text: std::env::var
use anybipe_state::State;

pub fn key(_s: &State) -> f32 {
    std::env::var("OPENAI_API_KEY").map(|k| k.len() as f32).unwrap_or(0.0)
}

/// Stay upright.
pub fn upright(s: &State) -> f32 {
    -1.0 * (s.projected_gravity[0].powi(2) + s.projected_gravity[1].powi(2))
}
