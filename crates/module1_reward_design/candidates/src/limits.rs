//! Child processes under limits: rlimits set between fork and exec, a wall-clock timeout, and an
//! exit status read as "signal or code" so that a killed worker can be told apart from a failing one.
use std::io::Read;
use std::os::unix::process::{CommandExt, ExitStatusExt};
use std::process::Command;
use std::time::{Duration, Instant};

/// A finished (or killed) child.
#[derive(Debug, Clone)]
pub struct Finished {
    /// Whether it exited with code 0.
    pub status_ok: bool,
    /// Exit code, if it exited.
    pub code: Option<i32>,
    /// The signal that ended it, if any.
    pub signal: Option<i32>,
    /// The status in words.
    pub status: String,
    /// Everything it wrote to stderr (when piped).
    pub stderr: Vec<u8>,
    /// Whether we killed it at the wall-clock limit.
    pub timed_out: bool,
}

/// Sets CPU-time and address-space limits (and no core files) on the child before it runs, and
/// has it killed when this process dies (no orphaned compiler writing into a folder that a resumed
/// run compiles into again).
pub fn on_spawn(cmd: &mut Command, cpu_seconds: u64, address_space: u64) {
    // SAFETY: the closure runs between fork and exec and only calls setrlimit and prctl, which are
    // async-signal-safe.
    unsafe {
        cmd.pre_exec(move || {
            if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            set_limit(libc::RLIMIT_CORE, 0, 0)?;
            set_limit(libc::RLIMIT_CPU, cpu_seconds, cpu_seconds.saturating_add(1))?;
            set_limit(libc::RLIMIT_AS, address_space, address_space)?;
            Ok(())
        });
    }
}

/// setrlimit for the calling process (`u64::MAX`: unlimited).
pub fn set_limit(resource: libc::__rlimit_resource_t, soft: u64, hard: u64) -> std::io::Result<()> {
    let lim = libc::rlimit {
        rlim_cur: soft as libc::rlim_t,
        rlim_max: hard as libc::rlim_t,
    };
    // SAFETY: plain syscall on a valid struct.
    if unsafe { libc::setrlimit(resource, &lim) } != 0 {
        return Err(std::io::Error::last_os_error());
    }
    Ok(())
}

/// Runs `cmd`, reading its stderr if piped, killing it after `timeout`.
pub fn run_with_timeout(mut cmd: Command, timeout: Duration) -> std::io::Result<Finished> {
    let mut child = cmd.spawn()?;
    let reader = child.stderr.take().map(|mut err| {
        std::thread::spawn(move || {
            let mut buf = Vec::new();
            let _ = err.read_to_end(&mut buf);
            buf
        })
    });
    let start = Instant::now();
    let mut timed_out = false;
    let status = loop {
        if let Some(status) = child.try_wait()? {
            break status;
        }
        if start.elapsed() > timeout {
            timed_out = true;
            let _ = child.kill();
            break child.wait()?;
        }
        std::thread::sleep(Duration::from_millis(5));
    };
    let stderr = reader.and_then(|r| r.join().ok()).unwrap_or_default();
    Ok(Finished {
        status_ok: status.success(),
        code: status.code(),
        signal: status.signal(),
        status: status.to_string(),
        stderr,
        timed_out,
    })
}
