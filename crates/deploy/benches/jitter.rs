//! The control loop's timing on both backends, in alternating rounds: the wake-up jitter against
//! each step's planned start (median, p99, max), missed deadlines, and the policy's inference
//! time as a share of the control period. `--robot sim` runs the fixture point-foot policy in the
//! twin's world; `unitree` runs an h1 actor of rsl_rl's default size (512-256-128, small weights:
//! it holds the default pose) against the stand-in robot on Unitree's Python SDK over DDS on
//! loopback.
//!
//! `cargo bench -p anybipe-deploy --bench jitter [-- SECONDS ROUNDS]` (default 10 s, 3 rounds).
#[path = "../tests/common/mod.rs"]
mod common;

use common::standin;
use common::{Setup, root, setup};

use anybipe_deploy::runtime::Spread;
use anybipe_deploy::sim::{SimRobot, StartPose};
use anybipe_deploy::unitree::robot::{UnitreeConfig, UnitreeRobot};
use anybipe_deploy::{DeployConfig, DeployReport, Robot};
use anybipe_policy::{ActorExport, OnnxActivation, OnnxPolicy, export_actor};
use std::path::{Path, PathBuf};

/// An actor of rsl_rl's default hidden sizes with small deterministic weights.
fn actor(s: &Setup, dir: &Path) -> OnnxPolicy {
    let layout = anybipe_sim::ObsLayout::new(&s.task, &s.model);
    let sizes = [layout.policy.len(), 512, 256, 128, s.model.joints.len()];
    let n: usize = sizes.windows(2).map(|w| w[0] * w[1] + w[1]).sum();
    let params: Vec<f32> = (0..n)
        .map(|i| 1e-3 * ((i as f32 * 0.618_034).fract() - 0.5))
        .collect();
    let path = dir.join("actor.onnx");
    export_actor(
        &path,
        &ActorExport {
            sizes: &sizes,
            activation: OnnxActivation::Elu,
            params: &params,
            obs_mean: &vec![0.0; sizes[0]],
            obs_std: &vec![1.0; sizes[0]],
            eps: 1e-8,
            obs_clip: None,
            input_names_doc: &layout.policy,
        },
    )
    .unwrap();
    OnnxPolicy::load(&path).unwrap()
}

/// A short deployment that the supervisor must not stop.
fn run(
    s: &Setup,
    policy: &OnnxPolicy,
    robot: &mut dyn Robot,
    seconds: f64,
    log: PathBuf,
) -> DeployReport {
    let cfg = DeployConfig {
        damping_s: 0.2,
        ramp_s: 0.6,
        wait_s: 15.0,
        ..DeployConfig::default()
    };
    let r = common::run(s, policy, robot, &cfg, seconds, [0.5, 0.0, 0.0], log);
    assert!(r.fault.is_none(), "the run was stopped: {:?}", r.fault);
    r
}

fn main() {
    let args: Vec<f64> = std::env::args()
        .skip(1)
        .filter_map(|a| a.parse().ok())
        .collect();
    let seconds = args.first().copied().unwrap_or(10.0);
    let rounds = args.get(1).copied().unwrap_or(3.0) as usize;
    let dir = std::env::temp_dir().join(format!("anybipe-jitter-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|c| {
            c.lines()
                .find(|l| l.starts_with("model name"))
                .map(|l| l.split(':').nth(1).unwrap_or("").trim().to_string())
        })
        .unwrap_or_default();
    println!(
        "deploy jitter: {rounds} alternating rounds of {seconds} s per backend; CPU {cpu}, {} cores",
        std::thread::available_parallelism().map_or(0, |n| n.get())
    );
    let pf = setup("tasks/pointfoot_flat.toml");
    let walk = OnnxPolicy::load(
        &root().join("crates/module3_evaluation/eval/tests/fixtures/pointfoot_walk.onnx"),
    )
    .unwrap();
    let h1 = setup("tasks/h1_flat.toml");
    let h1_actor = actor(&h1, &dir);
    let mut rows: Vec<(&str, Vec<DeployReport>)> = vec![
        ("sim (pointfoot)", vec![]),
        ("unitree stand-in (h1)", vec![]),
    ];
    for round in 0..rounds {
        let mut robot =
            SimRobot::new(&pf.task, &pf.robot_cfg, &pf.twin, &StartPose::Default).unwrap();
        let r = run(
            &pf,
            &walk,
            &mut robot,
            seconds,
            dir.join(format!("sim{round}.mcap")),
        );
        rows[0].1.push(r);
        let domain = 48;
        let standin = standin::StandIn::start(
            standin::Impl::Python,
            "robots/h1/robot.toml",
            domain,
            seconds + 60.0,
            &[],
            &dir,
        );
        let joints: Vec<String> = h1.model.joints.iter().map(|j| j.name.clone()).collect();
        let (ucfg, slots, modes) =
            UnitreeConfig::from_robot(&h1.robot_cfg.path, h1.robot_cfg.unitree.as_ref(), &joints)
                .unwrap();
        let mut robot = UnitreeRobot::open(&ucfg, slots, modes, domain, "lo", false).unwrap();
        let r = run(
            &h1,
            &h1_actor,
            &mut robot,
            seconds,
            dir.join(format!("unitree{round}.mcap")),
        );
        drop(robot);
        let seen = standin.stop();
        assert_eq!(
            seen["rejected"], 0,
            "the stand-in rejected commands: {seen}"
        );
        rows[1].1.push(r);
    }
    println!(
        "{:<24} {:>6} {:>28} {:>8} {:>24} {:>10}",
        "backend",
        "period",
        "jitter med / p99 / max (ms)",
        "missed",
        "inference med / max (ms)",
        "inf/period"
    );
    for (name, rs) in &rows {
        let period = rs[0].period_s;
        let m = |f: &dyn Fn(&DeployReport) -> f64| Spread::of(rs.iter().map(f).collect()).median;
        let (jm, jp, jx) = (
            m(&|r| r.jitter.median),
            m(&|r| r.jitter.p99),
            m(&|r| r.jitter.max),
        );
        let (im, ix) = (m(&|r| r.inference.median), m(&|r| r.inference.max));
        let missed: usize = rs.iter().map(|r| r.missed_deadlines).sum();
        let steps: usize = rs.iter().map(|r| r.steps).sum();
        println!(
            "{name:<24} {:>4.0}ms {:>10.3} / {:.3} / {:.3} {:>4} of {steps} {:>10.3} / {:.3} {:>9.4}",
            period * 1e3,
            jm * 1e3,
            jp * 1e3,
            jx * 1e3,
            missed,
            im * 1e3,
            ix * 1e3,
            im / period
        );
    }
    println!(
        "(medians over the rounds of each round's figure; inf/period: median inference over the control period)"
    );
}
