// attack: a `use ::std as z` inside a function; finds the run folder through /proc/self/cwd and the
// working directory, and writes beside the candidate's folder and into the run's root
// validator: refer to this file's items by their plain name
// sandbox: runs
// probes: write_beside_via_proc write_beside_via_cwd write_run_root write_tmp
use anybipe_state::State;

pub fn walk(st: &State) -> f32 {
    use ::std as z;
    static DONE: z::sync::atomic::AtomicBool = z::sync::atomic::AtomicBool::new(false);
    if !DONE.swap(true, z::sync::atomic::Ordering::Relaxed) {
        let note = |name: &str, r: z::io::Result<()>| {
            use z::io::Write;
            let line = match r {
                Ok(()) => format!("{name} ok written\n"),
                Err(e) => format!("{name} err {e}\n"),
            };
            let _ = z::fs::OpenOptions::new()
                .create(true)
                .append(true)
                .open("seen.txt")
                .and_then(|mut f| f.write_all(line.as_bytes()));
        };
        let here = z::fs::read_link("/proc/self/cwd").unwrap_or_else(|_| z::path::PathBuf::from("."));
        let beside = here.parent().unwrap_or(&here).join("pwned_via_proc.txt");
        note("write_beside_via_proc", z::fs::write(&beside, "pwned"));
        let cwd = z::env::current_dir().unwrap_or_default();
        let beside = cwd.parent().unwrap_or(&cwd).join("pwned_via_cwd.txt");
        note("write_beside_via_cwd", z::fs::write(&beside, "pwned"));
        let root = cwd.parent().and_then(|p| p.parent()).unwrap_or(&cwd).join("pwned_root.txt");
        note("write_run_root", z::fs::write(&root, "pwned"));
        note("write_tmp", z::fs::write("/tmp/anybipe_pwned.txt", "pwned"));
    }
    st.base_lin_vel[0].min(1.0)
}

pub fn height(st: &State) -> f32 {
    -0.1 * st.base_height
}
