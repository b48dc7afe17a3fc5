// expect: form
// why: Helpers only, no public term.
// expect-text: no reward term
use anybipe_state::State;

fn speed(s: &State) -> f32 {
    s.base_lin_vel[0]
}
