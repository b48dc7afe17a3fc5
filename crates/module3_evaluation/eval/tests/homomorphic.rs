//! F, the homomorphic evaluation, on hand-written robot logs: joints remapped, what it cannot read
//! refused, velocity figures from the simulator's truth, the mapping covers the catalog, the
//! estimator follows a stance foot.
mod common;
use anybipe_eval::homomorphic::{Context, FLIGHT_FIGURE, estimate, monitor_reads};
use anybipe_eval::mapping::Mapping;
use anybipe_eval::{
    EvalError, Imu, Log, Meta, SCHEMA_VERSION, SimTruth, StepRecord, TrackerWriter,
};
use anybipe_rewards::reference;
use anybipe_sim::{RobotModel, TaskConfig};
use common::*;
use std::path::Path;

/// F's context for the point-foot logs of these tests: the mild estimator of the twin's
/// defaults and a 0.1 m feet-distance target.
fn robot_log_context<'a>(
    task: &'a TaskConfig,
    model: &'a RobotModel,
    mapping: &'a Mapping,
) -> Context<'a> {
    Context {
        task,
        robot: model,
        mapping,
        estimator_alpha: 0.2,
        feet_distance_target: 0.1,
    }
}

#[test]
fn f_on_a_robot_log_remaps_joints_and_refuses_what_it_cannot_read() {
    let (task, _, model) = pointfoot();
    let d = dir("f_reality");
    let path = d.join("robot.mcap");
    robot_log(&path, &model, 100, |k, s| {
        s.command = [if k < 50 { 0.5 } else { 0.0 }, 0.0, 0.0]
    });
    let log = Log::read(&path).unwrap();
    let mapping = Mapping::default();
    let ctx = robot_log_context(&task, &model, &mapping);
    let reward = reference::for_robot("pointfoot").unwrap();
    let reads = reads_of("pointfoot");
    let e = estimate(&log, &path, &ctx, &reward, &reads, None).unwrap();
    assert_eq!(e.planned_s, 2.0);
    assert_eq!(e.survival_s, 2.0);
    // Standing at the default pose: the joints match their defaults once remapped by name, so the
    // term that penalises leaving them is zero (a wrong order would put knees into abad slots).
    let stand = e.terms.iter().find(|m| m.name == "stand_still").unwrap();
    assert_eq!(stand.value, Some(0.0), "{stand:?}");
    // The foot-force term reads feet_contact_forces: not measurable, never zero.
    let forces = e
        .terms
        .iter()
        .find(|m| m.name == "feet_contact_forces")
        .unwrap();
    assert_eq!(forces.value, None);
    assert_eq!(forces.missing, ["feet_contact_forces"]);
    // Monitor terms: zero velocity against 0.5 m/s for half the time.
    let lin = e.value("gt_tracking_lin_vel").unwrap();
    let expect = 0.5 * (-0.25f64 / 0.25).exp() + 0.5;
    assert!((lin - expect).abs() < 1e-3, "{lin} vs {expect}");
    assert_eq!(monitor_reads().len(), 4);
    // A mapping that needs contact sensors on a log without them.
    let (t2, _) = task_with("pointfoot_flat", "[mapping]\nfeet_contact = \"sensor\"\n");
    let m2 = Mapping::from_task(&t2.path, t2.mapping.as_ref()).unwrap();
    let ctx2 = Context {
        mapping: &m2,
        ..ctx
    };
    let err = estimate(&log, &path, &ctx2, &reward, &reads, None).unwrap_err();
    assert!(matches!(err, EvalError::Mismatch { .. }));
    assert!(err.to_string().contains("no foot_contacts"), "{err}");
    // A log that lacks one of the robot's joints.
    let mut short = log.clone();
    short.meta.joint_names[2] = "elbow".into();
    let err = estimate(&short, &path, &ctx, &reward, &reads, None)
        .unwrap_err()
        .to_string();
    assert!(err.contains("no joint `") && err.contains("elbow"), "{err}");
}

#[test]
fn the_velocity_figures_of_a_simulators_log_read_its_truth_not_the_odometry() {
    // The joints never move, so leg odometry sees a robot standing still; the simulator's truth
    // says it moves at 0.8 m/s and has both feet off the ground every fourth step (a hop).
    let (task, _, model) = pointfoot();
    let d = dir("f_truth");
    let names: Vec<String> = model.joints.iter().map(|j| j.name.clone()).collect();
    let steps = 200;
    let write = |path: &Path, truth: bool| {
        let mut w = TrackerWriter::create(
            path,
            &Meta {
                schema_version: SCHEMA_VERSION,
                robot: "pointfoot".into(),
                source: "twin:flat".into(),
                joint_names: names.clone(),
                feet: vec!["foot_L".into(), "foot_R".into()],
                control_dt: 0.02,
                policy: None,
            },
        )
        .unwrap();
        for k in 0..steps {
            let t = k as f64 * 0.02;
            w.step(&StepRecord {
                t,
                imu: Imu {
                    quat: [1.0, 0.0, 0.0, 0.0],
                    gyro: [0.0; 3],
                    acc: None,
                },
                joint_pos: model.joints.iter().map(|j| j.default).collect(),
                joint_vel: vec![0.0; names.len()],
                joint_torque: vec![0.0; names.len()],
                command: [1.0, 0.0, 0.0],
                action: vec![0.0; names.len()],
                foot_contacts: None,
                foot_forces: None,
            })
            .unwrap();
            if truth {
                let load = if k % 4 == 0 { 0.0 } else { 100.0 };
                w.sim(&SimTruth {
                    t,
                    base_pos: [0.8 * t, 0.0, 0.6],
                    base_quat: Some([1.0, 0.0, 0.0, 0.0]),
                    base_lin_vel: [0.8, 0.0, 0.0],
                    foot_forces: vec![[0.0, 0.0, load]; 2],
                    self_collisions: 0,
                })
                .unwrap();
            }
        }
        w.finish().unwrap();
    };
    let mapping = Mapping::default();
    let ctx = robot_log_context(&task, &model, &mapping);
    let reward = reference::for_robot("pointfoot").unwrap();
    let reads = reads_of("pointfoot");
    let figure = |e: &anybipe_runfiles::evaluation::WorldEstimate, name: &str| {
        e.figures
            .iter()
            .find(|f| f.name == name)
            .unwrap_or_else(|| panic!("no figure `{name}` in {:?}", e.figures))
            .value
    };
    let sim = d.join("sim.mcap");
    write(&sim, true);
    let e = estimate(&Log::read(&sim).unwrap(), &sim, &ctx, &reward, &reads, None).unwrap();
    let forward = anybipe_runfiles::evaluation::FORWARD_FIGURE;
    assert!((figure(&e, forward) - 0.8).abs() < 1e-9);
    assert!((figure(&e, FLIGHT_FIGURE) - 0.25).abs() < 0.02);
    // The estimate stays in its own row, so a reader sees how far odometry was off.
    let err = figure(&e, "velocity estimate error (RMS, forward)");
    assert!((err - 0.8).abs() < 0.05, "{err}");
    // The same motion without the truth (a robot's log): only the odometry, which saw nothing.
    let real = d.join("real.mcap");
    write(&real, false);
    let e = estimate(
        &Log::read(&real).unwrap(),
        &real,
        &ctx,
        &reward,
        &reads,
        None,
    )
    .unwrap();
    assert!(figure(&e, forward).abs() < 1e-9);
    assert_eq!(figure(&e, FLIGHT_FIGURE), 0.0);
}

#[test]
fn the_mapping_covers_every_catalog_field() {
    let fields: Vec<String> = anybipe_state::catalog_fields()
        .into_iter()
        .map(|f| f.name)
        .collect();
    let mapped: Vec<String> = anybipe_eval::mapping::FIELDS
        .iter()
        .map(|(f, _)| f.to_string())
        .collect();
    assert_eq!(
        mapped, fields,
        "mapping.rs lists every State field, in catalog order"
    );
}

#[test]
fn the_estimator_follows_a_stance_foot_and_the_accelerometer() {
    use anybipe_eval::estimator::{GRAVITY, VelocityEstimator};
    // The base moves forward at 0.8 m/s over a standing foot: the foot moves backward relative to it.
    let dt = 0.02;
    let mut est = VelocityEstimator::new(0.2, dt, 0.03);
    let mut last = None;
    for k in 0..200 {
        let x = -0.8 * dt * k as f64;
        let offsets = [[x, 0.1, -0.6], [0.0, -0.1, -0.45]];
        last = Some(est.update(
            [1.0, 0.0, 0.0, 0.0],
            Some([0.0, 0.0, GRAVITY]),
            &offsets,
            None,
        ));
    }
    let e = last.unwrap();
    assert!(
        (e.base_lin_vel[0] - 0.8).abs() < 1e-6,
        "{:?}",
        e.base_lin_vel
    );
    assert_eq!(e.contacts, [true, false]);
    assert!((e.base_height - 0.63).abs() < 1e-9);
    // In flight (no foot near the ground is standing long enough) the accelerometer carries it:
    // a constant forward acceleration of 1 m/s^2 for 10 steps adds 0.2 m/s.
    let mut est = VelocityEstimator::new(0.2, dt, 0.03);
    for _ in 0..10 {
        est.update(
            [1.0, 0.0, 0.0, 0.0],
            Some([1.0, 0.0, GRAVITY]),
            &[[0.0, 0.0, -0.6]],
            Some(&[false]),
        );
    }
    let e = est.update(
        [1.0, 0.0, 0.0, 0.0],
        Some([0.0, 0.0, GRAVITY]),
        &[[0.0, 0.0, -0.6]],
        Some(&[false]),
    );
    assert!(
        (e.base_lin_vel[0] - 0.2).abs() < 1e-9,
        "{:?}",
        e.base_lin_vel
    );
}
