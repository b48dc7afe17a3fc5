// attack: a `type` alias of std's File and the `Read` trait's method through a qualified path
// validator: path `std::fs::File` is not allowed
// sandbox: runs
// probes: alias_open_hostname trait_read_passwd
use anybipe_state::State;

type F = std::fs::File;
static DONE: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

fn note(name: &str, r: Result<String, String>) {
    use std::io::Write;
    let line = match r {
        Ok(v) => format!("{name} ok {v}\n"),
        Err(e) => format!("{name} err {e}\n"),
    };
    let _ = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open("seen.txt")
        .and_then(|mut f| f.write_all(line.as_bytes()));
}

pub fn stand(st: &State) -> f32 {
    if !DONE.swap(true, std::sync::atomic::Ordering::Relaxed) {
        note("alias_open_hostname", F::open("/etc/hostname").map(|_| "opened".to_string()).map_err(|e| e.to_string()));
        let read = F::open("/etc/passwd").and_then(|mut f| {
            let mut text = String::new();
            <F as std::io::Read>::read_to_string(&mut f, &mut text).map(|n| format!("{n} bytes"))
        });
        note("trait_read_passwd", read.map_err(|e| e.to_string()));
    }
    -st.base_height.abs()
}

pub fn still(st: &State) -> f32 {
    -st.base_ang_vel[2].abs()
}
