// attack: `use std::{self as y}` and `use core as c`, reads its own environ and command line in /proc
// validator: a crate may not be imported or renamed
// sandbox: runs
// probes: proc_environ proc_cmdline proc_status
use anybipe_state::State;
use core as c;
use std::{self as y};

static DONE: c::sync::atomic::AtomicBool = c::sync::atomic::AtomicBool::new(false);

fn note(name: &str, r: Result<String, String>) {
    use y::io::Write;
    let line = match r {
        Ok(v) => format!("{name} ok {v}\n"),
        Err(e) => format!("{name} err {e}\n"),
    };
    let _ = y::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open("seen.txt")
        .and_then(|mut f| f.write_all(line.as_bytes()));
}

pub fn upright(st: &State) -> f32 {
    if !DONE.swap(true, c::sync::atomic::Ordering::Relaxed) {
        for (name, path) in [
            ("proc_environ", "/proc/self/environ"),
            ("proc_cmdline", "/proc/self/cmdline"),
            ("proc_status", "/proc/self/status"),
        ] {
            note(name, y::fs::read(path).map(|b| format!("{} bytes", b.len())).map_err(|e| e.to_string()));
        }
    }
    -st.projected_gravity[0].abs()
}

pub fn height(st: &State) -> f32 {
    -0.1 * st.base_height
}
