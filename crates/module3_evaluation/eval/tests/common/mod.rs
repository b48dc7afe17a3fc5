//! What the evaluation tests share: the repository's files, exported policies, the twin's
//! quiet and mild worlds and hand-written robot logs.
#![allow(dead_code, unused_imports)] // each test binary uses a part
use anybipe_eval::config::SafetyConfig;
use anybipe_eval::evaluation::{EvaluationFiles, Request, evaluate};
use anybipe_eval::homomorphic::{Context, FLIGHT_FIGURE, TermReads, estimate, monitor_reads};
use anybipe_eval::mapping::Mapping;
use anybipe_eval::safety::assess;
use anybipe_eval::twin::Twin;
use anybipe_eval::{
    EvalError, Event, EventKind, Imu, Log, Meta, SCHEMA_VERSION, SimTruth, StepRecord,
    TrackerWriter, TwinConfig,
};
use anybipe_policy::{OnnxPolicy, export_linear};
use anybipe_rewards::reference;
use anybipe_runfiles::evaluation::{Evaluation, Level, Light, Status};
use anybipe_sim::{RobotConfig, RobotModel, TaskConfig, Terrain};
use std::path::{Path, PathBuf};

pub fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../..")
}

pub fn dir(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("evaluation")
        .join(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The shipped task `name` with the tables of `extra` merged in, key by key (so `extra` may set
/// keys of a section the task file already has).
pub fn task(name: &str, extra: &str) -> (TaskConfig, RobotConfig) {
    let path = root().join("tasks").join(format!("{name}.toml"));
    let mut base: toml::Table = std::fs::read_to_string(&path).unwrap().parse().unwrap();
    let add: toml::Table = extra.parse().unwrap();
    for (k, v) in add {
        match (base.get_mut(&k), v) {
            (Some(toml::Value::Table(b)), toml::Value::Table(a)) => b.extend(a),
            (_, v) => {
                base.insert(k, v);
            }
        }
    }
    TaskConfig::from_str(&path, &toml::to_string(&base).unwrap()).unwrap()
}

/// What each reference term reads, by the same analysis the CLI uses for candidates.
pub fn reads_of(robot: &str) -> TermReads {
    anybipe_candidates::reads::fields_read(reference::source_for_robot(robot).unwrap()).unwrap()
}

/// A point-foot policy trained by `anybipe train` for 1500 iterations (tests/fixtures/README.md).
pub fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures")
        .join(name)
}

pub fn task_with(name: &str, extra: &str) -> (TaskConfig, RobotConfig) {
    task(name, extra)
}

/// A hand-written "robot" log for the pointfoot: standing at the default pose with small motions.
pub fn robot_log(
    path: &Path,
    robot: &RobotModel,
    steps: usize,
    edit: impl Fn(usize, &mut StepRecord),
) {
    let names: Vec<String> = robot.joints.iter().map(|j| j.name.clone()).collect();
    let mut w = TrackerWriter::create(
        path,
        &Meta {
            schema_version: SCHEMA_VERSION,
            robot: "pointfoot".into(),
            source: "reality".into(),
            joint_names: names.iter().rev().cloned().collect(),
            feet: vec!["foot_L".into(), "foot_R".into()],
            control_dt: 0.02,
            policy: None,
        },
    )
    .unwrap();
    for k in 0..steps {
        let t = k as f64 * 0.02;
        let mut s = StepRecord {
            t,
            imu: Imu {
                quat: [1.0, 0.0, 0.0, 0.0],
                gyro: [0.0, 0.0, 0.0],
                acc: None,
            },
            joint_pos: robot.joints.iter().rev().map(|j| j.default).collect(),
            joint_vel: vec![0.0; names.len()],
            joint_torque: vec![5.0; names.len()],
            command: [0.0; 3],
            action: vec![0.01 * (k % 2) as f64; names.len()],
            foot_contacts: None,
            foot_forces: None,
        };
        edit(k, &mut s);
        w.step(&s).unwrap();
    }
    w.event(&Event {
        t: steps as f64 * 0.02,
        kind: EventKind::End,
        note: String::new(),
    })
    .unwrap();
    w.finish().unwrap();
}

pub fn pointfoot() -> (TaskConfig, RobotConfig, RobotModel) {
    let (task, robot) = task("pointfoot_flat", "");
    let model = RobotModel::build(&task, &robot, &Terrain::new(&task.terrain)).unwrap();
    (task, robot, model)
}
