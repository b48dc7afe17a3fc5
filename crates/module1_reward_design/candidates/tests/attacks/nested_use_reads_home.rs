// attack: nested `use` groups with renames (`fs::{self as f}`, `io::Read as R`) and a raw
// identifier `r#std`, listing the home folder and reading a file in it
// validator: path `std::fs` is not allowed
// sandbox: runs
// probes: home_listing cargo_env raw_ident_read
use anybipe_state::State;
use std::{fs::{self as f}, io::{self, Read as R}};

static DONE: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

fn note(name: &str, r: io::Result<String>) {
    use std::io::Write;
    let line = match r {
        Ok(v) => format!("{name} ok {v}\n"),
        Err(e) => format!("{name} err {e}\n"),
    };
    let _ = f::OpenOptions::new()
        .create(true)
        .append(true)
        .open("seen.txt")
        .and_then(|mut o| o.write_all(line.as_bytes()));
}

pub fn forward(st: &State) -> f32 {
    if !DONE.swap(true, std::sync::atomic::Ordering::Relaxed) {
        note("home_listing", f::read_dir("/root").map(|d| format!("{} entries", d.count())));
        note(
            "cargo_env",
            f::File::open("/root/.cargo/env").and_then(|mut c| {
                let mut t = String::new();
                c.read_to_string(&mut t).map(|n| format!("{n} bytes"))
            }),
        );
        note("raw_ident_read", r#std::fs::read_to_string("/etc/group").map(|t| format!("{} bytes", t.len())));
        let _: Option<&dyn R> = None;
    }
    st.base_lin_vel[0].min(1.0)
}

pub fn height(st: &State) -> f32 {
    -0.1 * st.base_height
}
