//! `--robot unitree` against the stand-in robots over DDS on loopback: both message families, the
//! CRC the robot checks, a robot that goes silent, two robots on one domain, a NaN policy, a soft
//! limit and the ramp. Every scenario runs against both stand-ins (`common::standin::Impl`): the
//! one on Unitree's own Python SDK (CycloneDDS 11) and MuJoCo (`scripts/unitree_standin.py`,
//! module `unitree_python_sdk`), and the C one on CycloneDDS 0.10.2, the DDS the robots run
//! (`scripts/cyclonedds_standin/`, module `unitree_cyclonedds_0_10`). Each test has its own DDS
//! domain. The stand-ins are set up by `scripts/setup-unitree-standin.sh` and
//! `scripts/setup-cyclonedds-standin.sh`; a test fails, never skips, when one cannot start.
mod common;

use common::standin::{Impl, StandIn};
use common::{Setup, setup};

use anybipe_deploy::unitree::dds::Link;
use anybipe_deploy::unitree::msgs::{GO_LOW_CMD, GO_LOW_STATE, go};
use anybipe_deploy::unitree::robot::{UnitreeConfig, UnitreeRobot};
use anybipe_deploy::unitree::wire::{crc32, to_cdr};
use anybipe_deploy::{DeployConfig, DeployReport, Fault, Mode};
use anybipe_eval::evaluation::Assessor;
use anybipe_eval::tracker::{EventKind, Log};
use anybipe_policy::{OnnxPolicy, export_linear};
use std::path::{Path, PathBuf};
use std::time::Duration;

fn out(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("anybipe-unitree-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A policy `actions = obs W + b` of the task's layout (zero: hold the default pose).
fn linear(s: &Setup, dir: &Path, bias: f32) -> OnnxPolicy {
    let layout = anybipe_sim::ObsLayout::new(&s.task, &s.model);
    let (n, m) = (layout.policy.len(), s.model.joints.len());
    let path = dir.join("linear.onnx");
    export_linear(&path, &layout.policy, n, &vec![0.0; n * m], &vec![bias; m]).unwrap();
    OnnxPolicy::load(&path).unwrap()
}

fn quick() -> DeployConfig {
    DeployConfig {
        damping_s: 0.2,
        ramp_s: 0.6,
        // The stand-in's first state can take a few seconds of DDS discovery.
        wait_s: 15.0,
        ..DeployConfig::default()
    }
}

fn robot(s: &Setup, domain: u16) -> UnitreeRobot {
    let joints: Vec<String> = s.model.joints.iter().map(|j| j.name.clone()).collect();
    let (cfg, slots, modes) =
        UnitreeConfig::from_robot(&s.robot_cfg.path, s.robot_cfg.unitree.as_ref(), &joints)
            .unwrap();
    UnitreeRobot::open(&cfg, slots, modes, domain, "lo", false).unwrap()
}

fn run(
    s: &Setup,
    policy: &OnnxPolicy,
    robot: &mut UnitreeRobot,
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
        [0.0, 0.0, 0.0],
        dir.join("run.mcap"),
    )
}

fn h1_over_unitree_go_messages_runs_logs_and_ends_in_damping(which: Impl, domain: u16) {
    let s = setup("tasks/h1_flat.toml");
    let dir = out(&format!("go-{domain}"));
    let standin = StandIn::start(which, "robots/h1/robot.toml", domain, 30.0, &[], &dir);
    let mut r = robot(&s, domain);
    let rep = run(&s, &linear(&s, &dir, 0.0), &mut r, &quick(), 4.0, &dir);
    drop(r);
    assert_eq!(
        rep.transitions.iter().map(|t| t.to).collect::<Vec<_>>(),
        [Mode::Damping, Mode::Ramp, Mode::Policy, Mode::Stopped],
        "{:?}",
        rep.fault
    );
    assert!(rep.fault.is_none());
    let seen = standin.stop();
    // Every command passed the robot's CRC check, with the robot file's mode bytes; the last
    // ones were damping.
    assert_eq!(seen["rejected"], 0, "{seen}");
    assert!(seen["accepted"].as_u64().unwrap() > 100, "{seen}");
    assert_eq!(
        seen["modes"],
        serde_json::json!([10, 10, 10, 10, 1, 10, 10, 10, 10, 1])
    );
    assert!(seen["last_kp"].as_array().unwrap().iter().all(|k| k == 0.0));
    assert!(seen["max_kp"].as_f64().unwrap() >= 150.0);
    // The log is the state tracker's and F and SA read it.
    let log = Log::read(&rep.log).unwrap();
    assert_eq!(log.events.last().map(|e| e.kind), Some(EventKind::End));
    let reward = anybipe_rewards::reference::for_robot("h1").unwrap();
    let reads = anybipe_candidates::reads::fields_read(
        anybipe_rewards::reference::source_for_robot("h1").unwrap(),
    )
    .unwrap();
    let a = Assessor::new(&s.task, &s.robot_cfg).unwrap();
    let w = a.world(&rep.log, None, &reward, &reads).unwrap();
    assert!(w.estimate.steps > 150, "{}", w.estimate.steps);
}

fn humanoid12_over_unitree_hg_messages_copies_the_machine_mode(which: Impl, domain: u16) {
    let s = setup("tasks/humanoid12_flat.toml");
    let dir = out(&format!("hg-{domain}"));
    let standin = StandIn::start(
        which,
        "robots/humanoid12/robot.toml",
        domain,
        30.0,
        &[],
        &dir,
    );
    let mut r = robot(&s, domain);
    let rep = run(&s, &linear(&s, &dir, 0.0), &mut r, &quick(), 3.0, &dir);
    drop(r);
    assert!(rep.fault.is_none(), "{:?}", rep.fault);
    let seen = standin.stop();
    assert_eq!(seen["rejected"], 0, "{seen}");
    assert!(seen["accepted"].as_u64().unwrap() > 50, "{seen}");
    // The stand-in's LowState says mode_machine 5; every command must carry it back.
    assert_eq!(seen["mode_machine"], 5, "{seen}");
    assert!(seen["modes"].as_array().unwrap().iter().all(|m| m == 1));
}

fn the_stand_in_rejects_a_command_with_a_wrong_crc(which: Impl, domain: u16) {
    let dir = out(&format!("crc-{domain}"));
    let standin = StandIn::start(which, "robots/h1/robot.toml", domain, 30.0, &[], &dir);
    let mut link = Link::open(domain, "lo", GO_LOW_STATE, GO_LOW_CMD).unwrap();
    // Wait for the robot's state (discovery), then send commands whose CRC is off by one.
    for _ in 0..1500 {
        if link.newest().is_some() {
            break;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    let mut m = go::LowCmd {
        head: [0xFE, 0xEF],
        level_flag: 0xFF,
        ..Default::default()
    };
    m.crc = crc32(&m).wrapping_add(1);
    for _ in 0..100 {
        link.send(to_cdr(&m)).unwrap();
        std::thread::sleep(Duration::from_millis(10));
    }
    let seen = standin.stop();
    assert!(seen["rejected"].as_u64().unwrap() > 50, "{seen}");
    assert_eq!(seen["accepted"], 0, "{seen}");
}

fn a_robot_that_stops_publishing_is_damped_within_the_watchdog(which: Impl, domain: u16) {
    let s = setup("tasks/h1_flat.toml");
    let dir = out(&format!("silent-{domain}"));
    // Silent from 6 s on: after discovery, the damping and the ramp.
    let standin = StandIn::start(
        which,
        "robots/h1/robot.toml",
        domain,
        30.0,
        &["--silent-after", "6"],
        &dir,
    );
    let mut r = robot(&s, domain);
    let rep = run(&s, &linear(&s, &dir, 0.0), &mut r, &quick(), 20.0, &dir);
    drop(r);
    match &rep.fault {
        Some(Fault::StaleState { age_s, limit_s }) => {
            assert!(*age_s > *limit_s && *age_s <= limit_s + rep.period_s + 1e-9);
        }
        other => panic!("expected a stale-state stop, got {other:?}"),
    }
    let seen = standin.stop();
    assert!(
        seen["last_kp"].as_array().unwrap().iter().all(|k| k == 0.0),
        "{seen}"
    );
}

/// Three runs, on domains `domain`, `domain + 1` and `domain + 2`.
fn nan_a_soft_limit_and_a_far_start_get_the_supervisors_answer_on_the_robot(
    which: Impl,
    domain: u16,
) {
    let s = setup("tasks/h1_flat.toml");
    // Far from the default pose: the ramp's steps stay within ramp_max_step.
    let dir = out(&format!("far-{domain}"));
    let standin = StandIn::start(
        which,
        "robots/h1/robot.toml",
        domain,
        30.0,
        &["--start-offset", "0.4"],
        &dir,
    );
    let cfg = DeployConfig {
        ramp_s: 0.2,
        ramp_max_step: 0.01,
        ..quick()
    };
    let mut r = robot(&s, domain);
    let rep = run(&s, &linear(&s, &dir, 0.0), &mut r, &cfg, 3.0, &dir);
    drop(r);
    drop(standin);
    assert!(
        rep.largest_ramp_step <= 0.01 + 1e-12 && rep.largest_ramp_step > 0.009,
        "{}",
        rep.largest_ramp_step
    );
    // A policy that drives every joint to the top of its range past soft limits at half of it.
    let dir = out(&format!("limit-{domain}"));
    let standin = StandIn::start(which, "robots/h1/robot.toml", domain + 1, 30.0, &[], &dir);
    let cfg = DeployConfig {
        soft_limit: 0.5,
        ..quick()
    };
    let mut r = robot(&s, domain + 1);
    let rep = run(&s, &linear(&s, &dir, 5.0), &mut r, &cfg, 6.0, &dir);
    drop(r);
    drop(standin);
    assert!(
        matches!(&rep.fault, Some(Fault::SoftLimit { .. })),
        "{:?}",
        rep.fault
    );
    // A policy whose output is NaN: its normaliser divides by the smallest f32, so gravity's z
    // and the command's forward part become -inf and +inf and their sum NaN.
    let dir = out(&format!("nan-{domain}"));
    let standin = StandIn::start(which, "robots/h1/robot.toml", domain + 2, 30.0, &[], &dir);
    let mut r = robot(&s, domain + 2);
    let policy = common::nan_policy(&s.task, &s.model, &dir);
    let rep = common::run(
        &s,
        &policy,
        &mut r,
        &quick(),
        4.0,
        [1.0, 0.0, 0.0],
        dir.join("run.mcap"),
    );
    drop(r);
    let seen = standin.stop();
    assert!(
        matches!(&rep.fault, Some(Fault::NonFiniteAction { .. })),
        "{:?}",
        rep.fault
    );
    assert!(
        seen["last_kp"].as_array().unwrap().iter().all(|k| k == 0.0),
        "{seen}"
    );
}

/// Two stand-ins on one domain, as when a second robot is switched on by mistake: every
/// Unitree robot publishes `rt/lowstate` on domain 0.
fn two_standins(which: Impl, domain: u16, dir: &Path) -> (StandIn, StandIn) {
    let (a, b) = (dir.join("a"), dir.join("b"));
    std::fs::create_dir_all(&a).unwrap();
    std::fs::create_dir_all(&b).unwrap();
    (
        StandIn::start(which, "robots/h1/robot.toml", domain, 30.0, &[], &a),
        StandIn::start(which, "robots/h1/robot.toml", domain, 30.0, &[], &b),
    )
}

fn two_robots_on_one_domain_are_refused_before_any_command_naming_both_writers(
    which: Impl,
    domain: u16,
) {
    let s = setup("tasks/h1_flat.toml");
    let dir = out(&format!("two-{domain}"));
    let (a, b) = two_standins(which, domain, &dir);
    // Both up and publishing before the deploy joins (the Python ones take a moment to start).
    std::thread::sleep(Duration::from_secs(3));
    let mut r = robot(&s, domain);
    let opts = anybipe_deploy::DeployOptions {
        duration_s: 5.0,
        commands: anybipe_deploy::Commands::Schedule(s.twin.schedule_or([0.0; 3])),
        log: dir.join("run.mcap"),
        stop_file: None,
        estimator_alpha: s.twin.estimator_alpha,
        policy: None,
        operator: None,
    };
    let e = anybipe_deploy::deploy(
        &s.task,
        &s.model,
        &linear(&s, &dir, 0.0),
        &mut r,
        &quick(),
        &opts,
    )
    .expect_err("two robots answer on the domain");
    drop(r);
    let msg = e.to_string();
    assert!(
        msg.contains("2 writers of rt/lowstate") && msg.contains("nothing was sent"),
        "{msg}"
    );
    // The writers are named by their GUIDs (12-byte prefix . 4-byte entity id, in hex).
    assert!(msg.matches('.').count() >= 2, "{msg}");
    for seen in [a.stop(), b.stop()] {
        assert_eq!(seen["accepted"], 0, "a command reached a robot: {seen}");
    }
}

fn a_second_robot_that_appears_mid_run_stops_the_first_in_damping_at_once(
    which: Impl,
    domain: u16,
) {
    let s = setup("tasks/h1_flat.toml");
    let dir = out(&format!("second-{domain}"));
    let first = StandIn::start(which, "robots/h1/robot.toml", domain, 30.0, &[], &dir);
    let mut r = robot(&s, domain);
    // The second one starts once the first is driven (discovery, damping, ramp: a few s).
    let late_dir = dir.join("late");
    std::fs::create_dir_all(&late_dir).unwrap();
    let late = std::thread::spawn(move || {
        std::thread::sleep(Duration::from_secs(5));
        StandIn::start(which, "robots/h1/robot.toml", domain, 30.0, &[], &late_dir)
    });
    let rep = run(&s, &linear(&s, &dir, 0.0), &mut r, &quick(), 20.0, &dir);
    drop(r);
    let second = late.join().unwrap();
    match &rep.fault {
        Some(Fault::StateSources { cause }) => {
            assert!(cause.contains("2 writers of rt/lowstate"), "{cause}")
        }
        other => panic!("expected a stop on two state writers, got {other:?}"),
    }
    // Stopped soon after the second robot appeared, and the robot was left in damping. The
    // second stand-in is spawned about 5 s in, and its writer is matched within 30 ms; the
    // link keeps every state between two polls, so its samples are seen at once (with one kept,
    // a second writer whose samples always came just before the first's went unseen for the
    // whole run: 2 of 7 quiet runs). The bound leaves 7 s for a stand-in starting on loaded cores.
    let stop = rep.transitions.last().unwrap();
    assert_eq!(stop.to, Mode::Stopped);
    eprintln!(
        "{which:?}: stopped on the second writer {:.2} s into the run",
        stop.t
    );
    assert!(stop.t < 12.0, "{:?}", rep.transitions);
    let seen = first.stop();
    assert!(
        seen["last_kp"].as_array().unwrap().iter().all(|k| k == 0.0),
        "{seen}"
    );
    drop(second);
    // The log says why.
    let log = Log::read(&rep.log).unwrap();
    assert!(
        log.events
            .iter()
            .any(|e| e.note.contains("not one robot's state")),
        "{:?}",
        log.events
    );
}

/// One test per scenario above against the stand-in `which`, each on its own DDS domain.
macro_rules! scenarios {
    ($(#[$doc:meta])* $module:ident, $which:expr, [$($scenario:ident = $domain:literal),* $(,)?]) => {
        $(#[$doc])*
        mod $module {
            use super::*;
            $(
                #[test]
                fn $scenario() {
                    super::$scenario($which, $domain);
                }
            )*
        }
    };
}

scenarios!(
    /// The scenarios against the stand-in on Unitree's own Python SDK (CycloneDDS 11) and MuJoCo.
    unitree_python_sdk,
    Impl::Python,
    [
        h1_over_unitree_go_messages_runs_logs_and_ends_in_damping = 41,
        humanoid12_over_unitree_hg_messages_copies_the_machine_mode = 42,
        the_stand_in_rejects_a_command_with_a_wrong_crc = 43,
        a_robot_that_stops_publishing_is_damped_within_the_watchdog = 44,
        nan_a_soft_limit_and_a_far_start_get_the_supervisors_answer_on_the_robot = 45,
        two_robots_on_one_domain_are_refused_before_any_command_naming_both_writers = 51,
        a_second_robot_that_appears_mid_run_stops_the_first_in_damping_at_once = 52,
    ]
);

scenarios!(
    /// The same scenarios against the C stand-in on CycloneDDS 0.10.2, the DDS Unitree's SDK2
    /// ships (two C stand-ins where a scenario has two robots).
    unitree_cyclonedds_0_10,
    Impl::Cyclone010,
    [
        h1_over_unitree_go_messages_runs_logs_and_ends_in_damping = 61,
        humanoid12_over_unitree_hg_messages_copies_the_machine_mode = 62,
        the_stand_in_rejects_a_command_with_a_wrong_crc = 63,
        a_robot_that_stops_publishing_is_damped_within_the_watchdog = 64,
        nan_a_soft_limit_and_a_far_start_get_the_supervisors_answer_on_the_robot = 65,
        two_robots_on_one_domain_are_refused_before_any_command_naming_both_writers = 71,
        a_second_robot_that_appears_mid_run_stops_the_first_in_damping_at_once = 72,
    ]
);
