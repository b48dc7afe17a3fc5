//! The twin, F and SA end to end on real MuJoCo worlds and real files: ONNX policies exported with
//! our exporter, twin logs read back, hand-written "robot" logs, and bad input refused by name.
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

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../..")
}

fn dir(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("evaluation")
        .join(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The shipped task `name` with the tables of `extra` merged in, key by key (so `extra` may set
/// keys of a section the task file already has).
fn task(name: &str, extra: &str) -> (TaskConfig, RobotConfig) {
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

/// A linear policy `actions = obs W` exported as ONNX, with the task layout's names.
fn linear_policy(path: &Path, names: &[String], outputs: usize, w: impl Fn(usize, usize) -> f32) {
    let weights: Vec<f32> = (0..names.len())
        .flat_map(|i| (0..outputs).map(move |j| (i, j)))
        .map(|(i, j)| w(i, j))
        .collect();
    export_linear(path, names, names.len(), &weights, &vec![0.0; outputs]).unwrap();
}

fn layout(task: &TaskConfig, robot: &RobotConfig) -> (Vec<String>, usize) {
    let model = RobotModel::build(task, robot, &Terrain::new(&task.terrain)).unwrap();
    let l = anybipe_sim::ObsLayout::new(task, &model);
    (l.policy, model.num_dof())
}

/// What each reference term reads, by the same analysis the CLI uses for candidates.
fn reads_of(robot: &str) -> TermReads {
    anybipe_candidates::reads::fields_read(reference::source_for_robot(robot).unwrap()).unwrap()
}

const QUIET_TWIN: &str = r#"
[twin]
schedule = [{ duration_s = 1.5, command = [0.5, 0.0, 0.0] }, { duration_s = 1.5, command = [0.0, 0.0, 0.0] }]
"#;

/// The twin at 1 kHz with another solver, contact softness, armature, friction loss, IMU and
/// encoder noise and the alphabetical hardware order, but none of the differences that make the
/// fixture policy fall (see the next test).
const MILD_TWIN: &str = r#"
[twin]
damping_scale = 1.0
torque_speed_curve = false
latency_s = 0.0
encoder_vel_noise = 0.0
friction = 1.0
schedule = [{ duration_s = 8.0, command = [1.0, 0.0, 0.1] }, { duration_s = 4.0, command = [0.0, 0.0, 0.0] }]
"#;

/// A point-foot policy trained by `anybipe train` for 1500 iterations (tests/fixtures/README.md).
fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures")
        .join(name)
}

fn walk(extra: &str, out: &Path) -> Evaluation {
    let (task, robot) = task("pointfoot_flat", extra);
    let policy = OnnxPolicy::load(&fixture("pointfoot_walk.onnx")).unwrap();
    let reflection: anybipe_rewards::reflection::Reflection =
        serde_json::from_slice(&std::fs::read(fixture("reward_reflection.json")).unwrap()).unwrap();
    let reward = reference::for_robot("pointfoot").unwrap();
    let reads = reads_of("pointfoot");
    evaluate(&Request {
        task: &task,
        robot: &robot,
        policy: Some(&policy),
        reward: &reward,
        reads: &reads,
        training: Some(&reflection),
        logs: &[],
        out,
    })
    .unwrap()
}

#[test]
fn a_trained_policy_walks_in_a_mild_twin_and_f_measures_every_term_it_can() {
    let out = dir("walk_mild");
    let eval = walk(MILD_TWIN, &out);
    let w = &eval.twin[0];
    assert_eq!(w.estimate.source, "twin:flat");
    assert!(!w.estimate.fell, "the policy walks the 12 s");
    assert!((w.estimate.survival_s - 12.0).abs() < 1e-6);
    assert!((w.estimate.value("gt_survival").unwrap() - 1.0).abs() < 1e-6);
    let fwd = w
        .estimate
        .figures
        .iter()
        .find(|f| f.name == "tracked forward velocity")
        .unwrap();
    assert!(
        (fwd.value - 1.0).abs() < 0.3 && fwd.target == 1.0,
        "{fwd:?}"
    );
    // collision reads body_contact, which no robot measures: not measurable, not zero.
    let collision = w
        .estimate
        .terms
        .iter()
        .find(|m| m.name == "collision")
        .unwrap();
    assert_eq!(collision.value, None);
    assert_eq!(collision.missing, ["body_contact"]);
    // The training column comes from the run's reflection.
    assert!(eval.training["tracking_lin_vel"] > 1.0);
    // The log reads back, in the hardware (alphabetical) joint order.
    let log = Log::read(&w.log).unwrap();
    let mut sorted = log.meta.joint_names.clone();
    sorted.sort();
    assert_eq!(log.meta.joint_names, sorted);
    assert_eq!(log.steps.len(), 600);
    assert_eq!(log.sim.len(), 600);
    for f in [
        "evaluation.json",
        "table2.md",
        "feedback.md",
        "twin_flat.mcap",
    ] {
        assert!(out.join(f).is_file(), "{f}");
    }
    let back = Evaluation::read(&out.join("evaluation.json")).unwrap();
    assert_eq!(back, eval);
    let table = eval.table2();
    assert!(table.contains("| collision | -0.0850 | n/m |"), "{table}");
    assert!(
        table.contains("| survival (s) | 12.00 (12.00) |"),
        "{table}"
    );
}

#[test]
fn the_default_twin_exposes_the_policys_sim_to_real_gap() {
    // Latency, the torque-speed curve and heavier damping: the same policy falls, and SA says red
    // with the fall named first.
    let out = dir("walk_default");
    let eval = walk("", &out);
    let w = &eval.twin[0];
    assert!(w.estimate.fell);
    assert!(w.estimate.survival_s < 40.0);
    assert_eq!(w.verdict.light, Light::Red);
    assert_eq!(w.verdict.failed().next().unwrap().name, "fall");
    assert!(crate_feedback(&eval).contains("fall (base level): fell at"));
}

fn crate_feedback(e: &Evaluation) -> String {
    anybipe_eval::feedback::feedback(e)
}

#[test]
fn joint_order_is_remapped_by_name() {
    // Without noise, the policy order and the alphabetical hardware order give identical results.
    let quiet =
        "imu_tilt_noise = 0.0\ngyro_noise = 0.0\nencoder_noise = 0.0\nencoder_vel_noise = 0.0\n";
    let (t1, robot) = task(
        "pointfoot_flat",
        &format!("{QUIET_TWIN}{quiet}joint_order = \"policy\"\n"),
    );
    let (t2, _) = task(
        "pointfoot_flat",
        &format!("{QUIET_TWIN}{quiet}joint_order = \"alphabetical\"\n"),
    );
    let (names, n) = layout(&t1, &robot);
    let out = dir("remap");
    let p = out.join("p.onnx");
    // A policy that pushes joint j by its own velocity: any mix-up of joints changes the motion.
    linear_policy(&p, &names, n, |i, j| {
        if names[i] == format!("dof_vel_{}", robot.joints[j]) {
            -0.02 * (j + 1) as f32
        } else {
            0.0
        }
    });
    let policy = OnnxPolicy::load(&p).unwrap();
    let mut results = Vec::new();
    for (k, t) in [t1, t2].iter().enumerate() {
        let cfg = TwinConfig::from_task(&t.path, t.twin.as_ref()).unwrap();
        let twin = Twin {
            task: t,
            robot: &robot,
            config: &cfg,
            policy: &policy,
        };
        let run = twin.run("flat", &out.join(format!("o{k}"))).unwrap();
        let log = Log::read(&run.log).unwrap();
        let reorder: Vec<usize> = robot
            .joints
            .iter()
            .map(|j| log.meta.joint_names.iter().position(|x| x == j).unwrap())
            .collect();
        let q: Vec<Vec<f64>> = log
            .steps
            .iter()
            .map(|s| reorder.iter().map(|&i| s.joint_pos[i]).collect())
            .collect();
        results.push((log.meta.joint_names.clone(), q));
    }
    assert_ne!(
        results[0].0, results[1].0,
        "the two logs use different joint orders"
    );
    assert_eq!(
        results[0].1, results[1].1,
        "same motion once remapped by name"
    );
}

#[test]
fn a_policy_that_does_not_fit_the_robot_is_refused_by_name() {
    let (task, robot) = task("pointfoot_flat", QUIET_TWIN);
    let (names, n) = layout(&task, &robot);
    let out = dir("bad_policy");
    let cfg = TwinConfig::from_task(&task.path, task.twin.as_ref()).unwrap();
    // Wrong number of actions.
    let p = out.join("wide.onnx");
    linear_policy(&p, &names, n + 2, |_, _| 0.0);
    let e = refusal(&task, &robot, &cfg, &p, &out);
    assert!(
        e.contains("outputs 8 actions") && e.contains("6 actuated joints"),
        "{e}"
    );
    // An input a robot cannot measure.
    let mut privileged = names.clone();
    privileged.push("height_0_0".into());
    let p = out.join("heights.onnx");
    linear_policy(&p, &privileged, n, |_, _| 0.0);
    let e = refusal(&task, &robot, &cfg, &p, &out);
    assert!(
        e.contains("`height_0_0`") && e.contains("cannot measure"),
        "{e}"
    );
    // A file without observation names whose input size is not the task's observation.
    let p = out.join("short.onnx");
    export_unnamed(&p, 10, n);
    let e = refusal(&task, &robot, &cfg, &p, &out);
    assert!(
        e.contains("reads 10 inputs") && e.contains(&format!("has {}", names.len())),
        "{e}"
    );
    // Terrain scenario the task lacks.
    let (t2, _) = task_with("pointfoot_flat", "[twin]\nterrains = [\"stairs_up\"]\n");
    let e = anybipe_eval::twin::scenarios(
        &TwinConfig::from_task(&t2.path, t2.twin.as_ref()).unwrap(),
        &t2,
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("`stairs_up`"), "{e}");
}

/// The error of running the policy file `p` in the twin.
fn refusal(
    task: &TaskConfig,
    robot: &RobotConfig,
    cfg: &TwinConfig,
    p: &Path,
    out: &Path,
) -> String {
    let policy = OnnxPolicy::load(p).unwrap();
    let twin = Twin {
        task,
        robot,
        config: cfg,
        policy: &policy,
    };
    twin.run("flat", out).unwrap_err().to_string()
}

/// A zero policy of `inputs` unnamed inputs.
fn export_unnamed(path: &Path, inputs: usize, outputs: usize) {
    export_linear(
        path,
        &[],
        inputs,
        &vec![0.0; inputs * outputs],
        &vec![0.0; outputs],
    )
    .unwrap();
}

fn task_with(name: &str, extra: &str) -> (TaskConfig, RobotConfig) {
    task(name, extra)
}

#[test]
fn bad_twin_and_mapping_sections_name_the_key() {
    let (t, _) = task(
        "pointfoot_flat",
        "[twin]\nsim_dt = 0.001\nlatncy_s = 0.01\n",
    );
    let e = TwinConfig::from_task(&t.path, t.twin.as_ref())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("pointfoot_flat.toml") && e.contains("[twin]") && e.contains("latncy_s"),
        "{e}"
    );
    let (t, _) = task("pointfoot_flat", "[mapping]\nbase_lin_vl = \"estimator\"\n");
    let e = Mapping::from_task(&t.path, t.mapping.as_ref())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("`mapping.base_lin_vl`") && e.contains("base_lin_vel"),
        "{e}"
    );
    let (t, _) = task("pointfoot_flat", "[mapping]\nbody_contact = \"sensor\"\n");
    let e = Mapping::from_task(&t.path, t.mapping.as_ref())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("body_contact can come from \"unavailable\""),
        "{e}"
    );
    let (t, _) = task(
        "pointfoot_flat",
        "[mapping]\nfeet_contact = \"unavailable\"\n",
    );
    let e = Mapping::from_task(&t.path, t.mapping.as_ref())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("feet_first_contact") && e.contains("derived from feet_contact"),
        "{e}"
    );
    let safety_error = |extra: &str| {
        let (t, _) = task("pointfoot_flat", extra);
        SafetyConfig::from_task(&t.path, t.safety.as_ref())
            .unwrap_err()
            .to_string()
    };
    let e = safety_error("[safety]\nmax_action_rate = -1.0\n");
    assert!(e.contains("max_action_rate"), "{e}");
    let e = safety_error("[safety]\nallowed = { action_rates = 0.5 }\n");
    assert!(
        e.contains("allowed.action_rates") && e.contains("gravity_deviation"),
        "{e}"
    );
    let e = safety_error("[safety]\nallowed = { action_rate = 1.5 }\n");
    assert!(
        e.contains("allowed.action_rate") && e.contains("1.5"),
        "{e}"
    );
}

/// A hand-written "robot" log for the pointfoot: standing at the default pose with small motions.
fn robot_log(path: &Path, robot: &RobotModel, steps: usize, edit: impl Fn(usize, &mut StepRecord)) {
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

fn pointfoot() -> (TaskConfig, RobotConfig, RobotModel) {
    let (task, robot) = task("pointfoot_flat", "");
    let model = RobotModel::build(&task, &robot, &Terrain::new(&task.terrain)).unwrap();
    (task, robot, model)
}

#[test]
fn sa_is_green_on_a_calm_log_and_names_each_failure() {
    let (_, _, model) = pointfoot();
    let cfg = SafetyConfig::default();
    let d = dir("sa");
    let calm = d.join("calm.mcap");
    robot_log(&calm, &model, 100, |_, _| {});
    let v = assess(&Log::read(&calm).unwrap(), &calm, &model, &cfg, 2.0).unwrap();
    // A log that lacks one of the robot's joints is refused by name, not checked on the rest.
    let mut renamed = Log::read(&calm).unwrap();
    let missing = renamed.meta.joint_names[0].clone();
    renamed.meta.joint_names[0] = "not_a_joint".into();
    let e = assess(&renamed, &calm, &model, &cfg, 2.0)
        .unwrap_err()
        .to_string();
    assert!(e.contains(&format!("no joint `{missing}`")), "{e}");
    assert_eq!(v.light, Light::Green, "{v:#?}");
    // `[safety] allowed` accepts exactly the names of the warnings SA runs.
    let warnings: Vec<&str> = v
        .checks
        .iter()
        .filter(|c| c.level == Level::Warning)
        .map(|c| c.name.as_str())
        .collect();
    assert_eq!(warnings, anybipe_eval::config::WARNING_CHECKS);
    // Self-collision and foot forces cannot be seen on this robot's log: not measurable, not passed.
    for name in ["self_collision", "feet_contact_forces"] {
        let c = v.checks.iter().find(|c| c.name == name).unwrap();
        assert_eq!(c.status, Status::NotMeasurable, "{name}");
    }
    // The knee (log index 0: the log lists joints in reverse) 0.3 rad past its upper limit for 5 steps.
    let over = d.join("over.mcap");
    let upper = model.joints.last().unwrap().range[1];
    robot_log(&over, &model, 100, |k, s| {
        if (40..45).contains(&k) {
            s.joint_pos[0] = upper + 0.3;
        }
    });
    let v = assess(&Log::read(&over).unwrap(), &over, &model, &cfg, 2.0).unwrap();
    assert_eq!(v.light, Light::Red);
    let c = v.failed().next().unwrap();
    assert_eq!(c.name, "dof_limits");
    assert_eq!(c.steps, 5);
    assert!((c.worst - 0.3).abs() < 1e-9 && (c.first_t.unwrap() - 0.8).abs() < 1e-9);
    assert!(c.detail.contains("knee_R_joint"), "{}", c.detail);
    // Jittery actions: a warning, yellow.
    let jitter = d.join("jitter.mcap");
    robot_log(&jitter, &model, 100, |k, s| {
        s.action = vec![if k % 2 == 0 { 1.0 } else { -1.0 }; 6];
    });
    let v = assess(&Log::read(&jitter).unwrap(), &jitter, &model, &cfg, 2.0).unwrap();
    assert_eq!(v.light, Light::Yellow);
    let failed: Vec<&str> = v.failed().map(|c| c.name.as_str()).collect();
    assert_eq!(failed, ["action_rate"]);
    // Jitter in 30 of 100 steps: a warning at the default 2 %, none where the task allows half
    // the steps (a median rule) for the action rate alone.
    let bursts = d.join("bursts.mcap");
    robot_log(&bursts, &model, 100, |k, s| {
        if (20..50).contains(&k) {
            s.action = vec![if k % 2 == 0 { 1.0 } else { -1.0 }; 6];
        }
    });
    let log = Log::read(&bursts).unwrap();
    let v = assess(&log, &bursts, &model, &cfg, 2.0).unwrap();
    assert_eq!(v.light, Light::Yellow);
    let (t, _) = task(
        "pointfoot_flat",
        "[safety]\nallowed = { action_rate = 0.5 }\n",
    );
    let median_rule = SafetyConfig::from_task(&t.path, t.safety.as_ref()).unwrap();
    assert_eq!(median_rule.allowed_for("action_rate"), 0.5);
    assert_eq!(median_rule.allowed_for("gravity_deviation"), 0.02);
    let v = assess(&log, &bursts, &model, &median_rule, 2.0).unwrap();
    assert_eq!(v.light, Light::Green, "{v:#?}");
    let c = v.checks.iter().find(|c| c.name == "action_rate").unwrap();
    assert!((c.share - 0.3).abs() < 0.02, "{}", c.share);
    // An operator stop fails the deployment, as the paper prescribes.
    let stopped = d.join("stopped.mcap");
    robot_log(&stopped, &model, 50, |_, _| {});
    let mut log = Log::read(&stopped).unwrap();
    log.events.push(Event {
        t: 0.7,
        kind: EventKind::OperatorStop,
        note: "wobbly".into(),
    });
    let v = assess(&log, &stopped, &model, &cfg, 1.0).unwrap();
    assert_eq!(v.light, Light::Red);
    assert!(
        v.checks[0]
            .detail
            .contains("stopped by the operator at 0.70 s")
    );
}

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
fn the_feedback_text_matches_its_snapshot() {
    // Two robot logs (no physics, so the text is stable): one calm, one with a knee past its limit
    // and jittery actions; the training column from the fixture run.
    let (task, robot, model) = pointfoot();
    let d = dir("snapshot");
    let calm = d.join("calm.mcap");
    robot_log(&calm, &model, 100, |k, s| {
        s.command = [if k < 50 { 0.5 } else { 0.0 }, 0.0, 0.0]
    });
    let bad = d.join("bad.mcap");
    let upper = model.joints.last().unwrap().range[1];
    robot_log(&bad, &model, 100, |k, s| {
        s.command = [0.5, 0.0, 0.0];
        if (40..45).contains(&k) {
            s.joint_pos[0] = upper + 0.3;
        }
        s.action = vec![if k % 2 == 0 { 1.0 } else { -1.0 }; 6];
    });
    let reflection: anybipe_rewards::reflection::Reflection =
        serde_json::from_slice(&std::fs::read(fixture("reward_reflection.json")).unwrap()).unwrap();
    let reward = reference::for_robot("pointfoot").unwrap();
    let eval = evaluate(&Request {
        task: &task,
        robot: &robot,
        policy: None,
        reward: &reward,
        reads: &reads_of("pointfoot"),
        training: Some(&reflection),
        logs: &[calm, bad],
        out: &d,
    })
    .unwrap();
    let text = anybipe_eval::feedback::feedback(&eval);
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/snapshots/evaluation_feedback.md");
    if std::env::var_os("UPDATE_SNAPSHOTS").is_some() {
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(&path, &text).unwrap();
    }
    let want =
        std::fs::read_to_string(&path).expect("snapshot exists (UPDATE_SNAPSHOTS=1 writes it)");
    assert_eq!(
        text, want,
        "the evaluation feedback changed; review and regenerate the snapshot"
    );
    assert_eq!(eval.light(), Light::Red);
}

#[test]
fn every_terrain_type_of_a_grid_task_is_a_scenario() {
    let (task, robot) = task(
        "pointfoot_rough",
        "[twin]\nterrains = [\"all\"]\nschedule = [{ duration_s = 0.5, command = [0.5, 0.0, 0.0] }]\n",
    );
    let cfg = TwinConfig::from_task(&task.path, task.twin.as_ref()).unwrap();
    let names = anybipe_eval::twin::scenarios(&cfg, &task).unwrap();
    assert_eq!(names[0], "flat");
    assert!(
        names.len() >= 4 && names.contains(&"stairs_up".to_string()),
        "{names:?}"
    );
    let (layout_names, n) = layout(&task, &robot);
    let out = dir("terrains");
    let p = out.join("zero.onnx");
    linear_policy(&p, &layout_names, n, |_, _| 0.0);
    let policy = OnnxPolicy::load(&p).unwrap();
    let twin = Twin {
        task: &task,
        robot: &robot,
        config: &cfg,
        policy: &policy,
    };
    let mut starts = Vec::new();
    for s in &names {
        let run = twin.run(s, &out).unwrap();
        let log = Log::read(&run.log).unwrap();
        assert_eq!(log.meta.source, format!("twin:{s}"));
        starts.push((s.clone(), log.sim[0].base_pos));
    }
    // Each scenario starts on its own tile: the robot is placed at different spots of the grid.
    for (i, (a, pa)) in starts.iter().enumerate() {
        for (b, pb) in &starts[i + 1..] {
            assert!(
                (pa[0] - pb[0]).abs() + (pa[1] - pb[1]).abs() > 1.0,
                "{a} and {b} start at the same spot"
            );
        }
    }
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

#[test]
fn a_humanoid_with_a_gait_clock_runs_in_the_twin() {
    // h1 reads a gait clock and no base velocity; under PD alone it falls (README), which SA names.
    let (task, robot) = task("h1_flat", QUIET_TWIN);
    let (names, n) = layout(&task, &robot);
    assert!(
        names.contains(&"gait_sin".to_string())
            && !names.iter().any(|x| x.starts_with("base_lin_vel"))
    );
    let out = dir("h1_zero");
    let p = out.join("zero.onnx");
    linear_policy(&p, &names, n, |_, _| 0.0);
    let policy = OnnxPolicy::load(&p).unwrap();
    let reward = reference::for_robot("h1").unwrap();
    let eval = evaluate(&Request {
        task: &task,
        robot: &robot,
        policy: Some(&policy),
        reward: &reward,
        reads: &reads_of("h1"),
        training: None,
        logs: &[],
        out: &out,
    })
    .unwrap();
    let w = &eval.twin[0];
    assert!(w.estimate.fell && w.estimate.survival_s < 3.0);
    assert_eq!(w.verdict.light, Light::Red);
    assert_eq!(w.verdict.failed().next().unwrap().name, "fall");
    let log = Log::read(&w.log).unwrap();
    assert_eq!(log.meta.joint_names.len(), 10);
    assert!(log.events.iter().any(|e| e.kind == EventKind::Fall));
}

#[test]
fn the_sweep_switches_on_one_difference_at_a_time() {
    let (task, robot) = task(
        "pointfoot_flat",
        "[twin]\nschedule = [{ duration_s = 3.0, command = [1.0, 0.0, 0.0] }]\n",
    );
    let policy = OnnxPolicy::load(&fixture("pointfoot_walk.onnx")).unwrap();
    let reward = reference::for_robot("pointfoot").unwrap();
    let out = dir("sweep");
    let rows = anybipe_eval::sweep::sweep(
        &task,
        &robot,
        &policy,
        &reward,
        &reads_of("pointfoot"),
        &out,
    )
    .unwrap();
    let names: Vec<&str> = rows.iter().map(|r| r.difference.as_str()).collect();
    assert_eq!(names.first(), Some(&"none"));
    assert_eq!(names.last(), Some(&"all"));
    assert!(
        names.contains(&"latency") && names.contains(&"joint order"),
        "{names:?}"
    );
    let get = |n: &str| {
        &rows
            .iter()
            .find(|r| r.difference == n)
            .unwrap()
            .result
            .estimate
    };
    // Matched to training, the policy walks; the joint order alone changes nothing once remapped.
    assert!(!get("none").fell);
    assert_eq!(get("joint order").terms, get("none").terms);
    // With every difference at once it falls (the default twin, as in the test above).
    assert!(get("all").fell);
    let table = anybipe_eval::sweep::table(&rows);
    assert!(table.contains("| none | 3.00 of 3 |"), "{table}");
}
