//! The mapping table (`[mapping]` of the task file): for every state-catalog field, where the
//! deployment world gets it. A field the table marks `unavailable` is never counted as zero: a
//! term that reads it is reported as not measurable there.
//!
//! ```toml
//! [mapping]
//! feet_contact = "sensor"          # the robot has foot contact switches
//! feet_contact_forces = "sensor"   # ... and force sensors (the log carries foot_forces)
//! base_lin_vel = "unavailable"     # no velocity estimator on board
//! ```
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Where a field comes from in the deployment world.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Source {
    /// Measured on the robot and recorded in the log (IMU, encoders, torques, the command, the
    /// policy's action, the log's clock, contact or force sensors).
    Sensor,
    /// Computed by an estimator from logged sensors (leg-odometry velocity, finite differences,
    /// contact timing).
    Estimator,
    /// Forward kinematics of the encoders and the IMU orientation (feet positions, heights).
    Kinematics,
    /// A constant of the robot or task file (limits, default pose, dt).
    Config,
    /// Not known in the deployment world.
    Unavailable,
}

impl Source {
    /// The word used in the task file.
    pub fn name(self) -> &'static str {
        match self {
            Source::Sensor => "sensor",
            Source::Estimator => "estimator",
            Source::Kinematics => "kinematics",
            Source::Config => "config",
            Source::Unavailable => "unavailable",
        }
    }

    fn parse(s: &str) -> Option<Self> {
        [
            Source::Sensor,
            Source::Estimator,
            Source::Kinematics,
            Source::Config,
            Source::Unavailable,
        ]
        .into_iter()
        .find(|x| x.name() == s)
    }
}

use Source::*;

/// Every state-catalog field with the sources it can have; the first is the default (a robot with
/// IMU, joint encoders and torque readings, no foot sensors).
pub const FIELDS: &[(&str, &[Source])] = &[
    ("dt", &[Config]),
    ("episode_time", &[Sensor]),
    ("max_episode_time", &[Config]),
    ("episode_step", &[Sensor]),
    ("base_pos", &[Estimator, Unavailable]),
    ("base_quat", &[Sensor]),
    ("base_euler", &[Sensor]),
    ("base_lin_vel", &[Estimator, Unavailable]),
    ("base_ang_vel", &[Sensor]),
    ("last_base_lin_vel", &[Estimator, Unavailable]),
    ("projected_gravity", &[Sensor]),
    ("base_height", &[Kinematics, Unavailable]),
    ("base_height_target", &[Config]),
    ("dof_pos", &[Sensor]),
    ("default_dof_pos", &[Config]),
    ("dof_vel", &[Sensor]),
    ("last_dof_vel", &[Sensor]),
    ("dof_acc", &[Estimator, Unavailable]),
    ("torques", &[Sensor, Unavailable]),
    ("dof_pos_limits_lower", &[Config]),
    ("dof_pos_limits_upper", &[Config]),
    ("dof_vel_limits", &[Config]),
    ("torque_limits", &[Config]),
    ("actions", &[Sensor]),
    ("last_actions", &[Sensor]),
    ("last_last_actions", &[Sensor]),
    ("commands", &[Sensor]),
    ("feet_pos", &[Kinematics, Unavailable]),
    ("feet_vel", &[Kinematics, Unavailable]),
    ("feet_height", &[Kinematics, Unavailable]),
    ("feet_contact", &[Estimator, Sensor, Unavailable]),
    ("feet_first_contact", &[Estimator, Unavailable]),
    ("feet_contact_forces", &[Unavailable, Sensor]),
    ("feet_air_time", &[Estimator, Unavailable]),
    ("feet_last_air_time", &[Estimator, Unavailable]),
    ("feet_last_swing_height", &[Estimator, Unavailable]),
    ("feet_contact_time", &[Estimator, Unavailable]),
    ("body_contact", &[Unavailable]),
    ("body_contact_forces", &[Unavailable]),
    ("gait_phase", &[Config]),
    ("gait_period", &[Config]),
    ("terrain_level", &[Unavailable, Config]),
    ("total_mass", &[Config]),
];

/// Contact timing is derived from `feet_contact`: it cannot exist without it.
const FROM_CONTACT: [&str; 5] = [
    "feet_first_contact",
    "feet_air_time",
    "feet_last_air_time",
    "feet_last_swing_height",
    "feet_contact_time",
];

/// A `[mapping]` entry that cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum MappingError {
    /// The key is not a state-catalog field.
    #[error("{path}: `mapping.{field}` is not a state-catalog field{hint}")]
    UnknownField {
        /// The task file.
        path: PathBuf,
        /// The key at fault.
        field: String,
        /// Close names, if any.
        hint: String,
    },
    /// The value is not a source, or not one this field can have.
    #[error("{path}: `mapping.{field} = {value:?}`: {field} can come from {allowed}")]
    BadSource {
        /// The task file.
        path: PathBuf,
        /// The field.
        field: String,
        /// The value given.
        value: String,
        /// The sources it may have.
        allowed: String,
    },
    /// Two entries contradict each other.
    #[error("{path}: `mapping.{field}`: {message}")]
    Inconsistent {
        /// The task file.
        path: PathBuf,
        /// The field.
        field: String,
        /// What contradicts.
        message: String,
    },
}

/// The resolved mapping table: a source for every field.
#[derive(Debug, Clone, PartialEq)]
pub struct Mapping {
    sources: BTreeMap<&'static str, Source>,
}

impl Default for Mapping {
    fn default() -> Self {
        Self {
            sources: FIELDS.iter().map(|(f, s)| (*f, s[0])).collect(),
        }
    }
}

impl Mapping {
    /// Reads `[mapping]` of the task file at `path` over the defaults.
    pub fn from_task(path: &Path, table: Option<&toml::Table>) -> Result<Self, MappingError> {
        let mut m = Self::default();
        let Some(table) = table else {
            return Ok(m);
        };
        for (key, value) in table {
            let Some((field, allowed)) = FIELDS.iter().find(|(f, _)| f == key) else {
                let close: Vec<&str> = FIELDS
                    .iter()
                    .map(|(f, _)| *f)
                    .filter(|f| {
                        f.contains(key.as_str())
                            || key.contains(f)
                            || f.split('_').next() == key.split('_').next()
                    })
                    .take(6)
                    .collect();
                return Err(MappingError::UnknownField {
                    path: path.to_path_buf(),
                    field: key.clone(),
                    hint: if close.is_empty() {
                        " (see docs/state_catalog.md)".into()
                    } else {
                        format!(" (did you mean: {})", close.join(", "))
                    },
                });
            };
            let allowed_text = allowed
                .iter()
                .map(|s| format!("\"{}\"", s.name()))
                .collect::<Vec<_>>()
                .join(" or ");
            let bad = |v: String| MappingError::BadSource {
                path: path.to_path_buf(),
                field: key.clone(),
                value: v,
                allowed: allowed_text.clone(),
            };
            let text = value.as_str().ok_or_else(|| bad(value.to_string()))?;
            let source = Source::parse(text)
                .filter(|s| allowed.contains(s))
                .ok_or_else(|| bad(text.to_string()))?;
            m.sources.insert(field, source);
        }
        if m.source("feet_contact") == Unavailable {
            for f in FROM_CONTACT {
                if m.source(f) != Unavailable {
                    return Err(MappingError::Inconsistent {
                        path: path.to_path_buf(),
                        field: f.to_string(),
                        message: "is derived from feet_contact, which is unavailable; mark it unavailable too".into(),
                    });
                }
            }
        }
        Ok(m)
    }

    /// The source of a field (`Unavailable` for a name that is not a field).
    pub fn source(&self, field: &str) -> Source {
        self.sources.get(field).copied().unwrap_or(Unavailable)
    }

    /// Whether a field can be used in the deployment world.
    pub fn available(&self, field: &str) -> bool {
        self.source(field) != Unavailable
    }

    /// Every field with its source, in catalog order.
    pub fn table(&self) -> Vec<(&'static str, Source)> {
        FIELDS.iter().map(|(f, _)| (*f, self.source(f))).collect()
    }
}
