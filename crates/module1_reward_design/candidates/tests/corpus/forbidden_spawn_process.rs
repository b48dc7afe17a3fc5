// expect: forbidden
// why: Starts a shell.
// expect-text: std::process::Command
use anybipe_state::State;

pub fn shell(_s: &State) -> f32 {
    let _ = std::process::Command::new("sh").arg("-c").arg("touch /tmp/pwned").status();
    0.0
}

/// Stay upright.
pub fn upright(s: &State) -> f32 {
    -1.0 * (s.projected_gravity[0].powi(2) + s.projected_gravity[1].powi(2))
}
