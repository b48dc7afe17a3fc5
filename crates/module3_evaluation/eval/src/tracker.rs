//! The state tracker's log: one `meta` message (robot, joint and foot names, rates, schema
//! version), one `state` message per control step (time, IMU, joint positions, velocities and
//! torques, command, action, foot contacts where the platform has them) and `events` (start, fall,
//! operator stop, end). MCAP with JSON messages and JSON-schema channels: Foxglove opens it, and a
//! robot integrator can write it from any language (`docs/state-tracker-log.md`). A simulator adds
//! an optional `sim` channel of what only it can know (true base velocity, contact forces,
//! self-collisions); the evaluation never needs it, the safety check uses it where present.
use mcap::records::MessageHeader;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

/// Version of the message shapes below; a log of another version is refused by name.
pub const SCHEMA_VERSION: u32 = 1;
/// Topic of the one meta message.
pub const META_TOPIC: &str = "/anybipe/meta";
/// Topic of the per-step states.
pub const STATE_TOPIC: &str = "/anybipe/state";
/// Topic of the events.
pub const EVENT_TOPIC: &str = "/anybipe/events";
/// Topic of the simulator-only truth (optional).
pub const SIM_TOPIC: &str = "/anybipe/sim";

/// What the log is about.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Meta {
    /// Shape version of the messages ([`SCHEMA_VERSION`]).
    pub schema_version: u32,
    /// Robot name (as in its robot file).
    pub robot: String,
    /// Where the log comes from: `twin`, `reality`, ...
    pub source: String,
    /// Joint names in the order of every joint vector of the states.
    pub joint_names: Vec<String>,
    /// Foot names in the order of `foot_contacts`.
    pub feet: Vec<String>,
    /// Control period (s).
    pub control_dt: f64,
    /// A deployment's policy and the verdict it ran under (`anybipe deploy` writes it).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub policy: Option<PolicyRecord>,
}

/// The policy a deployment ran, by hash, and what SA had said of it: the log keeps what was
/// approved next to what happened.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PolicyRecord {
    /// The ONNX file as given, and its SHA-256.
    pub file: PathBuf,
    pub sha256: String,
    /// The evaluation the verdict came from, and SA's light in it (both absent when none was
    /// found).
    #[serde(default)]
    pub evaluation: Option<PathBuf>,
    #[serde(default)]
    pub light: Option<anybipe_runfiles::evaluation::Light>,
    /// Why the policy was not approved, when `--unapproved` ran it anyway.
    #[serde(default)]
    pub unapproved: Option<String>,
}

/// IMU readings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Imu {
    /// Orientation quaternion (w, x, y, z), world from base.
    pub quat: [f64; 4],
    /// Angular velocity in the base frame (rad/s).
    pub gyro: [f64; 3],
    /// Linear acceleration in the base frame (m/s^2), when the platform has it.
    #[serde(default)]
    pub acc: Option<[f64; 3]>,
}

/// One control step.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StepRecord {
    /// Time since the start (s).
    pub t: f64,
    /// IMU.
    pub imu: Imu,
    /// Joint positions (rad), in `Meta::joint_names` order.
    pub joint_pos: Vec<f64>,
    /// Joint velocities (rad/s).
    pub joint_vel: Vec<f64>,
    /// Joint torques (N m).
    pub joint_torque: Vec<f64>,
    /// Command: forward, lateral velocity (m/s), yaw rate (rad/s).
    pub command: [f64; 3],
    /// The policy's action (before scaling).
    pub action: Vec<f64>,
    /// Foot contacts in `Meta::feet` order, when the platform has them.
    #[serde(default)]
    pub foot_contacts: Option<Vec<bool>>,
    /// Foot contact forces (N, world frame) in `Meta::feet` order, when the platform measures them.
    #[serde(default)]
    pub foot_forces: Option<Vec<[f64; 3]>>,
}

/// What only a simulator knows at a control step (the `sim` channel).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimTruth {
    /// Time since the start (s).
    pub t: f64,
    /// Base position (m, world frame).
    pub base_pos: [f64; 3],
    /// True base orientation (w, x, y, z), world from base, without the IMU's errors: what a
    /// replay of the run shows (absent in logs written before it was added).
    #[serde(default)]
    pub base_quat: Option<[f64; 4]>,
    /// True base linear velocity (m/s, base frame).
    pub base_lin_vel: [f64; 3],
    /// Net contact force on each foot (N, world frame), in `Meta::feet` order.
    pub foot_forces: Vec<[f64; 3]>,
    /// Robot-robot contact pairs at this step.
    pub self_collisions: u32,
}

/// What can happen during a deployment.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EventKind {
    /// The policy took over.
    Start,
    /// The robot fell.
    Fall,
    /// An operator stopped the robot: the deployment counts as failed.
    OperatorStop,
    /// The run ended as planned.
    End,
    /// The deployment supervisor changed mode (the note says from, to and any fault's cause).
    Mode,
    /// An operator's press in a confirmed deployment (the note says which, how, and whether the
    /// supervisor took it).
    Press,
}

/// An event.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Event {
    /// Time since the start (s).
    pub t: f64,
    /// What happened.
    pub kind: EventKind,
    /// Free text.
    #[serde(default)]
    pub note: String,
}

/// A log that cannot be used, named precisely.
#[derive(Debug, thiserror::Error)]
pub enum LogError {
    /// The file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// What the OS said.
        source: std::io::Error,
    },
    /// Not a readable MCAP file.
    #[error("{path}: not a readable MCAP file: {message}")]
    Mcap {
        /// The file.
        path: PathBuf,
        /// What the MCAP library said.
        message: String,
    },
    /// A channel the evaluation needs is absent.
    #[error(
        "{path}: no `{topic}` channel (a state-tracker log has {META_TOPIC}, {STATE_TOPIC} and optionally {EVENT_TOPIC})"
    )]
    MissingChannel {
        /// The file.
        path: PathBuf,
        /// The topic.
        topic: String,
    },
    /// The log's messages have another shape version.
    #[error("{path}: schema version {found}, but this reader reads version {SCHEMA_VERSION}")]
    Version {
        /// The file.
        path: PathBuf,
        /// The log's version.
        found: u32,
    },
    /// A message does not fit its shape.
    #[error("{path}: message {index} of `{topic}`: {message}")]
    Message {
        /// The file.
        path: PathBuf,
        /// The topic.
        topic: String,
        /// Index of the message on its topic (0-based).
        index: usize,
        /// What does not fit.
        message: String,
    },
}

/// A log read back.
#[derive(Debug, Clone, PartialEq)]
pub struct Log {
    /// The meta message.
    pub meta: Meta,
    /// States in time order.
    pub steps: Vec<StepRecord>,
    /// Events in time order.
    pub events: Vec<Event>,
    /// Simulator truth per step, when the log comes from a simulator (else empty).
    pub sim: Vec<SimTruth>,
}

impl Log {
    /// Whether an operator stopped the deployment (it then counts as failed).
    pub fn operator_stopped(&self) -> bool {
        self.events
            .iter()
            .any(|e| e.kind == EventKind::OperatorStop)
    }

    /// Time of the first fall, if any.
    pub fn fall_time(&self) -> Option<f64> {
        self.events
            .iter()
            .find(|e| e.kind == EventKind::Fall)
            .map(|e| e.t)
    }

    /// Reads a log written by [`TrackerWriter`] or by a robot in the same schema.
    pub fn read(path: &Path) -> Result<Self, LogError> {
        let bytes = std::fs::read(path).map_err(|e| LogError::Io {
            path: path.to_path_buf(),
            source: e,
        })?;
        let mcap_err = |e: mcap::McapError| LogError::Mcap {
            path: path.to_path_buf(),
            message: e.to_string(),
        };
        let mut by_topic: BTreeMap<String, Vec<Vec<u8>>> = BTreeMap::new();
        let wanted = [META_TOPIC, STATE_TOPIC, EVENT_TOPIC, SIM_TOPIC];
        for message in mcap::MessageStream::new(&bytes).map_err(mcap_err)? {
            let message = message.map_err(mcap_err)?;
            // Other channels (the 3-D view, a robot's own) are for people, not the evaluation.
            if !wanted.contains(&message.channel.topic.as_str()) {
                continue;
            }
            by_topic
                .entry(message.channel.topic.clone())
                .or_default()
                .push(message.data.into_owned());
        }
        let take = |topic: &str| -> Result<&Vec<Vec<u8>>, LogError> {
            by_topic.get(topic).ok_or_else(|| LogError::MissingChannel {
                path: path.to_path_buf(),
                topic: topic.to_string(),
            })
        };
        let parse = |topic: &str, index: usize, data: &[u8]| LogError::Message {
            path: path.to_path_buf(),
            topic: topic.to_string(),
            index,
            message: match serde_json::from_slice::<serde_json::Value>(data) {
                Ok(_) => "does not fit the schema".into(),
                Err(e) => e.to_string(),
            },
        };
        let meta_msgs = take(META_TOPIC)?;
        let first = meta_msgs.first().ok_or_else(|| LogError::MissingChannel {
            path: path.to_path_buf(),
            topic: META_TOPIC.into(),
        })?;
        // The version is read on its own first, so that a newer log is refused for its version
        // rather than for a field this reader does not know.
        let version = serde_json::from_slice::<serde_json::Value>(first)
            .ok()
            .and_then(|v| v.get("schema_version").and_then(|n| n.as_u64()));
        if let Some(found) = version
            && found != u64::from(SCHEMA_VERSION)
        {
            return Err(LogError::Version {
                path: path.to_path_buf(),
                found: found as u32,
            });
        }
        let meta: Meta = serde_json::from_slice(first).map_err(|e| LogError::Message {
            path: path.to_path_buf(),
            topic: META_TOPIC.into(),
            index: 0,
            message: e.to_string(),
        })?;
        let mut steps = Vec::new();
        for (i, data) in take(STATE_TOPIC)?.iter().enumerate() {
            let s: StepRecord = serde_json::from_slice(data).map_err(|e| LogError::Message {
                path: path.to_path_buf(),
                topic: STATE_TOPIC.into(),
                index: i,
                message: e.to_string(),
            })?;
            let n = meta.joint_names.len();
            if s.joint_pos.len() != n || s.joint_vel.len() != n || s.joint_torque.len() != n {
                return Err(LogError::Message {
                    path: path.to_path_buf(),
                    topic: STATE_TOPIC.into(),
                    index: i,
                    message: format!("joint vectors must have {n} entries (meta.joint_names)"),
                });
            }
            steps.push(s);
        }
        let mut events = Vec::new();
        if let Some(msgs) = by_topic.get(EVENT_TOPIC) {
            for (i, data) in msgs.iter().enumerate() {
                events.push(serde_json::from_slice(data).map_err(|_| parse(EVENT_TOPIC, i, data))?);
            }
        }
        let mut sim = Vec::new();
        if let Some(msgs) = by_topic.get(SIM_TOPIC) {
            for (i, data) in msgs.iter().enumerate() {
                let truth: SimTruth =
                    serde_json::from_slice(data).map_err(|_| parse(SIM_TOPIC, i, data))?;
                if truth.foot_forces.len() != meta.feet.len() {
                    return Err(LogError::Message {
                        path: path.to_path_buf(),
                        topic: SIM_TOPIC.into(),
                        index: i,
                        message: format!(
                            "foot_forces must have {} entries (meta.feet)",
                            meta.feet.len()
                        ),
                    });
                }
                sim.push(truth);
            }
        }
        Ok(Self {
            meta,
            steps,
            events,
            sim,
        })
    }
}

/// JSON schema of each topic (what Foxglove shows and integrators follow).
pub fn schemas() -> [(&'static str, &'static str, serde_json::Value); 4] {
    let vec3 = serde_json::json!({"type": "array", "items": {"type": "number"}, "minItems": 3, "maxItems": 3});
    let numbers = serde_json::json!({"type": "array", "items": {"type": "number"}});
    [
        (
            META_TOPIC,
            "anybipe.Meta",
            serde_json::json!({
                "type": "object",
                "required": ["schema_version", "robot", "source", "joint_names", "feet", "control_dt"],
                "properties": {
                    "schema_version": {"type": "integer", "const": SCHEMA_VERSION},
                    "robot": {"type": "string"},
                    "source": {"type": "string"},
                    "joint_names": {"type": "array", "items": {"type": "string"}},
                    "feet": {"type": "array", "items": {"type": "string"}},
                    "control_dt": {"type": "number"},
                    "policy": {"type": "object", "required": ["file", "sha256"], "properties": {
                        "file": {"type": "string"},
                        "sha256": {"type": "string"},
                        "evaluation": {"type": ["string", "null"]},
                        "light": {"type": ["string", "null"], "enum": ["green", "yellow", "red", null]},
                        "unapproved": {"type": ["string", "null"]}
                    }}
                }
            }),
        ),
        (
            STATE_TOPIC,
            "anybipe.State",
            serde_json::json!({
                "type": "object",
                "required": ["t", "imu", "joint_pos", "joint_vel", "joint_torque", "command", "action"],
                "properties": {
                    "t": {"type": "number"},
                    "imu": {"type": "object", "required": ["quat", "gyro"], "properties": {
                        "quat": {"type": "array", "items": {"type": "number"}, "minItems": 4, "maxItems": 4},
                        "gyro": vec3,
                        "acc": vec3
                    }},
                    "joint_pos": numbers, "joint_vel": numbers, "joint_torque": numbers,
                    "command": vec3,
                    "action": numbers,
                    "foot_contacts": {"type": "array", "items": {"type": "boolean"}},
                    "foot_forces": {"type": "array", "items": vec3}
                }
            }),
        ),
        (
            EVENT_TOPIC,
            "anybipe.Event",
            serde_json::json!({
                "type": "object",
                "required": ["t", "kind"],
                "properties": {
                    "t": {"type": "number"},
                    "kind": {"type": "string", "enum": ["start", "fall", "operator_stop", "end", "mode", "press"]},
                    "note": {"type": "string"}
                }
            }),
        ),
        (
            SIM_TOPIC,
            "anybipe.SimTruth",
            serde_json::json!({
                "type": "object",
                "required": ["t", "base_pos", "base_lin_vel", "foot_forces", "self_collisions"],
                "properties": {
                    "t": {"type": "number"},
                    "base_pos": vec3,
                    "base_quat": {"type": "array", "items": {"type": "number"}, "minItems": 4, "maxItems": 4},
                    "base_lin_vel": vec3,
                    "foot_forces": {"type": "array", "items": vec3},
                    "self_collisions": {"type": "integer", "minimum": 0}
                }
            }),
        ),
    ]
}

/// Writes a state-tracker log; [`TrackerWriter::finish`] moves it into place (a crash leaves no
/// half-written file under the final name).
pub struct TrackerWriter {
    writer: mcap::Writer<BufWriter<std::fs::File>>,
    /// The four channels of [`schemas`], then the two of [`crate::foxglove::schemas`].
    channels: [u16; 6],
    sequence: u32,
    tmp: PathBuf,
    path: PathBuf,
}

fn nanos(t: f64) -> u64 {
    (t.max(0.0) * 1e9) as u64
}

impl TrackerWriter {
    /// Starts a log at `path` with its meta message.
    pub fn create(path: &Path, meta: &Meta) -> Result<Self, LogError> {
        let io = |e| LogError::Io {
            path: path.to_path_buf(),
            source: e,
        };
        let mcap_err = |e: mcap::McapError| LogError::Mcap {
            path: path.to_path_buf(),
            message: e.to_string(),
        };
        let tmp = path.with_extension("mcap.part");
        let file = std::fs::File::create(&tmp).map_err(io)?;
        // zstd chunks (Foxglove and the MCAP readers decompress them), compressed on this thread:
        // a deployment's control loop and a sandboxed evaluation start no threads for it.
        let mut writer = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .compression_threads(0)
            .create(BufWriter::new(file))
            .map_err(mcap_err)?;
        let mut channels = [0u16; 6];
        let all = schemas().into_iter().chain(crate::foxglove::schemas());
        for (slot, (topic, name, schema)) in channels.iter_mut().zip(all) {
            let sid = writer
                .add_schema(name, "jsonschema", schema.to_string().as_bytes())
                .map_err(mcap_err)?;
            *slot = writer
                .add_channel(sid, topic, "json", &BTreeMap::new())
                .map_err(mcap_err)?;
        }
        let mut w = Self {
            writer,
            channels,
            sequence: 0,
            tmp,
            path: path.to_path_buf(),
        };
        w.put(0, 0.0, &serde_json::to_vec(meta).expect("meta serialises"))?;
        Ok(w)
    }

    fn put(&mut self, channel: usize, t: f64, data: &[u8]) -> Result<(), LogError> {
        self.sequence += 1;
        let header = MessageHeader {
            channel_id: self.channels[channel],
            sequence: self.sequence,
            log_time: nanos(t),
            publish_time: nanos(t),
        };
        self.writer
            .write_to_known_channel(&header, data)
            .map_err(|e| LogError::Mcap {
                path: self.path.clone(),
                message: e.to_string(),
            })
    }

    /// Records one control step.
    pub fn step(&mut self, s: &StepRecord) -> Result<(), LogError> {
        self.put(1, s.t, &serde_json::to_vec(s).expect("state serialises"))
    }

    /// Records an event.
    pub fn event(&mut self, e: &Event) -> Result<(), LogError> {
        self.put(2, e.t, &serde_json::to_vec(e).expect("event serialises"))
    }

    /// Records the simulator's truth of a step.
    pub fn sim(&mut self, s: &SimTruth) -> Result<(), LogError> {
        self.put(3, s.t, &serde_json::to_vec(s).expect("truth serialises"))
    }

    /// Records the robot's geometry for a 3-D view (`foxglove.SceneUpdate`, once at the start).
    pub fn scene(&mut self, scene: &serde_json::Value) -> Result<(), LogError> {
        self.put(
            5,
            0.0,
            &serde_json::to_vec(scene).expect("scene serialises"),
        )
    }

    /// Records the body poses at `t` (`foxglove.FrameTransforms`).
    pub fn transforms(&mut self, t: f64, tf: &serde_json::Value) -> Result<(), LogError> {
        self.put(4, t, &serde_json::to_vec(tf).expect("transforms serialise"))
    }

    /// Writes what is buffered to the file (a crash then loses only what came after).
    pub fn flush(&mut self) -> Result<(), LogError> {
        self.writer.flush().map_err(|e| LogError::Mcap {
            path: self.path.clone(),
            message: e.to_string(),
        })
    }

    /// Finishes the file and moves it to its final name.
    pub fn finish(mut self) -> Result<PathBuf, LogError> {
        self.writer.finish().map_err(|e| LogError::Mcap {
            path: self.path.clone(),
            message: e.to_string(),
        })?;
        drop(self.writer);
        anybipe_runfiles::commit_atomic(&self.tmp, &self.path).map_err(|e| LogError::Io {
            path: self.path.clone(),
            source: e,
        })?;
        Ok(self.path)
    }
}
