//! The twin on real MuJoCo worlds: a trained policy walks in a mild twin, the default one shows the
//! sim-to-real gap, joints are remapped by name, a policy that does not fit and bad
//! `[twin]`/`[mapping]` keys are refused by name, every terrain type is a scenario, a humanoid with
//! a gait clock runs, the sweep switches one difference at a time.
mod common;
use anybipe_eval::config::SafetyConfig;
use anybipe_eval::evaluation::{EvaluationFiles, Request, evaluate};
use anybipe_eval::mapping::Mapping;
use anybipe_eval::twin::Twin;
use anybipe_eval::{EventKind, Log, TwinConfig};
use anybipe_policy::{OnnxPolicy, export_linear};
use anybipe_rewards::reference;
use anybipe_runfiles::evaluation::{Evaluation, Light};
use anybipe_sim::{RobotConfig, RobotModel, TaskConfig, Terrain};
use common::*;
use std::path::Path;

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
