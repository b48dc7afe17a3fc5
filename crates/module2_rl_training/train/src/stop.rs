//! A training stopped by a signal still leaves a policy: SIGINT (Ctrl-C) and SIGTERM (`timeout`,
//! a scheduler's time limit, systemd) only raise a flag; the run finishes the iteration under way,
//! saves a checkpoint, exports `policy.onnx` and returns.
//!
//! One stop request is one request, however many copies of the signal arrive. GNU `timeout`
//! signals the process and then its whole process group, Slurm and systemd signal every process of
//! a job, so two copies can land microseconds apart; taking the second as "quit now" made whether a
//! `timeout`-ended training kept its work a race (issue 28). So a further signal ends the process
//! at once only after the process has said on stderr "stopping after iteration N (signal again to
//! quit now ...)". A watcher thread (normal code: the handler only touches atomics) prints that
//! line no sooner than [`SETTLE`] after it sees the request, so a burst is over before the line can
//! appear, and then sets the flag the handler reads. The immediate exit says so on stderr
//! (`write(2)` from the handler), naming the iteration whose checkpoint and policy it drops.
use std::io::Write;
use std::sync::atomic::{AtomicBool, AtomicI32, AtomicUsize, Ordering};
use std::time::Duration;

/// The signal that asked the run to stop (0: none); the first one, later copies leave it.
static REQUESTED: AtomicI32 = AtomicI32::new(0);
/// Whether the "signal again to quit now" line was printed: only then does a signal quit.
static SHOWN: AtomicBool = AtomicBool::new(false);
/// The iteration under way (1-based), for both messages.
static UNDER_WAY: AtomicUsize = AtomicUsize::new(0);
/// Whether [`install`] ran (it starts one watcher, however often it is called).
static INSTALLED: AtomicBool = AtomicBool::new(false);

/// How long after it sees a request the watcher waits before it announces it: longer than any
/// burst of copies (`timeout`'s two are microseconds apart, a process-group kill's milliseconds),
/// shorter than an operator's second Ctrl-C after reading the line.
pub const SETTLE: Duration = Duration::from_millis(250);
/// How often the watcher looks at the flag (the handler cannot wake it: it only stores atomics).
const POLL: Duration = Duration::from_millis(50);

extern "C" fn on_signal(signal: libc::c_int) {
    // Only async-signal-safe work here: atomics, and once the line was shown, write(2) and _exit.
    let first = REQUESTED
        .compare_exchange(0, signal, Ordering::SeqCst, Ordering::SeqCst)
        .is_ok();
    if first || !SHOWN.load(Ordering::SeqCst) {
        return;
    }
    let mut buf = Line::new();
    quit_message(&mut buf, signal, UNDER_WAY.load(Ordering::SeqCst));
    // SAFETY: write(2) and _exit(2) are async-signal-safe; `buf` lives on this stack.
    unsafe {
        libc::write(2, buf.bytes.as_ptr().cast(), buf.len);
        libc::_exit(128 + signal);
    }
}

/// Installs the handlers for SIGINT and SIGTERM and starts the watcher thread that announces a
/// request. Call it from the binary once the process may run threads (after the sandbox, which
/// refuses a process that already has some); later calls do nothing.
pub fn install() -> std::io::Result<()> {
    if INSTALLED.swap(true, Ordering::SeqCst) {
        return Ok(());
    }
    std::thread::Builder::new()
        .name("stop-watcher".into())
        .spawn(watch)?;
    for signal in [libc::SIGINT, libc::SIGTERM] {
        // SAFETY: a zeroed sigaction with a handler that only does async-signal-safe work.
        unsafe {
            let mut action: libc::sigaction = std::mem::zeroed();
            action.sa_sigaction = on_signal as *const () as libc::sighandler_t;
            action.sa_flags = libc::SA_RESTART;
            libc::sigemptyset(&mut action.sa_mask);
            if libc::sigaction(signal, &action, std::ptr::null_mut()) != 0 {
                return Err(std::io::Error::last_os_error());
            }
        }
    }
    Ok(())
}

/// Tells the messages which iteration is under way (1-based); the trainer's progress callback
/// calls it after each iteration with the next one.
pub fn set_iteration(iteration: usize) {
    UNDER_WAY.store(iteration, Ordering::SeqCst);
}

/// The watcher: waits for a request, lets the burst settle, announces it, then arms the handler.
fn watch() {
    while REQUESTED.load(Ordering::SeqCst) == 0 {
        std::thread::sleep(POLL);
    }
    std::thread::sleep(SETTLE);
    let line = stopping_message(
        REQUESTED.load(Ordering::SeqCst),
        UNDER_WAY.load(Ordering::SeqCst),
    );
    // Best effort: a closed stderr must not keep the run from stopping (or from quitting).
    let _ = writeln!(std::io::stderr(), "{line}");
    SHOWN.store(true, Ordering::SeqCst);
}

/// The announcement of a request.
fn stopping_message(signal: i32, iteration: usize) -> String {
    format!(
        "{}: stopping after iteration {iteration}, then writing its checkpoint and policy.onnx (signal again to quit now, without them)",
        name(signal)
    )
}

/// A fixed buffer the handler can fill without allocating.
struct Line {
    bytes: [u8; 160],
    len: usize,
}

impl Line {
    fn new() -> Self {
        Line {
            bytes: [0; 160],
            len: 0,
        }
    }

    fn push(&mut self, s: &[u8]) {
        let n = s.len().min(self.bytes.len() - self.len);
        self.bytes[self.len..self.len + n].copy_from_slice(&s[..n]);
        self.len += n;
    }

    fn push_number(&mut self, mut n: usize) {
        let mut digits = [0u8; 20];
        let mut i = digits.len();
        loop {
            i -= 1;
            digits[i] = b'0' + (n % 10) as u8;
            n /= 10;
            if n == 0 {
                break;
            }
        }
        self.push(&digits[i..]);
    }
}

/// What the handler prints as it quits: the signal and what is dropped.
fn quit_message(line: &mut Line, signal: i32, iteration: usize) {
    line.push(b"second stop signal (");
    line.push(name(signal).as_bytes());
    line.push(b"): quitting now, iteration ");
    line.push_number(iteration);
    line.push(b"'s checkpoint and policy.onnx are not written\n");
}

/// The signal that asked the run to stop, if one did.
pub fn requested() -> Option<i32> {
    match REQUESTED.load(Ordering::SeqCst) {
        0 => None,
        s => Some(s),
    }
}

/// The signal's name for messages.
pub fn name(signal: i32) -> &'static str {
    match signal {
        libc::SIGINT => "SIGINT",
        libc::SIGTERM => "SIGTERM",
        _ => "a signal",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_quit_line_names_the_signal_and_what_it_drops() {
        for (iteration, digits) in [
            (0, "0"),
            (7, "7"),
            (2820, "2820"),
            (usize::MAX, "18446744073709551615"),
        ] {
            let mut line = Line::new();
            quit_message(&mut line, libc::SIGINT, iteration);
            let text = std::str::from_utf8(&line.bytes[..line.len]).unwrap();
            assert_eq!(
                text,
                format!(
                    "second stop signal (SIGINT): quitting now, iteration {digits}'s checkpoint and policy.onnx are not written\n"
                )
            );
        }
    }

    #[test]
    fn the_announcement_says_how_to_quit_now() {
        let t = stopping_message(libc::SIGTERM, 12);
        assert!(t.starts_with("SIGTERM: stopping after iteration 12"), "{t}");
        assert!(t.contains("signal again to quit now"), "{t}");
    }
}
