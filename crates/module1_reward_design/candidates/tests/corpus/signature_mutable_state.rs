// expect: signature
// why: Takes the state mutably.
// expect-text: its argument must be `&State`; this one is `&mut State`
use anybipe_state::State;

pub fn reset(s: &mut State) -> f32 {
    s.base_height = 0.0;
    0.0
}

/// Stay upright.
pub fn upright(s: &State) -> f32 {
    -1.0 * (s.projected_gravity[0].powi(2) + s.projected_gravity[1].powi(2))
}
