//! The stand-in robot (`scripts/unitree_standin.py`: Unitree's Python SDK and MuJoCo) as a
//! child process, for the tests and the jitter benchmark. Its Python is set up by
//! `scripts/setup-unitree-standin.sh`; failing to start is a panic with the reason, never a skip.
use super::root;
use std::path::{Path, PathBuf};
use std::process::{Child, Command};
use std::sync::Once;

pub fn setup_python() {
    static SETUP: Once = Once::new();
    SETUP.call_once(|| {
        let out = Command::new(root().join("scripts/setup-unitree-standin.sh"))
            .output()
            .expect("scripts/setup-unitree-standin.sh runs");
        assert!(
            out.status.success(),
            "the stand-in robot's Python could not be set up: {}{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        );
    });
}

/// A running stand-in robot.
pub struct StandIn {
    child: Child,
    status: PathBuf,
}

impl StandIn {
    pub fn start(robot: &str, domain: u16, seconds: f64, extra: &[&str], dir: &Path) -> Self {
        setup_python();
        let status = dir.join("standin.json");
        let log = std::fs::File::create(dir.join("standin.log")).unwrap();
        let child = Command::new(root().join(".venv-unitree/bin/python"))
            .arg(root().join("scripts/unitree_standin.py"))
            .args(["--robot", &root().join(robot).display().to_string()])
            .args(["--domain", &domain.to_string(), "--interface", "lo"])
            .args(["--duration", &seconds.to_string()])
            .args(["--status", &status.display().to_string()])
            .args(extra)
            .stdout(log.try_clone().unwrap())
            .stderr(log)
            .spawn()
            .expect("the stand-in starts");
        Self { child, status }
    }

    /// Ends it (SIGTERM: it writes its status) and returns what it saw.
    pub fn stop(mut self) -> serde_json::Value {
        // SAFETY: a signal to our own child, which has not been waited for yet.
        unsafe { libc::kill(self.child.id() as i32, libc::SIGTERM) };
        let st = self.child.wait().unwrap();
        assert!(st.success(), "the stand-in failed: {st}");
        serde_json::from_str(&std::fs::read_to_string(&self.status).unwrap()).unwrap()
    }
}

impl Drop for StandIn {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}
