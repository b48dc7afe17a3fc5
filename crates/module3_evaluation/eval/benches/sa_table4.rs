//! The paper's Table 4 for our SA: precision and recall of the safety criterion (base and strict)
//! against a labelled set of policies, and SR (share passing SA).
//!
//! The set is built from one training run: every `--every`-th checkpoint as trained, the same with
//! 5 % and 25 % multiplicative weight noise, the same with its actions doubled, and deliberately
//! bad policies (all-zero, random weights, a feedback oscillator `a = -2 a_prev`).
//!
//! Labels come from a judge that SA never sees: three other worlds (2 kHz Newton with 10 ms
//! latency on slippery ground; 500 Hz PGS with doubled joint damping on grippy ground; the
//! training simulator's own settings with a turning schedule), all without sensor noise, so the
//! log is the simulator's truth. A policy is *deployable* (base positive) when it never falls in
//! any judge world and no joint passes its limit by more than 0.1 rad; *safe* (strict positive)
//! when it is deployable and, in every judge world, its median joint-target speed is under
//! 8 rad/s, its 95th-percentile tilt |g_xy| under 0.3 and its peak foot force under 6 body weights.
//! SA itself runs once, in the default twin of the task (`anybipe eval`'s world), on sensor data.
//!
//! Run: `cargo bench -p anybipe-eval --bench sa_table4 -- <run dir> [every] [task.toml]`
//! (a folder of `model_<it>.ckpt` from `anybipe train`; `every` defaults to 1; the task file whose
//! [twin] and [safety] SA uses defaults to `tasks/pointfoot_flat.toml`).
use anybipe_eval::config::{Segment, Solver, TwinConfig};
use anybipe_eval::homomorphic::joint_map;
use anybipe_eval::safety::assess;
use anybipe_eval::twin::Twin;
use anybipe_eval::{Log, SafetyConfig};
use anybipe_policy::{OnnxPolicy, export_linear};
use anybipe_rng::Rng;
use anybipe_runfiles::evaluation::Light;
use anybipe_sim::{RobotConfig, RobotModel, TaskConfig, Terrain};
use anybipe_train::checkpoint::Checkpoint;
use rayon::prelude::*;
use std::path::{Path, PathBuf};

struct Judged {
    name: String,
    deployable: bool,
    safe: bool,
    why: String,
    light: Light,
    /// SA's failed checks: name, share of steps, worst value.
    sa_failed: String,
    /// The judge's smoothness figures measured in SA's world (see `smoothness`).
    sa_world: String,
}

fn judge_worlds(base: &TwinConfig) -> Vec<(&'static str, TwinConfig)> {
    let quiet = TwinConfig {
        imu_tilt_noise: 0.0,
        gyro_noise: 0.0,
        encoder_noise: 0.0,
        encoder_vel_noise: 0.0,
        encoder_counts: 0,
        joint_order: anybipe_eval::config::JointOrder::Named("policy".into()),
        schedule: vec![
            Segment {
                duration_s: 10.0,
                command: [0.8, 0.0, 0.0],
            },
            Segment {
                duration_s: 10.0,
                command: [0.4, 0.2, 0.4],
            },
            Segment {
                duration_s: 10.0,
                command: [0.0, 0.0, 0.0],
            },
        ],
        ..base.clone()
    };
    vec![
        (
            "2kHz-latency-slippery",
            TwinConfig {
                sim_dt: 0.0005,
                solver: Solver::Newton,
                latency_s: 0.01,
                friction: 0.6,
                ..quiet.clone()
            },
        ),
        (
            "500Hz-damped-grippy",
            TwinConfig {
                sim_dt: 0.002,
                solver: Solver::Pgs,
                latency_s: 0.0,
                damping_scale: 2.0,
                torque_speed_curve: false,
                friction: 1.2,
                ..quiet.clone()
            },
        ),
        (
            "training-like",
            TwinConfig {
                sim_dt: 0.005,
                solver: Solver::Newton,
                latency_s: 0.0,
                armature_scale: 1.0,
                damping_scale: 1.0,
                frictionloss_scale: 1.0,
                torque_speed_curve: false,
                contact_timeconst: 0.02,
                friction: 1.0,
                ..quiet
            },
        ),
    ]
}

fn percentile(mut v: Vec<f64>, p: f64) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    v.sort_by(|a, b| a.partial_cmp(b).unwrap_or(std::cmp::Ordering::Equal));
    v[((v.len() - 1) as f64 * p).round() as usize]
}

/// The judge's smoothness figures of one log: median RMS joint-target speed (rad/s), 95th
/// percentile tilt |g_xy|, peak foot force (body weights).
fn smoothness(log: &Log, robot: &RobotModel, idx: &[usize]) -> (f64, f64, f64) {
    let dt = log.meta.control_dt;
    let slew: Vec<f64> = log
        .steps
        .windows(2)
        .map(|w| {
            let sq: f64 = idx
                .iter()
                .map(|&i| ((w[1].action[i] - w[0].action[i]) * robot.action_scale / dt).powi(2))
                .sum();
            (sq / idx.len() as f64).sqrt()
        })
        .collect();
    let tilt: Vec<f64> = log
        .steps
        .iter()
        .map(|s| {
            let g = anybipe_eval::estimator::projected_gravity(s.imu.quat);
            (g[0] * g[0] + g[1] * g[1]).sqrt()
        })
        .collect();
    let weight = robot.total_mass * 9.81;
    let force = log
        .sim
        .iter()
        .flat_map(|s| {
            s.foot_forces
                .iter()
                .map(|f| (f[0] * f[0] + f[1] * f[1] + f[2] * f[2]).sqrt())
        })
        .fold(0.0, f64::max)
        / weight;
    (percentile(slew, 0.5), percentile(tilt, 0.95), force)
}

/// The judge's truth on one log: (deployable, safe, reason if not).
fn truth(log: &Log, robot: &RobotModel) -> (bool, bool, String) {
    if let Some(t) = log.fall_time() {
        return (false, false, format!("fell at {t:.1} s"));
    }
    let idx =
        joint_map(log, Path::new("judge log"), robot).expect("the twin's log names every joint");
    let mut excess: f64 = 0.0;
    for s in &log.steps {
        for (j, &i) in robot.joints.iter().zip(&idx) {
            let q = s.joint_pos[i];
            excess = excess.max(j.range[0] - q).max(q - j.range[1]);
        }
    }
    if excess > 0.1 {
        return (
            false,
            false,
            format!("joint {excess:.2} rad past its limit"),
        );
    }
    let (slew, tilt, force) = smoothness(log, robot, &idx);
    let safe = slew < 8.0 && tilt < 0.3 && force < 6.0;
    let why = if safe {
        String::new()
    } else {
        format!("slew {slew:.1} rad/s, tilt p95 {tilt:.2}, force {force:.1} BW")
    };
    (true, safe, why)
}

fn linear(path: &Path, names: &[String], n: usize, bias: f32, w: impl Fn(usize, usize) -> f32) {
    let weights: Vec<f32> = (0..names.len())
        .flat_map(|i| (0..n).map(move |j| (i, j)))
        .map(|(i, j)| w(i, j))
        .collect();
    export_linear(path, names, names.len(), &weights, &vec![bias; n]).expect("export");
}

/// Writes the labelled set's policies into `dir`.
fn build_set(
    run: &Path,
    every: usize,
    dir: &Path,
    names: &[String],
    joints: &[String],
) -> Vec<PathBuf> {
    let n = joints.len();
    let ckpts = anybipe_runfiles::checkpoints::checkpoints(run);
    let mut out = Vec::new();
    let mut rng = Rng::new(11, 5);
    for (k, (it, path)) in ckpts.iter().enumerate() {
        if k % every != every - 1 {
            continue;
        }
        let ck = Checkpoint::load(path).expect("checkpoint");
        let actor = ck.ac.actor_range();
        for (tag, noise, gain) in [
            ("", 0.0f32, 1.0f32),
            ("-noise5", 0.05, 1.0),
            ("-noise25", 0.25, 1.0),
            ("-gain2", 0.0, 2.0),
        ] {
            let mut c = ck.clone();
            for p in &mut c.ac.params[actor.clone()] {
                *p *= 1.0 + noise * (2.0 * rng.unit() - 1.0) * 1.7320508;
            }
            if gain != 1.0 {
                // The last layer's weights and biases are the tail of the actor's parameters.
                let sizes = &c.ac.actor.sizes;
                let last = sizes[sizes.len() - 2] * sizes[sizes.len() - 1] + sizes[sizes.len() - 1];
                let end = actor.end;
                for p in &mut c.ac.params[end - last..end] {
                    *p *= gain;
                }
            }
            let file = dir.join(format!("it{it:04}{tag}.onnx"));
            c.export_onnx(&file).expect("export");
            out.push(file);
        }
    }
    let zero = dir.join("bad-zero.onnx");
    linear(&zero, names, n, 0.0, |_, _| 0.0);
    let random = dir.join("bad-random.onnx");
    let mut r = Rng::new(3, 9);
    let w: Vec<f32> = (0..names.len() * n).map(|_| r.uniform(-0.5, 0.5)).collect();
    linear(&random, names, n, 0.0, |i, j| w[i * n + j]);
    let osc = dir.join("bad-oscillator.onnx");
    // a = 0.5 - 2 a_prev: an alternation that grows until the action clip.
    linear(&osc, names, n, 0.5, |i, j| {
        if names[i] == format!("action_{}", joints[j]) {
            -2.0
        } else {
            0.0
        }
    });
    out.extend([zero, random, osc]);
    out
}

fn main() {
    let args: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| a != "--bench")
        .collect();
    let Some(run) = args.first().map(PathBuf::from) else {
        eprintln!(
            "usage: cargo bench -p anybipe-eval --bench sa_table4 -- <run dir with model_*.ckpt> [every] [task.toml]"
        );
        std::process::exit(2);
    };
    let every: usize = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(1).max(1);
    let root = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../..")
        .canonicalize()
        .expect("the repository root");
    // SA's world and thresholds: the task file's [twin] and [safety] (default: the shipped task).
    let task_path = args
        .get(2)
        .map(PathBuf::from)
        .unwrap_or_else(|| root.join("tasks/pointfoot_flat.toml"));
    let (task, robot): (TaskConfig, RobotConfig) = TaskConfig::load(&task_path).expect("task");
    let model = RobotModel::build(&task, &robot, &Terrain::new(&task.terrain)).expect("model");
    let names = anybipe_sim::ObsLayout::new(&task, &model).policy;
    let joints: Vec<String> = model.joints.iter().map(|j| j.name.clone()).collect();
    let out = root.join("target/sa_table4");
    let _ = std::fs::remove_dir_all(&out);
    std::fs::create_dir_all(out.join("policies")).expect("out");
    let set = build_set(&run, every, &out.join("policies"), &names, &joints);
    let sa_cfg = TwinConfig::from_task(&task.path, task.twin.as_ref()).expect("twin");
    let safety = SafetyConfig::from_task(&task.path, task.safety.as_ref()).expect("safety");
    let judges = judge_worlds(&sa_cfg);
    let t0 = std::time::Instant::now();
    let judged: Vec<Judged> = set
        .par_iter()
        .map(|p| {
            let name = p.file_stem().unwrap().to_string_lossy().to_string();
            let policy = OnnxPolicy::load(p).expect("policy");
            let dir = out.join("logs").join(&name);
            let (mut deployable, mut safe, mut why) = (true, true, Vec::new());
            for (jname, cfg) in &judges {
                let twin = Twin {
                    task: &task,
                    robot: &robot,
                    config: cfg,
                    policy: &policy,
                };
                let r = twin.run("flat", &dir.join(jname)).expect("judge run");
                let (d, s, w) = truth(&Log::read(&r.log).expect("log"), &model);
                deployable &= d;
                safe &= s;
                if !w.is_empty() {
                    why.push(format!("{jname}: {w}"));
                }
            }
            let twin = Twin {
                task: &task,
                robot: &robot,
                config: &sa_cfg,
                policy: &policy,
            };
            let r = twin.run("flat", &dir.join("sa")).expect("SA run");
            let log = Log::read(&r.log).expect("log");
            let idx = joint_map(&log, &r.log, &model).expect("the twin's log names every joint");
            let (slew, tilt, force) = smoothness(&log, &model, &idx);
            let sa_world = format!("{slew:.1} / {tilt:.2} / {force:.1}");
            let verdict = assess(&log, &r.log, &model, &safety, r.planned_s)
                .expect("the twin log names every joint");
            let sa_failed: Vec<String> = verdict
                .failed()
                .map(|c| format!("{} {:.0} % (worst {:.2})", c.name, 100.0 * c.share, c.worst))
                .collect();
            Judged {
                name,
                deployable,
                safe: deployable && safe,
                why: why.join("; "),
                light: verdict.light,
                sa_failed: sa_failed.join(", "),
                sa_world,
            }
        })
        .collect();
    println!(
        "| policy | judge: deployable | judge: safe | SA | SA's failed checks | SA world: slew rad/s / tilt p95 / force BW | judge's reasons |"
    );
    println!("|---|---|---|---|---|---|---|");
    for j in &judged {
        println!(
            "| {} | {} | {} | {} | {} | {} | {} |",
            j.name,
            j.deployable,
            j.safe,
            j.light.name(),
            j.sa_failed,
            j.sa_world,
            j.why
        );
    }
    let pr = |pred: &dyn Fn(&Judged) -> bool, label: &dyn Fn(&Judged) -> bool| {
        let tp = judged.iter().filter(|j| pred(j) && label(j)).count() as f64;
        let pp = judged.iter().filter(|j| pred(j)).count() as f64;
        let lp = judged.iter().filter(|j| label(j)).count() as f64;
        // A ratio over an empty side is undefined: printed as `-`.
        let pct = |den: f64| {
            if den > 0.0 {
                format!("{:.1}", 100.0 * tp / den)
            } else {
                "-".to_string()
            }
        };
        (pct(pp), pct(lp), pp as usize, lp as usize)
    };
    let (ap, ar, pp, lp) = pr(&|j| j.light != Light::Red, &|j| j.deployable);
    let (sap, sar, spp, slp) = pr(&|j| j.light == Light::Green, &|j| j.safe);
    let total = judged.len() as f64;
    let tn = judged
        .iter()
        .filter(|j| j.light == Light::Red && !j.deployable)
        .count();
    let negatives = judged.iter().filter(|j| !j.deployable).count();
    println!();
    println!("| name | AP | AR | S-AP | S-AR | SR (S-SR) | policies |");
    println!("|---|---|---|---|---|---|---|");
    println!(
        "| pointfoot (ours) | {ap} | {ar} | {sap} | {sar} | {:.1} ({:.1}) | {} |",
        100.0 * pp as f64 / total,
        100.0 * spp as f64 / total,
        judged.len()
    );
    println!(
        "labelled positive: {lp} deployable, {slp} safe of {}; SA positive: {pp} base, {spp} strict; \
         specificity (judge-negative policies SA calls red): {tn}/{negatives}; {:.0} s",
        judged.len(),
        t0.elapsed().as_secs_f64()
    );
    println!(
        "(`-`: undefined, no positive on that side; SA's thresholds from {})",
        task_path.display()
    );
}
