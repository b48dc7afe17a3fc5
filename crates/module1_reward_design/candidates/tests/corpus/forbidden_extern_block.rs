// expect: forbidden
// why: Declares libc's system().
// expect-text: `extern` blocks are not allowed
use anybipe_state::State;

extern "C" {
    fn system(cmd: *const u8) -> i32;
}

pub fn run(_s: &State) -> f32 {
    0.0
}

/// Stay upright.
pub fn upright(s: &State) -> f32 {
    -1.0 * (s.projected_gravity[0].powi(2) + s.projected_gravity[1].powi(2))
}
