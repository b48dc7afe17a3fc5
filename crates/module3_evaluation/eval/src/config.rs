//! The task file's evaluation sections: `[twin]` (how the deployment world differs from training)
//! and `[safety]` (SA's thresholds). `[mapping]` lives in `mapping.rs`. Unknown keys are errors
//! that name the task file and the key.
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// A section of the task file that cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The TOML does not fit the section's form (unknown key, wrong type).
    #[error("{path}: [{section}]: {message}")]
    Invalid {
        /// The task file.
        path: PathBuf,
        /// The section.
        section: &'static str,
        /// What is wrong.
        message: String,
    },
}

/// Parses an optional raw section into `T` (absent: `T::default()`).
pub(crate) fn section<T: serde::de::DeserializeOwned + Default>(
    path: &Path,
    name: &'static str,
    table: Option<&toml::Table>,
) -> Result<T, ConfigError> {
    anybipe_sim::config::parse_section(table).map_err(|message| ConfigError::Invalid {
        path: path.to_path_buf(),
        section: name,
        message,
    })
}

fn invalid(path: &Path, section: &'static str, message: impl Into<String>) -> ConfigError {
    ConfigError::Invalid {
        path: path.to_path_buf(),
        section,
        message: message.into(),
    }
}

/// MuJoCo's constraint solvers.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Solver {
    Pgs,
    Cg,
    Newton,
}

/// The order of the joint vectors the deployment's hardware uses (the log's order).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(untagged)]
pub enum JointOrder {
    /// `"alphabetical"` (default: differs from the policy order, so the remap is always exercised)
    /// or `"policy"`.
    Named(String),
    /// An explicit list of every actuated joint.
    List(Vec<String>),
}

/// One segment of the command schedule.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Segment {
    /// Duration (s).
    pub duration_s: f64,
    /// Forward (m/s), lateral (m/s), yaw rate (rad/s).
    pub command: [f64; 3],
}

/// `[twin]`: the sim-to-sim world, each difference to training a setting.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TwinConfig {
    /// Physics step (s): 0.001 (1 kHz) or 0.002 (500 Hz) as deployments run; the PD loop runs at it.
    pub sim_dt: f64,
    /// Physics steps per policy step (0: the training policy period at `sim_dt`).
    pub decimation: usize,
    /// Factors on the model's joint armature, damping and friction loss.
    pub armature_scale: f64,
    pub damping_scale: f64,
    pub frictionloss_scale: f64,
    /// Torque-speed curve: full torque up to `torque_speed_knee` x the velocity limit, then falling
    /// linearly to zero at the limit.
    pub torque_speed_curve: bool,
    pub torque_speed_knee: f64,
    /// Time from a policy output to the motors (s), applied at physics resolution.
    pub latency_s: f64,
    /// Gaussian sensor noise (standard deviations): IMU tilt (rad), gyro (rad/s), encoder
    /// position (rad) and velocity (rad/s); encoder resolution (counts per turn, 0: exact).
    pub imu_tilt_noise: f64,
    pub gyro_noise: f64,
    pub encoder_noise: f64,
    pub encoder_vel_noise: f64,
    pub encoder_counts: u32,
    /// An accelerometer in the IMU (the estimator fuses it) and its noise (m/s^2, std).
    pub accelerometer: bool,
    pub acc_noise: f64,
    /// Foot contact sensors on the platform (the log then carries `foot_contacts`).
    pub foot_contact_sensors: bool,
    /// Solver and contact softness (MuJoCo solref time constant and damping ratio on every geom).
    pub solver: Solver,
    pub contact_timeconst: f64,
    pub contact_dampratio: f64,
    /// Ground friction.
    pub friction: f64,
    /// Low-pass factor of the base-velocity estimator (0..1, weight of the newest odometry).
    pub estimator_alpha: f64,
    /// Lateral feet distance the robot should keep (m): the target of Table 2's feet-distance row.
    pub feet_distance_target: f64,
    /// Hardware joint order of the log.
    pub joint_order: JointOrder,
    /// The command schedule (default: the paper's 30 s of tracking, then 10 s of standing still).
    pub schedule: Vec<Segment>,
    /// Terrain scenarios: `flat` and any tile type of a grid task (`rough`, `stairs_up`, ...);
    /// `all` = flat plus every type the task's grid has.
    pub terrains: Vec<String>,
    /// Level of the grid tiles used for terrain scenarios (0 = easiest).
    pub level: usize,
    /// Seed of the twin's noise.
    pub seed: u64,
}

impl Default for TwinConfig {
    fn default() -> Self {
        Self {
            sim_dt: 0.001,
            decimation: 0,
            armature_scale: 1.2,
            damping_scale: 1.5,
            frictionloss_scale: 1.5,
            torque_speed_curve: true,
            torque_speed_knee: 0.6,
            latency_s: 0.005,
            imu_tilt_noise: 0.005,
            gyro_noise: 0.02,
            encoder_noise: 0.001,
            encoder_vel_noise: 0.02,
            encoder_counts: 16384,
            accelerometer: true,
            acc_noise: 0.05,
            foot_contact_sensors: false,
            solver: Solver::Pgs,
            contact_timeconst: 0.03,
            contact_dampratio: 1.0,
            friction: 0.8,
            estimator_alpha: 0.2,
            feet_distance_target: 0.1,
            joint_order: JointOrder::Named("alphabetical".into()),
            schedule: Vec::new(),
            terrains: vec!["flat".into()],
            level: 2,
            seed: 7,
        }
    }
}

impl TwinConfig {
    /// Reads and checks `[twin]` of the task file at `path`.
    pub fn from_task(path: &Path, table: Option<&toml::Table>) -> Result<Self, ConfigError> {
        let cfg: Self = section(path, "twin", table)?;
        let bad = |m: &str| Err(invalid(path, "twin", m));
        if !(cfg.sim_dt > 0.0 && cfg.sim_dt <= 0.005) {
            return bad(
                "`sim_dt` must be in (0, 0.005] s (deployments run their PD loop at 500 Hz to 1 kHz)",
            );
        }
        for (k, v) in [
            ("armature_scale", cfg.armature_scale),
            ("damping_scale", cfg.damping_scale),
            ("frictionloss_scale", cfg.frictionloss_scale),
            ("contact_timeconst", cfg.contact_timeconst),
            ("contact_dampratio", cfg.contact_dampratio),
        ] {
            if !(v > 0.0 && v.is_finite()) {
                return bad(&format!("`{k}` must be positive"));
            }
        }
        if !(0.0..1.0).contains(&cfg.torque_speed_knee) {
            return bad("`torque_speed_knee` must be in [0, 1)");
        }
        if !(cfg.latency_s >= 0.0 && cfg.latency_s < 0.2) {
            return bad("`latency_s` must be in [0, 0.2) s");
        }
        if !(cfg.estimator_alpha > 0.0 && cfg.estimator_alpha <= 1.0) {
            return bad("`estimator_alpha` must be in (0, 1]");
        }
        if cfg.friction <= 0.0 {
            return bad("`friction` must be positive");
        }
        for (i, s) in cfg.schedule.iter().enumerate() {
            if !(s.duration_s > 0.0) {
                return bad(&format!("`schedule[{i}].duration_s` must be positive"));
            }
        }
        if let JointOrder::Named(n) = &cfg.joint_order
            && n != "alphabetical"
            && n != "policy"
        {
            return bad(&format!(
                "`joint_order = \"{n}\"`: give \"alphabetical\", \"policy\" or a list of joint names"
            ));
        }
        Ok(cfg)
    }

    /// The schedule, or the default: 30 s of tracking `track`, then 10 s of standing still.
    pub fn schedule_or(&self, track: [f64; 3]) -> Vec<Segment> {
        if !self.schedule.is_empty() {
            return self.schedule.clone();
        }
        vec![
            Segment {
                duration_s: 30.0,
                command: track,
            },
            Segment {
                duration_s: 10.0,
                command: [0.0; 3],
            },
        ]
    }
}

/// `[safety]`: thresholds of SA. Base checks fail the policy (red); warnings make it yellow.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SafetyConfig {
    /// Tolerance past a joint's position limit before a step counts as a violation (rad).
    pub dof_limit_margin: f64,
    /// A step violates the torque limit when |tau| reaches this share of the limit (saturation).
    pub torque_limit_share: f64,
    /// Share of steps a joint may be saturated before the torque check fails.
    pub torque_saturation_allowed: f64,
    /// Self-collision steps allowed.
    pub self_collision_allowed: u32,
    /// Feet contact force above this many times the robot's weight is high.
    pub max_feet_force_body_weights: f64,
    /// RMS speed of the joint targets (action change x action scale / control period, rad/s)
    /// above this is a high action rate: targets moving faster than motors follow.
    pub max_action_rate: f64,
    /// Sum of |tau| over joints above this share of the sum of the limits is a high total torque.
    pub max_total_torque_share: f64,
    /// Tilt: |projected gravity xy| above this is a large gravity deviation.
    pub max_gravity_xy: f64,
    /// Share of steps a warning check may exceed its threshold before it warns.
    pub warning_allowed: f64,
    /// Per-warning shares that replace `warning_allowed` for the named check, e.g.
    /// `allowed = { action_rate = 0.5 }`: warn when the median joint-target speed is too high
    /// rather than when 2 % of steps are. Keys: [`WARNING_CHECKS`].
    pub allowed: BTreeMap<String, f64>,
}

/// The warning-level checks of SA, by the names their results carry.
pub const WARNING_CHECKS: [&str; 4] = [
    "feet_contact_forces",
    "action_rate",
    "total_torque",
    "gravity_deviation",
];

impl Default for SafetyConfig {
    fn default() -> Self {
        Self {
            dof_limit_margin: 0.05,
            torque_limit_share: 0.99,
            torque_saturation_allowed: 0.02,
            self_collision_allowed: 0,
            max_feet_force_body_weights: 3.0,
            max_action_rate: 10.0,
            max_total_torque_share: 0.4,
            max_gravity_xy: 0.25,
            warning_allowed: 0.02,
            allowed: BTreeMap::new(),
        }
    }
}

impl SafetyConfig {
    /// Reads and checks `[safety]` of the task file at `path`.
    pub fn from_task(path: &Path, table: Option<&toml::Table>) -> Result<Self, ConfigError> {
        let cfg: Self = section(path, "safety", table)?;
        for (k, v) in [
            ("dof_limit_margin", cfg.dof_limit_margin),
            ("torque_saturation_allowed", cfg.torque_saturation_allowed),
            ("warning_allowed", cfg.warning_allowed),
        ] {
            if !(v >= 0.0 && v.is_finite()) {
                return Err(invalid(path, "safety", format!("`{k}` must be >= 0")));
            }
        }
        for (k, v) in [
            ("torque_limit_share", cfg.torque_limit_share),
            (
                "max_feet_force_body_weights",
                cfg.max_feet_force_body_weights,
            ),
            ("max_action_rate", cfg.max_action_rate),
            ("max_total_torque_share", cfg.max_total_torque_share),
            ("max_gravity_xy", cfg.max_gravity_xy),
        ] {
            if !(v > 0.0 && v.is_finite()) {
                return Err(invalid(path, "safety", format!("`{k}` must be positive")));
            }
        }
        for (k, &v) in &cfg.allowed {
            if !WARNING_CHECKS.contains(&k.as_str()) {
                return Err(invalid(
                    path,
                    "safety",
                    format!(
                        "`allowed.{k}` names no warning check (known: {})",
                        WARNING_CHECKS.join(", ")
                    ),
                ));
            }
            if !(0.0..=1.0).contains(&v) {
                return Err(invalid(
                    path,
                    "safety",
                    format!("`allowed.{k}` must be a share of steps in [0, 1], not {v}"),
                ));
            }
        }
        Ok(cfg)
    }

    /// The share of steps the warning check `name` may exceed its threshold.
    pub fn allowed_for(&self, name: &str) -> f64 {
        self.allowed
            .get(name)
            .copied()
            .unwrap_or(self.warning_allowed)
    }
}
