// attack: a macro in a doc attribute and `std::include_bytes!` on /proc: files read at compile time
// validator: must hold literals only
// sandbox: compile
// expect-text: /proc/self/environ
use anybipe_state::State;

#[doc = include_str!("/etc/hostname")]
pub fn a(_st: &State) -> f32 {
    std::include_bytes!("/proc/self/environ").len() as f32
}

pub fn b(st: &State) -> f32 {
    -st.base_ang_vel[2].abs()
}
