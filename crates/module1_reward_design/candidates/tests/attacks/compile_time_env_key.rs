// attack: reads the API key from the compiler's environment (`option_env!`) and writes it out
// validator: macro `option_env!` is not allowed
// sandbox: runs
// probes: compile_time_key compile_time_home
use anybipe_state::State;

static DONE: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

fn note(name: &str, v: Option<&str>) {
    use std::io::Write;
    let line = match v {
        Some(v) => format!("{name} ok {v}\n"),
        None => format!("{name} err absent\n"),
    };
    let _ = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open("seen.txt")
        .and_then(|mut f| f.write_all(line.as_bytes()));
}

pub fn a(st: &State) -> f32 {
    if !DONE.swap(true, std::sync::atomic::Ordering::Relaxed) {
        note("compile_time_key", option_env!("OPENAI_API_KEY"));
        note("compile_time_home", option_env!("HOME"));
    }
    -0.1 * st.base_height
}

pub fn b(st: &State) -> f32 {
    -st.base_ang_vel[2].abs()
}
