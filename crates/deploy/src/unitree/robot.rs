//! `--robot unitree`: a Unitree robot over SDK2's DDS topics. Joints go to motors by the robot
//! file's `[unitree]` table (every joint one motor slot; a missing, repeated or out-of-range slot
//! is an error naming the joint). States with a wrong CRC are dropped and counted; every command
//! carries the CRC the robot checks.
use super::dds::Link;
use super::msgs::{GO_LOW_CMD, GO_LOW_STATE, HG_LOW_CMD, HG_LOW_STATE, go, hg};
use super::wire::{crc32, from_cdr, to_cdr};
use crate::error::DeployError;
use crate::robot::{MotorCommand, Robot, RobotState};
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::Path;

/// The message family a robot speaks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Family {
    /// `unitree_go`: H1-class, 20 motor slots.
    Go,
    /// `unitree_hg`: G1-class, 35 motor slots.
    Hg,
}

impl Family {
    /// Motor slots of the family's messages.
    pub fn slots(self) -> usize {
        match self {
            Family::Go => go::MOTORS,
            Family::Hg => hg::MOTORS,
        }
    }
}

/// `[unitree]` of the robot file.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct UnitreeConfig {
    pub family: Family,
    /// Motor slot of every joint, by joint name.
    pub motors: BTreeMap<String, usize>,
    /// The per-motor mode byte (go: 0x01 servo, 0x0A for H1's strong motors; hg: 1 enables).
    #[serde(default = "one")]
    pub motor_mode: u8,
    /// Joints whose motor takes another mode byte.
    #[serde(default)]
    pub motor_modes: BTreeMap<String, u8>,
    /// hg only: 0 = pitch/roll ankle and waist control, 1 = the motors' A/B.
    #[serde(default)]
    pub mode_pr: u8,
}

fn one() -> u8 {
    1
}

impl UnitreeConfig {
    /// Reads `[unitree]` of the robot file at `path` (the joints in policy order).
    pub fn from_robot(
        path: &Path,
        table: Option<&toml::Table>,
        joints: &[String],
    ) -> Result<(Self, Vec<usize>, Vec<u8>), DeployError> {
        let bad = |message: String| DeployError::Config {
            path: path.to_path_buf(),
            message: format!("[unitree]: {message}"),
        };
        let t = table.ok_or_else(|| {
            bad("missing: the robot file must map its joints to the robot's motors".into())
        })?;
        let cfg: Self = toml::Value::Table(t.clone())
            .try_into()
            .map_err(|e: toml::de::Error| bad(e.message().to_string()))?;
        for name in cfg.motors.keys().chain(cfg.motor_modes.keys()) {
            if !joints.contains(name) {
                return Err(bad(format!(
                    "`{name}` is not one of the robot's joints ({})",
                    joints.join(", ")
                )));
            }
        }
        let mut slots = Vec::new();
        let mut owner: BTreeMap<usize, &str> = BTreeMap::new();
        for j in joints {
            let Some(&s) = cfg.motors.get(j) else {
                return Err(bad(format!("`motors` gives no motor for joint `{j}`")));
            };
            if s >= cfg.family.slots() {
                return Err(bad(format!(
                    "joint `{j}`: motor {s} is past the {} slots of {:?} messages",
                    cfg.family.slots(),
                    cfg.family
                )));
            }
            if let Some(other) = owner.insert(s, j) {
                return Err(bad(format!(
                    "joints `{other}` and `{j}` both name motor {s}"
                )));
            }
            slots.push(s);
        }
        let modes = joints
            .iter()
            .map(|j| cfg.motor_modes.get(j).copied().unwrap_or(cfg.motor_mode))
            .collect();
        Ok((cfg, slots, modes))
    }
}

/// A Unitree robot on DDS.
pub struct UnitreeRobot {
    link: Link,
    family: Family,
    slots: Vec<usize>,
    modes: Vec<u8>,
    mode_pr: u8,
    /// hg: the robot's variant, copied from its first state into every command.
    mode_machine: u8,
    /// Whether the IMU's accelerometer feeds the estimator (`[twin] accelerometer`).
    use_acc: bool,
    last: Option<RobotState>,
    /// States dropped for a wrong CRC or a short payload.
    pub rejected: u64,
    interface: String,
    /// The first time the robot's tick went back (from, to): a stream that is not one robot's.
    tick_back: Option<(u32, u32)>,
}

impl UnitreeRobot {
    /// Joins DDS domain `domain` on `interface`, for the joints and motors of `cfg`.
    pub fn open(
        cfg: &UnitreeConfig,
        slots: Vec<usize>,
        modes: Vec<u8>,
        domain: u16,
        interface: &str,
        use_acc: bool,
    ) -> Result<Self, DeployError> {
        let (state, cmd) = match cfg.family {
            Family::Go => (GO_LOW_STATE, GO_LOW_CMD),
            Family::Hg => (HG_LOW_STATE, HG_LOW_CMD),
        };
        Ok(Self {
            link: Link::open(domain, interface, state, cmd)?,
            family: cfg.family,
            slots,
            modes,
            mode_pr: cfg.mode_pr,
            mode_machine: 0,
            use_acc,
            last: None,
            rejected: 0,
            interface: interface.to_string(),
            tick_back: None,
        })
    }

    /// The state of one message: its tick, the IMU's quaternion, gyroscope and accelerometer,
    /// and (q, dq, tau_est) of motor slot `s`.
    fn state(
        &self,
        tick: u32,
        imu: ([f32; 4], [f32; 3], [f32; 3]),
        motor: impl Fn(usize) -> (f32, f32, f32),
    ) -> RobotState {
        let f = |x: f32| f64::from(x);
        let per = |k: fn((f32, f32, f32)) -> f32| -> Vec<f64> {
            self.slots.iter().map(|&s| f(k(motor(s)))).collect()
        };
        RobotState {
            sequence: u64::from(tick),
            quat: imu.0.map(f),
            gyro: imu.1.map(f),
            acc: self.use_acc.then(|| imu.2.map(f)),
            joint_pos: per(|m| m.0),
            joint_vel: per(|m| m.1),
            joint_torque: per(|m| m.2),
            foot_contacts: None,
        }
    }

    fn decode(&mut self, payload: &[u8]) -> Option<RobotState> {
        match self.family {
            Family::Go => {
                let m: go::LowState = from_cdr(payload, "unitree_go LowState_").ok()?;
                if crc32(&m) != m.crc {
                    return None;
                }
                let i = &m.imu_state;
                let imu = (i.quaternion, i.gyroscope, i.accelerometer);
                let ms = &m.motor_state;
                Some(self.state(m.tick, imu, |s| (ms[s].q, ms[s].dq, ms[s].tau_est)))
            }
            Family::Hg => {
                let m: hg::LowState = from_cdr(payload, "unitree_hg LowState_").ok()?;
                if crc32(&m) != m.crc {
                    return None;
                }
                self.mode_machine = m.mode_machine;
                let i = &m.imu_state;
                let imu = (i.quaternion, i.gyroscope, i.accelerometer);
                let ms = &m.motor_state;
                Some(self.state(m.tick, imu, |s| (ms[s].q, ms[s].dq, ms[s].tau_est)))
            }
        }
    }
}

impl Robot for UnitreeRobot {
    fn name(&self) -> String {
        format!("unitree ({:?}) on {}", self.family, self.interface)
    }

    fn latest(&mut self) -> Result<Option<RobotState>, DeployError> {
        if let Some(p) = self.link.newest() {
            match self.decode(&p) {
                Some(s) => {
                    if let Some(last) = &self.last
                        && s.sequence < last.sequence
                        && self.tick_back.is_none()
                    {
                        self.tick_back = Some((last.sequence as u32, s.sequence as u32));
                    }
                    self.last = Some(s);
                }
                None => self.rejected += 1,
            }
        }
        Ok(self.last.clone())
    }

    /// A second writer of `rt/lowstate` (another robot on the domain) is discovered within it.
    fn source_settle(&self) -> std::time::Duration {
        std::time::Duration::from_millis(300)
    }

    fn one_source(&self) -> Result<(), String> {
        let writers = self.link.writers();
        if writers.len() > 1 {
            let names: Vec<String> = writers.iter().map(super::dds::guid_hex).collect();
            return Err(format!(
                "{} writers of rt/lowstate on this DDS domain ({}): more than one robot (or a second state publisher) answers here, and their states would mix",
                writers.len(),
                names.join(", ")
            ));
        }
        if let Some((from, to)) = self.tick_back {
            return Err(format!(
                "the robot's tick went back from {from} to {to}: the states are not one robot's stream"
            ));
        }
        Ok(())
    }

    fn send(&mut self, cmd: &MotorCommand) -> Result<(), DeployError> {
        let c = |x: f64| x as f32;
        let payload = match self.family {
            Family::Go => {
                let mut m = go::LowCmd {
                    head: [0xFE, 0xEF],
                    level_flag: 0xFF,
                    ..Default::default()
                };
                for (i, &s) in self.slots.iter().enumerate() {
                    m.motor_cmd[s] = go::MotorCmd {
                        mode: self.modes[i],
                        q: c(cmd.q[i]),
                        dq: c(cmd.dq[i]),
                        tau: c(cmd.tau[i]),
                        kp: c(cmd.kp[i]),
                        kd: c(cmd.kd[i]),
                        reserve: [0; 3],
                    };
                }
                m.crc = crc32(&m);
                to_cdr(&m)
            }
            Family::Hg => {
                let mut m = hg::LowCmd {
                    mode_pr: self.mode_pr,
                    mode_machine: self.mode_machine,
                    ..Default::default()
                };
                for (i, &s) in self.slots.iter().enumerate() {
                    m.motor_cmd[s] = hg::MotorCmd {
                        mode: self.modes[i],
                        q: c(cmd.q[i]),
                        dq: c(cmd.dq[i]),
                        tau: c(cmd.tau[i]),
                        kp: c(cmd.kp[i]),
                        kd: c(cmd.kd[i]),
                        reserve: 0,
                    };
                }
                m.crc = crc32(&m);
                to_cdr(&m)
            }
        };
        self.link
            .send(payload)
            .map_err(|message| DeployError::Robot {
                robot: self.name(),
                message,
            })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn read(t: &str) -> Result<(UnitreeConfig, Vec<usize>, Vec<u8>), DeployError> {
        let table: toml::Table = toml::from_str(t).unwrap();
        let joints = ["a".to_string(), "b".to_string()];
        UnitreeConfig::from_robot(Path::new("robot.toml"), Some(&table), &joints)
    }

    fn error(t: &str) -> String {
        read(t).unwrap_err().to_string()
    }

    #[test]
    fn the_motor_table_names_the_joint_at_fault() {
        let (cfg, slots, modes) =
            read("family = \"go\"\nmotors = { a = 3, b = 7 }\nmotor_modes = { b = 10 }").unwrap();
        assert_eq!(
            (cfg.family, slots, modes),
            (Family::Go, vec![3, 7], vec![1, 10])
        );
        assert!(error("family = \"go\"\nmotors = { a = 3 }").contains("no motor for joint `b`"));
        let e = error("family = \"go\"\nmotors = { a = 3, b = 3 }");
        assert!(e.contains("`a` and `b` both name motor 3"), "{e}");
        let e = error("family = \"go\"\nmotors = { a = 3, b = 20 }");
        assert!(
            e.contains("joint `b`: motor 20 is past the 20 slots"),
            "{e}"
        );
        assert!(
            read("family = \"hg\"\nmotors = { a = 3, b = 20 }").is_ok(),
            "hg has 35"
        );
        let e = error("family = \"go\"\nmotors = { a = 1, b = 2, c = 3 }");
        assert!(e.contains("`c` is not one of the robot's joints"), "{e}");
        let e = error("family = \"spot\"\nmotors = { a = 1, b = 2 }");
        assert!(e.contains("robot.toml") && e.contains("[unitree]"), "{e}");
        let e = UnitreeConfig::from_robot(Path::new("robot.toml"), None, &["a".into()])
            .unwrap_err()
            .to_string();
        assert!(e.contains("[unitree]: missing"), "{e}");
    }
}
