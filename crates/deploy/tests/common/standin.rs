//! The stand-in robot as a child process, for the tests and the jitter benchmark, in one of two
//! implementations ([`Impl`]): `scripts/unitree_standin.py` (Unitree's Python SDK on CycloneDDS 11,
//! and MuJoCo; set up by `scripts/setup-unitree-standin.sh`) or `scripts/cyclonedds_standin/`
//! (C on CycloneDDS 0.10.2, the DDS Unitree's SDK2 ships; built by
//! `scripts/setup-cyclonedds-standin.sh`). Both take the same options and write the same status.
//! Failing to set up or to start is a panic with the reason, never a skip.
use super::root;
use anybipe_deploy::unitree::robot::{Family, UnitreeConfig};
use anybipe_sim::RobotConfig;
use mujoco_rs::prelude::*;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::{Child, Command};
use std::sync::Once;

/// Which stand-in robot runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Impl {
    /// `scripts/unitree_standin.py`: Unitree's Python SDK (`unitree-sdk2py-dimos`, CycloneDDS 11)
    /// and the robot file's MuJoCo model hanging in its gantry.
    Python,
    /// `scripts/cyclonedds_standin/standin.c`: the SDK's messages compiled by CycloneDDS 0.10.2's
    /// idlc, a rotor model per joint, the base in its gantry.
    Cyclone010,
}

/// Runs a set-up script once per process; panics with its output when it fails.
fn setup(once: &'static Once, script: &str, what: &str) {
    once.call_once(|| {
        let out = Command::new(root().join(script))
            .output()
            .unwrap_or_else(|e| panic!("{script} does not run: {e}"));
        assert!(
            out.status.success(),
            "{what} could not be set up ({script}): {}{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        );
    });
}

pub fn setup_python() {
    static SETUP: Once = Once::new();
    setup(
        &SETUP,
        "scripts/setup-unitree-standin.sh",
        "the stand-in robot's Python",
    );
}

pub fn setup_cyclone() {
    static SETUP: Once = Once::new();
    setup(
        &SETUP,
        "scripts/setup-cyclonedds-standin.sh",
        "the CycloneDDS 0.10 stand-in robot",
    );
}

/// The C stand-in's description of the robot file at `robot` (relative to the root): its message
/// family, then per joint in policy order the motor slot, the model's joint range (rad; infinite
/// when unlimited) and the robot file's torque limit.
pub fn robot_desc(robot: &str) -> String {
    let cfg = RobotConfig::load(&root().join(robot)).expect("the robot file");
    let (unitree, slots, _) =
        UnitreeConfig::from_robot(&cfg.path, cfg.unitree.as_ref(), &cfg.joints)
            .expect("the robot file's [unitree] table");
    let model_path = cfg.model_path();
    let model = MjModel::from_xml(&model_path)
        .unwrap_or_else(|e| panic!("the model {}: {e:?}", model_path.display()));
    let limits = cfg
        .torque_limits
        .expand(cfg.joints.len(), &cfg.path, "torque_limits")
        .expect("the robot file's torque limits");
    let family = match unitree.family {
        Family::Go => "go",
        Family::Hg => "hg",
    };
    let mut desc = format!("# {robot}, for scripts/cyclonedds_standin/standin\nfamily {family}\n");
    for ((name, slot), limit) in cfg.joints.iter().zip(&slots).zip(&limits) {
        let j = model
            .name_to_id(MjtObjBase::mjOBJ_JOINT, name)
            .unwrap_or_else(|| panic!("joint {name} is not in {}", model_path.display()));
        let [lo, hi] = if model.jnt_limited()[j] {
            model.jnt_range()[j]
        } else {
            [f64::NEG_INFINITY, f64::INFINITY]
        };
        writeln!(desc, "joint {name} {slot} {lo} {hi} {limit}").unwrap();
    }
    desc
}

/// A running stand-in robot.
pub struct StandIn {
    child: Child,
    status: PathBuf,
    log: PathBuf,
}

impl StandIn {
    /// Starts `which` for the robot file `robot` (relative to the root) on domain `domain` on
    /// `lo` for `seconds`, with `extra` options; its status, log (and the C one's robot
    /// description) go to `dir`.
    pub fn start(
        which: Impl,
        robot: &str,
        domain: u16,
        seconds: f64,
        extra: &[&str],
        dir: &Path,
    ) -> Self {
        let status = dir.join("standin.json");
        let log_path = dir.join("standin.log");
        let log = std::fs::File::create(&log_path).unwrap();
        let mut cmd = match which {
            Impl::Python => {
                setup_python();
                let mut c = Command::new(root().join(".venv-unitree/bin/python"));
                c.arg(root().join("scripts/unitree_standin.py"))
                    .args(["--robot", &root().join(robot).display().to_string()]);
                c
            }
            Impl::Cyclone010 => {
                setup_cyclone();
                let desc = dir.join("robot.desc");
                std::fs::write(&desc, robot_desc(robot)).unwrap();
                let mut c = Command::new(root().join("build/cyclonedds-standin/standin"));
                c.args(["--robot-desc", &desc.display().to_string()]);
                c
            }
        };
        let child = cmd
            .args(["--domain", &domain.to_string(), "--interface", "lo"])
            .args(["--duration", &seconds.to_string()])
            .args(["--status", &status.display().to_string()])
            .args(extra)
            .stdout(log.try_clone().unwrap())
            .stderr(log)
            .spawn()
            .unwrap_or_else(|e| panic!("the {which:?} stand-in does not start: {e}"));
        Self {
            child,
            status,
            log: log_path,
        }
    }

    /// Ends it (SIGTERM: it writes its status) and returns what it saw.
    pub fn stop(mut self) -> serde_json::Value {
        // SAFETY: a signal to our own child, which has not been waited for yet.
        unsafe { libc::kill(self.child.id() as i32, libc::SIGTERM) };
        let st = self.child.wait().unwrap();
        let log = std::fs::read_to_string(&self.log).unwrap_or_default();
        assert!(st.success(), "the stand-in failed: {st}\n{log}");
        let text = std::fs::read_to_string(&self.status)
            .unwrap_or_else(|e| panic!("no stand-in status {}: {e}\n{log}", self.status.display()));
        serde_json::from_str(&text).unwrap()
    }
}

impl Drop for StandIn {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}
