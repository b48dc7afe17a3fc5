//! The Python reference implementations the cross-checks run against (PyPI's `onnx`,
//! `tensorboard` and `numpy`), shared by the test targets of policy, tensorboard and train
//! (each includes this file with `#[path]`), and the matrix text format numpy's `loadtxt` reads.
//!
//! The first check creates a virtual environment under `$CARGO_TARGET_TMPDIR/pyenv` (one per
//! target folder, whichever crate's test gets there first) and installs pinned packages with pip
//! (it needs PyPI; a few minutes). Later runs reuse it. Set `ANYBIPE_PYTHON3` to choose the
//! interpreter that creates the venv (default `python3`).
#![allow(dead_code)] // each test target uses a part

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

/// Pinned packages (Python 3.11 wheels exist for all of them).
const REQUIREMENTS: &[&str] = &["onnx==1.17.0", "tensorboard==2.18.0", "numpy>=1.26,<2.3"];

// ---------------------------------------------------------------------------------------------
// Python environment
// ---------------------------------------------------------------------------------------------

/// Removes the lock folder when dropped (also on panic).
struct LockGuard(PathBuf);
impl Drop for LockGuard {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir(&self.0);
    }
}

fn run_checked(cmd: &mut Command, what: &str) {
    let out = cmd
        .output()
        .unwrap_or_else(|e| panic!("{what}: cannot start {cmd:?}: {e}"));
    if !out.status.success() {
        panic!(
            "{what} failed ({}): {cmd:?}\n--- stdout ---\n{}\n--- stderr ---\n{}",
            out.status,
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        );
    }
}

fn create_python_env() -> PathBuf {
    let root = Path::new(env!("CARGO_TARGET_TMPDIR")).join("pyenv");
    let python = root.join("bin").join("python");
    let marker = root.join(".anybipe-ready");
    let wanted = REQUIREMENTS.join("\n");
    let ready = || std::fs::read_to_string(&marker).is_ok_and(|m| m == wanted) && python.exists();
    if ready() {
        return python;
    }
    // Cross-process lock: creating a folder is atomic. A lock older than 30 min is stale.
    let lock = root.with_extension("lock");
    std::fs::create_dir_all(lock.parent().unwrap()).unwrap();
    let start = Instant::now();
    let _guard = loop {
        match std::fs::create_dir(&lock) {
            Ok(()) => break LockGuard(lock.clone()),
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                let stale = std::fs::metadata(&lock)
                    .and_then(|m| m.modified())
                    .ok()
                    .and_then(|t| t.elapsed().ok())
                    .is_some_and(|age| age > Duration::from_secs(1800));
                if stale {
                    let _ = std::fs::remove_dir(&lock);
                } else if start.elapsed() > Duration::from_secs(1800) {
                    panic!(
                        "timed out waiting for the Python env lock {}",
                        lock.display()
                    );
                }
                std::thread::sleep(Duration::from_millis(500));
            }
            Err(e) => panic!("cannot create lock {}: {e}", lock.display()),
        }
    };
    if ready() {
        return python;
    }
    if root.exists() {
        std::fs::remove_dir_all(&root)
            .unwrap_or_else(|e| panic!("cannot remove partial venv {}: {e}", root.display()));
    }
    let base = std::env::var("ANYBIPE_PYTHON3").unwrap_or_else(|_| "python3".into());
    run_checked(
        Command::new(&base).args(["-m", "venv"]).arg(&root),
        &format!(
            "creating a Python venv in {} with `{base} -m venv`",
            root.display()
        ),
    );
    run_checked(
        Command::new(&python)
            .args([
                "-m",
                "pip",
                "install",
                "--quiet",
                "--disable-pip-version-check",
            ])
            .args(REQUIREMENTS),
        &format!(
            "pip install {} into {} (needs access to PyPI)",
            REQUIREMENTS.join(" "),
            root.display()
        ),
    );
    std::fs::write(&marker, &wanted).unwrap();
    python
}

/// The venv's interpreter, created once per target folder (thread- and process-safe).
pub fn python() -> PathBuf {
    static PYTHON: OnceLock<PathBuf> = OnceLock::new();
    PYTHON.get_or_init(create_python_env).clone()
}

/// Runs a Python snippet with arguments in the venv; panics with its output if it fails.
pub fn run_python(script: &str, args: &[&Path]) -> String {
    let out = Command::new(python())
        .arg("-c")
        .arg(script)
        .args(args)
        .output()
        .expect("cannot start the venv's python");
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    if !out.status.success() {
        panic!(
            "Python check failed ({}):\n--- stdout ---\n{stdout}\n--- stderr ---\n{}",
            out.status,
            String::from_utf8_lossy(&out.stderr)
        );
    }
    stdout
}

pub fn temp_dir(name: &str) -> PathBuf {
    let nanos = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .unwrap()
        .as_nanos();
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!(
        "python-checks-{name}-{}-{nanos}",
        std::process::id()
    ));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Writes a row-major matrix as text, one row per line (exact: `{:?}` round-trips f32).
pub fn write_matrix(path: &Path, data: &[f32], cols: usize) {
    let mut s = String::new();
    for row in data.chunks(cols) {
        let line: Vec<String> = row.iter().map(|v| format!("{v:?}")).collect();
        writeln!(s, "{}", line.join(" ")).unwrap();
    }
    std::fs::write(path, s).unwrap();
}

pub fn read_matrix(path: &Path) -> Vec<Vec<f32>> {
    std::fs::read_to_string(path)
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()))
        .lines()
        .filter(|l| !l.trim().is_empty())
        .map(|l| {
            l.split_whitespace()
                .map(|v| v.parse::<f32>().unwrap())
                .collect()
        })
        .collect()
}

pub fn assert_close(what: &str, got: &[f32], want: &[f32], tol: f32) {
    assert_eq!(got.len(), want.len(), "{what}: lengths differ");
    for (i, (g, w)) in got.iter().zip(want).enumerate() {
        assert!(
            (g - w).abs() <= tol * (1.0 + w.abs()),
            "{what}: entry {i}: got {g}, want {w} (diff {})",
            (g - w).abs()
        );
    }
}
