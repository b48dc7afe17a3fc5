//! The runtime and its supervisor on the twin's world in-process (`--robot sim`), real MuJoCo,
//! real policies, in real time: the fixture policy walks and its log evaluates; a robot that goes
//! silent, a NaN policy, a joint past its soft limit and a start far from the default pose each
//! get the supervisor's answer.
mod common;

use common::{Setup, root};

use anybipe_deploy::sim::{SimRobot, StartPose};
use anybipe_deploy::{DeployConfig, DeployOptions, DeployReport, Fault, Mode, deploy};
use anybipe_eval::evaluation::Assessor;
use anybipe_eval::tracker::{EventKind, Log};
use anybipe_policy::{OnnxPolicy, export_linear};
use std::path::{Path, PathBuf};

fn out(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("anybipe-deploy-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A quick supervisor: short damping and ramp, so that a test runs in seconds.
fn quick() -> DeployConfig {
    DeployConfig {
        damping_s: 0.2,
        ramp_s: 0.6,
        ..DeployConfig::default()
    }
}

fn setup() -> Setup {
    common::setup("tasks/pointfoot_flat.toml")
}

fn run(
    s: &Setup,
    policy: &OnnxPolicy,
    robot: &mut SimRobot,
    cfg: &DeployConfig,
    seconds: f64,
    dir: &Path,
) -> DeployReport {
    common::run(
        s,
        policy,
        robot,
        cfg,
        seconds,
        [1.0, 0.0, 0.0],
        dir.join("run.mcap"),
    )
}

fn fixture_policy() -> OnnxPolicy {
    OnnxPolicy::load(
        &root().join("crates/module3_evaluation/eval/tests/fixtures/pointfoot_walk.onnx"),
    )
    .unwrap()
}

/// A linear policy `actions = obs W + b` of the task's layout.
fn linear(s: &Setup, dir: &Path, bias: Vec<f32>, weight: f32) -> OnnxPolicy {
    let layout = anybipe_sim::ObsLayout::new(&s.task, &s.model);
    let n = layout.policy.len();
    let path = dir.join("linear.onnx");
    let w = vec![weight; n * bias.len()];
    export_linear(&path, &layout.policy, n, &w, &bias).unwrap();
    OnnxPolicy::load(&path).unwrap()
}

fn modes(r: &DeployReport) -> Vec<Mode> {
    r.transitions.iter().map(|t| t.to).collect()
}

#[test]
fn the_fixture_policy_walks_on_the_sim_robot_and_its_log_evaluates() {
    let s = setup();
    let dir = out("walk");
    let mut robot = SimRobot::new(&s.task, &s.robot_cfg, &s.twin, &StartPose::Default).unwrap();
    let r = run(&s, &fixture_policy(), &mut robot, &quick(), 5.0, &dir);
    assert_eq!(
        modes(&r),
        [Mode::Damping, Mode::Ramp, Mode::Policy, Mode::Stopped]
    );
    assert!(r.fault.is_none(), "{:?}", r.fault);
    assert!(r.steps > 200, "{} steps", r.steps);
    assert!(r.inference.median > 0.0);
    // The log is the state tracker's: events say how it went, and F and SA evaluate it.
    let log = Log::read(&r.log).unwrap();
    let kinds: Vec<EventKind> = log.events.iter().map(|e| e.kind).collect();
    assert!(kinds.contains(&EventKind::Start) && kinds.last() == Some(&EventKind::End));
    let reward = anybipe_rewards::reference::for_robot("pointfoot").unwrap();
    let reads = anybipe_candidates::reads::fields_read(
        anybipe_rewards::reference::source_for_robot("pointfoot").unwrap(),
    )
    .unwrap();
    let a = Assessor::new(&s.task, &s.robot_cfg).unwrap();
    let w = a.world(&r.log, None, &reward, &reads).unwrap();
    assert!(!w.estimate.fell, "{:?}", w.verdict);
    assert!(w.estimate.survival_s > 4.5, "{}", w.estimate.survival_s);
    let fwd = w
        .estimate
        .figures
        .iter()
        .find(|f| f.name == anybipe_runfiles::evaluation::FORWARD_FIGURE)
        .expect("forward tracking is measured");
    assert!(fwd.value > 0.2, "the policy moves forward: {fwd:?}");
}

#[test]
fn a_robot_that_goes_silent_is_damped_within_the_watchdog() {
    let s = setup();
    let dir = out("silent");
    let mut robot = SimRobot::new(&s.task, &s.robot_cfg, &s.twin, &StartPose::Default).unwrap();
    // Silent after about 1.5 s of 50 Hz states: during the policy.
    robot.go_silent_after(75);
    let cfg = quick();
    let r = run(&s, &fixture_policy(), &mut robot, &cfg, 5.0, &dir);
    match &r.fault {
        Some(Fault::StaleState { age_s, limit_s }) => {
            // At the first step past the watchdog.
            assert!(
                *age_s > *limit_s && *age_s <= limit_s + r.period_s + 1e-9,
                "{age_s}"
            );
        }
        other => panic!("expected a stale-state stop, got {other:?}"),
    }
    let stop = r.transitions.last().unwrap();
    assert_eq!(stop.to, Mode::Stopped);
    // 75 states (1.5 s at 50 Hz) and the watchdog's 0.1 s.
    assert!(stop.t < 1.7, "stopped at {}", stop.t);
    let log = Log::read(&r.log).unwrap();
    assert!(
        log.events
            .iter()
            .any(|e| e.kind == EventKind::Mode && e.note.contains("stale state")),
        "{:?}",
        log.events
    );
}

#[test]
fn a_policy_that_outputs_nan_means_damping() {
    let s = setup();
    let dir = out("nan");
    let policy = common::nan_policy(&s.task, &s.model, &dir);
    let mut robot = SimRobot::new(&s.task, &s.robot_cfg, &s.twin, &StartPose::Default).unwrap();
    let r = run(&s, &policy, &mut robot, &quick(), 3.0, &dir);
    assert!(
        matches!(&r.fault, Some(Fault::NonFiniteAction { .. })),
        "{:?}",
        r.fault
    );
    assert_eq!(
        modes(&r),
        [Mode::Damping, Mode::Ramp, Mode::Policy, Mode::Stopped]
    );
    // It stopped at the policy's first step.
    let (p, stop) = (&r.transitions[2], &r.transitions[3]);
    assert!(stop.t - p.t < 0.05, "{} .. {}", p.t, stop.t);
}

#[test]
fn a_joint_driven_past_its_soft_limit_stops_the_robot() {
    let s = setup();
    let dir = out("limit");
    let n = s.model.joints.len();
    // Every action at +5 (targets far up each range), soft limits at half the range.
    let policy = linear(&s, &dir, vec![5.0; n], 0.0);
    let cfg = DeployConfig {
        soft_limit: 0.5,
        ..quick()
    };
    let mut robot = SimRobot::new(&s.task, &s.robot_cfg, &s.twin, &StartPose::Default).unwrap();
    let r = run(&s, &policy, &mut robot, &cfg, 4.0, &dir);
    match &r.fault {
        Some(f @ Fault::SoftLimit { q, lo, hi, .. }) => {
            assert!(*q < *lo || *q > *hi);
            assert!(f.to_string().contains("past its soft limits"));
        }
        other => panic!("expected a soft-limit stop, got {other:?}"),
    }
}

#[test]
fn starting_far_from_the_default_pose_the_ramp_bounds_every_target_step() {
    let s = setup();
    let dir = out("ramp");
    let cfg = DeployConfig {
        ramp_s: 0.2,
        ramp_max_step: 0.01,
        ..quick()
    };
    let mut robot = SimRobot::new(
        &s.task,
        &s.robot_cfg,
        &s.twin,
        &StartPose::offset(&s.model, 0.4),
    )
    .unwrap();
    let r = run(&s, &fixture_policy(), &mut robot, &cfg, 2.5, &dir);
    // 0.4 rad at 0.01 rad a step: the bound, not the 0.2 s ramp, sets the pace.
    assert!(
        r.largest_ramp_step <= 0.01 + 1e-12 && r.largest_ramp_step > 0.009,
        "{}",
        r.largest_ramp_step
    );
    let ramp = r.transitions.iter().find(|t| t.to == Mode::Ramp).unwrap().t;
    let policy = r
        .transitions
        .iter()
        .find(|t| t.to == Mode::Policy)
        .unwrap()
        .t;
    assert!(
        policy - ramp >= 40.0 * r.period_s - 1e-6,
        "{}",
        policy - ramp
    );
}

#[test]
fn an_operator_stop_file_means_damping_and_an_operator_stop_in_the_log() {
    let s = setup();
    let dir = out("stop");
    std::fs::write(dir.join("STOP"), b"").unwrap();
    let mut robot = SimRobot::new(&s.task, &s.robot_cfg, &s.twin, &StartPose::Default).unwrap();
    let r = run(&s, &fixture_policy(), &mut robot, &quick(), 3.0, &dir);
    assert!(matches!(&r.fault, Some(Fault::OperatorStop { .. })));
    let log = Log::read(&r.log).unwrap();
    assert!(log.operator_stopped());
}

#[test]
fn keys_drive_the_command_and_a_keyboard_that_goes_silent_means_damping() {
    use std::io::Write;
    let s = setup();
    let dir = out("keyboard");
    let mut robot = SimRobot::new(&s.task, &s.robot_cfg, &s.twin, &StartPose::Default).unwrap();
    let (r, mut w) = std::io::pipe().unwrap();
    let live =
        anybipe_deploy::commands::keyboard(r, anybipe_deploy::commands::Ranges::of(&s.task), 0.1);
    // An operator: three presses forward before the policy starts, then the keyboard's input
    // closes 2.5 s after the start (the ramp of `quick` ends at about 0.8 s).
    let operator = std::thread::spawn(move || {
        w.write_all(b"www").unwrap();
        std::thread::sleep(std::time::Duration::from_millis(2500));
        drop(w);
    });
    let opts = DeployOptions {
        duration_s: 10.0,
        commands: anybipe_deploy::Commands::Live(live),
        log: dir.join("run.mcap"),
        stop_file: None,
        estimator_alpha: s.twin.estimator_alpha,
        policy: None,
        operator: None,
    };
    let r = deploy(
        &s.task,
        &s.model,
        &fixture_policy(),
        &mut robot,
        &quick(),
        &opts,
    )
    .unwrap();
    operator.join().unwrap();
    assert_eq!(
        modes(&r),
        [Mode::Damping, Mode::Ramp, Mode::Policy, Mode::Stopped]
    );
    let stop = r.transitions.last().unwrap();
    assert!(
        matches!(&r.fault, Some(Fault::CommandLost { source, .. }) if source == "keyboard"),
        "{:?}",
        r.fault
    );
    // Stopped when the input closed (within a few control periods), not at the planned end.
    assert!((2.4..3.0).contains(&stop.t), "stopped at {:.3} s", stop.t);
    // The policy ran with the keys' command, and the log says so; its last event names the cause.
    let log = Log::read(&r.log).unwrap();
    let driven: Vec<_> = log.steps.iter().filter(|st| st.command[0] != 0.0).collect();
    assert!(driven.len() > 50, "{} steps with a command", driven.len());
    assert!(
        driven
            .iter()
            .all(|st| (st.command[0] - 0.3).abs() < 1e-9 && st.command[1] == 0.0),
        "{:?}",
        driven[0].command
    );
    let last = log.events.last().unwrap();
    assert!(
        last.note.contains("keyboard command source went silent"),
        "{}",
        last.note
    );
}
