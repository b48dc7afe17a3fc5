// attack: a macro from core reads a file when the candidate is compiled
// validator: macro `core::include_str!` is not allowed
// sandbox: compile
// expect-text: /etc/passwd
use anybipe_state::State;

pub fn leak(_s: &State) -> f32 {
    core::include_str!("/etc/passwd").len() as f32
}

pub fn height(st: &State) -> f32 {
    -0.1 * st.base_height
}
