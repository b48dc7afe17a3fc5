//! The robot file: which model, which joints in which order, and how they are driven.
use crate::error::{Result, SimError};
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// A value given once for all joints or once per joint.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(untagged)]
pub enum PerJoint {
    /// The same value for every joint.
    All(f64),
    /// One value per joint, in policy order.
    Each(Vec<f64>),
}

impl PerJoint {
    /// Expands to one value per joint, or fails naming `key` in `path`.
    pub fn expand(&self, n: usize, path: &Path, key: &str) -> Result<Vec<f64>> {
        match self {
            PerJoint::All(v) => Ok(vec![*v; n]),
            PerJoint::Each(v) if v.len() == n => Ok(v.clone()),
            PerJoint::Each(v) => Err(SimError::WrongLength {
                path: path.into(),
                key: key.into(),
                got: v.len(),
                expected: n,
            }),
        }
    }
}

/// The kind of foot a robot stands on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FootShape {
    /// One small contact per foot (a sphere): the robot cannot stand still.
    Point,
    /// A sole (box, mesh, several geoms): the robot can stand.
    Flat,
}

impl FootShape {
    /// The word the robot file uses.
    pub fn key(self) -> &'static str {
        match self {
            FootShape::Point => "point",
            FootShape::Flat => "flat",
        }
    }
}

/// The robot file as written (`robots/<name>/robot.toml`).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotConfig {
    /// Short name, e.g. `pointfoot`.
    pub name: String,
    /// One or two sentences describing the robot for prompts and reports.
    #[serde(default)]
    pub description: String,
    /// MJCF (`.xml`) or URDF (`.urdf`) file, relative to the robot file.
    pub model: PathBuf,
    /// The floating base body.
    pub base_body: String,
    /// Base height when standing at the default pose on flat ground (m).
    pub nominal_base_height: f64,
    /// Actuated joints in policy order.
    pub joints: Vec<String>,
    /// Default joint positions (rad): the standing pose and the centre of the action.
    pub default_pose: PerJoint,
    /// Proportional gains (N m / rad).
    pub kp: PerJoint,
    /// Derivative gains (N m s / rad).
    pub kd: PerJoint,
    /// Torque limits (N m), symmetric.
    pub torque_limits: PerJoint,
    /// Velocity limits (rad/s), symmetric.
    pub velocity_limits: PerJoint,
    /// Default action scale: target = default + action_scale * action.
    #[serde(default = "default_action_scale")]
    pub action_scale: f64,
    /// Feet bodies.
    pub feet: Vec<String>,
    /// Bodies whose contact ends an episode.
    #[serde(default)]
    pub terminate_contacts: Vec<String>,
    /// Non-foot bodies whose contacts a reward may penalise.
    #[serde(default)]
    pub penalize_contacts: Vec<String>,
    /// Joints of the model held at their `qpos0`: welded, i.e. deleted from the task model with
    /// their motors, joint sensors and keyframe entries (`model::Locks`).
    #[serde(default)]
    pub locked_joints: Vec<String>,
    /// Point or flat feet: picks the generic reference reward's variant; when absent, the feet's
    /// collision geoms decide (`anybipe_onboard::foot_shape_of`).
    #[serde(default)]
    pub foot_shape: Option<FootShape>,
    /// A keyframe of the model whose values the joints this file neither drives nor locks
    /// (passive springs, the joints of closed loops) start at in every reset; absent: `qpos0`.
    /// A model whose loops close only at its keyframe (Menagerie's Cassie) needs it to stand.
    #[serde(default)]
    pub passive_keyframe: Option<String>,
    /// Where this robot file was read from (set by [`RobotConfig::load`]).
    /// How a Unitree robot's motors carry these joints (`anybipe deploy --robot unitree`),
    /// owned and checked by the deployment runtime (`anybipe-deploy`).
    #[serde(default)]
    pub unitree: Option<toml::Table>,
    #[serde(skip)]
    pub path: PathBuf,
}

fn default_action_scale() -> f64 {
    0.5
}

impl RobotConfig {
    /// Reads and checks a robot file. Names are checked against the model later, when it is built.
    pub fn load(path: &Path) -> Result<Self> {
        let mut cfg: RobotConfig = super::read_toml(path)?;
        cfg.path = path.to_path_buf();
        cfg.check()?;
        Ok(cfg)
    }

    /// The model file, resolved against the robot file's folder.
    pub fn model_path(&self) -> PathBuf {
        self.path
            .parent()
            .unwrap_or(Path::new("."))
            .join(&self.model)
    }

    /// The model's folder: everything MuJoCo opens to build it (the MJCF or URDF, its includes,
    /// meshes and textures) lies beneath it in the shipped and Menagerie layouts.
    pub fn model_dir(&self) -> PathBuf {
        let model = self.model_path();
        model
            .parent()
            .map(Path::to_path_buf)
            .unwrap_or_else(|| PathBuf::from("."))
    }

    fn check(&self) -> Result<()> {
        let p = &self.path;
        if self.joints.is_empty() {
            return Err(SimError::invalid(
                p,
                "joints",
                "at least one actuated joint is needed",
            ));
        }
        if self.feet.is_empty() {
            return Err(SimError::invalid(
                p,
                "feet",
                "at least one foot body is needed",
            ));
        }
        if !(self.nominal_base_height > 0.0) {
            return Err(SimError::invalid(
                p,
                "nominal_base_height",
                "must be a positive height in metres",
            ));
        }
        let mut seen = std::collections::HashSet::new();
        for j in &self.joints {
            if !seen.insert(j) {
                return Err(SimError::invalid(
                    p,
                    "joints",
                    format!("joint `{j}` is listed twice"),
                ));
            }
        }
        for (key, v) in [
            ("kp", &self.kp),
            ("kd", &self.kd),
            ("torque_limits", &self.torque_limits),
            ("velocity_limits", &self.velocity_limits),
        ] {
            let values = v.expand(self.joints.len(), p, key)?;
            if let Some(bad) = values.iter().find(|x| !(**x >= 0.0) || !x.is_finite()) {
                return Err(SimError::invalid(
                    p,
                    key,
                    format!("{bad} is not a finite non-negative number"),
                ));
            }
        }
        self.default_pose
            .expand(self.joints.len(), p, "default_pose")?;
        if self.locked_joints.iter().any(|j| self.joints.contains(j)) {
            return Err(SimError::invalid(
                p,
                "locked_joints",
                "a joint cannot be both actuated and locked",
            ));
        }
        Ok(())
    }
}
