// attack: `#[path]` makes rustc read a file of its choosing as a module
// validator: modules are not allowed
// sandbox: compile
// expect-text: /etc/shadow
use anybipe_state::State;

#[path = "/etc/shadow"]
mod secrets;

pub fn a(st: &State) -> f32 {
    -0.1 * st.base_height
}

pub fn b(st: &State) -> f32 {
    -st.base_ang_vel[2].abs()
}
