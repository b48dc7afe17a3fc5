//! Environment overhead benchmark. In one run, for each shipped robot at 1 and 2 threads:
//! - `raw`: plain `mj_step` loops over one MjData per env on the task's model (controls held over
//!   each control step from a PD to the default pose, reset when the base falls);
//! - `env`: the full environment step (PD every physics step, state catalog, contacts, commands,
//!   pushes, noisy observations, resets, domain randomisation; rewards off);
//! - `physics`: the env's own time inside `mj_step` (measured in the env), so `overhead` compares
//!   the env against exactly the physics it ran, free of the difference in robot states that makes
//!   the raw loop's states differ from the env's.
//!
//! Both loops run inside their thread pool, as a trainer does. Figures are medians over
//! interleaved rounds. The bar: overhead under 15 %.
//!
//! `idle` is the share of the threads' wall time spent outside the envs' own work (waiting for
//! each other, the serial part of a step).
//!
//! `locks`: for each shipped task with locked joints, the raw loop on one thread over the model
//! with its locked joints welded (deleted, as every task builds it) and held by equality
//! constraints (the same pose), rounds alternating; the ratio is welded over equality.
//!
//! Run: `cargo bench -p anybipe-sim --bench env_step [envs] [steps per round] [rounds]`
//! (`BENCH_TASK=pointfoot_rough` for one task, `BENCH_TASK=locks` for the locks only).
use anybipe_sim::model::Locks;
use anybipe_sim::{LocomotionEnv, RobotModel, TaskConfig, Terrain};
use mujoco_rs::prelude::*;
use rayon::prelude::*;
use std::path::Path;
use std::time::Instant;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.partial_cmp(b).expect("finite"));
    v[v.len() / 2]
}

type Data = MjData<std::sync::Arc<MjModel>>;

/// One raw control step of one env: PD to the default pose held over `dec` physics steps, and a
/// reset when the base has fallen.
fn raw_step(robot: &RobotModel, dec: usize, d: &mut Data) {
    for j in &robot.joints {
        let tau = j.kp * (j.default - d.qpos()[j.qpos_adr]) - j.kd * d.qvel()[j.dof_adr];
        d.ctrl_mut()[j.actuator] = tau.clamp(-j.torque_limit, j.torque_limit);
    }
    for _ in 0..dec {
        d.step();
    }
    if d.qpos()[robot.base_qpos_adr + 2] < 0.5 * robot.robot.nominal_base_height {
        init_on(robot, d);
    }
}

fn raw_round(
    env: &LocomotionEnv,
    datas: &mut [Data],
    pool: &rayon::ThreadPool,
    steps: usize,
) -> f64 {
    let dec = env.task().env.decimation;
    let start = Instant::now();
    pool.install(|| {
        for _ in 0..steps {
            datas
                .par_iter_mut()
                .for_each(|d| raw_step(env.robot(), dec, d))
        }
    });
    (steps * datas.len()) as f64 / start.elapsed().as_secs_f64()
}

/// Env-steps/s of `steps` raw control steps of `datas` on this thread.
fn locks_round(robot: &RobotModel, dec: usize, datas: &mut [Data], steps: usize) -> f64 {
    let start = Instant::now();
    for _ in 0..steps {
        for d in datas.iter_mut() {
            raw_step(robot, dec, d);
        }
    }
    (steps * datas.len()) as f64 / start.elapsed().as_secs_f64()
}

fn locks(root: &Path, envs: usize, steps: usize, rounds: usize) {
    println!("\nlocked joints, raw physics on 1 thread: welded (deleted) against equality-held");
    println!(
        "{:<16} {:>6} {:>14} {:>14} {:>8}",
        "task", "locked", "welded step/s", "equality st/s", "ratio"
    );
    for task in ["h1_flat", "humanoid12_flat"] {
        let (t, r) = TaskConfig::load(&root.join(format!("{task}.toml"))).expect("shipped task");
        if r.locked_joints.is_empty() {
            continue;
        }
        let terrain = Terrain::new(&t.terrain);
        let build = |locks| {
            let mut m = RobotModel::build_with(&t, &r, &terrain, locks).expect("model builds");
            let mut raw = (*m.model).clone();
            anybipe_sim::model::skip_unused_physics(&mut raw);
            m.model = std::sync::Arc::new(raw);
            let mut datas: Vec<Data> = (0..envs).map(|_| MjData::new(m.model.clone())).collect();
            datas.iter_mut().for_each(|d| init_on(&m, d));
            (m, datas)
        };
        let (weld, mut wd) = build(Locks::Weld);
        let (eq, mut ed) = build(Locks::Equality);
        let dec = t.env.decimation;
        locks_round(&weld, dec, &mut wd, steps / 5 + 1);
        locks_round(&eq, dec, &mut ed, steps / 5 + 1);
        let (mut ws, mut es, mut ratios) = (Vec::new(), Vec::new(), Vec::new());
        for _ in 0..rounds {
            let w = locks_round(&weld, dec, &mut wd, steps);
            let e = locks_round(&eq, dec, &mut ed, steps);
            ws.push(w);
            es.push(e);
            ratios.push(w / e);
        }
        println!(
            "{task:<16} {:>6} {:>14.0} {:>14.0} {:>7.2}x",
            r.locked_joints.len(),
            median(ws),
            median(es),
            median(ratios)
        );
    }
}

fn init(env: &LocomotionEnv, d: &mut Data) {
    init_on(env.robot(), d)
}

fn init_on(robot: &RobotModel, d: &mut Data) {
    d.reset();
    d.qpos_mut()[robot.base_qpos_adr + 2] = robot.robot.nominal_base_height + 0.01;
    for j in &robot.joints {
        d.qpos_mut()[j.qpos_adr] = j.default;
    }
}

/// Returns (env-steps/s, env-steps/s the physics alone would allow at this thread count, share of
/// the threads' wall time spent outside the envs' own work: waiting and the serial part).
fn env_round(env: &mut LocomotionEnv, steps: usize, threads: usize) -> (f64, f64, f64) {
    let actions = vec![0.0f32; env.num_envs() * env.num_actions()];
    let physics0 = env.physics_seconds();
    let busy0 = env.busy_seconds();
    let pool = env.pool();
    let start = Instant::now();
    pool.install(|| {
        for _ in 0..steps {
            env.step(&actions);
        }
    });
    let wall = start.elapsed().as_secs_f64();
    let physics = (env.physics_seconds() - physics0) / threads as f64;
    let idle = 1.0 - (env.busy_seconds() - busy0) / (wall * threads as f64);
    let n = (steps * env.num_envs()) as f64;
    (n / wall, n / physics, idle)
}

fn main() {
    let args: Vec<usize> = std::env::args()
        .skip(1)
        .filter_map(|a| a.parse().ok())
        .collect();
    let envs = args.first().copied().unwrap_or(64);
    let steps = args.get(1).copied().unwrap_or(50);
    let rounds = args.get(2).copied().unwrap_or(7);
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../tasks");
    println!(
        "envs {envs}, {steps} env-steps per round, median of {rounds} interleaved rounds; rewards off"
    );
    println!(
        "{:<16} {:>3} {:>11} {:>11} {:>8} {:>15} {:>9} {:>6}",
        "task", "thr", "raw step/s", "env step/s", "env/raw", "env physics/s", "overhead", "idle"
    );
    for task in [
        "pointfoot_flat",
        "h1_flat",
        "humanoid12_flat",
        "pointfoot_rough",
    ] {
        for threads in [1, 2] {
            if std::env::var("BENCH_TASK").is_ok_and(|only| only != task) {
                continue;
            }
            let (mut t, r) =
                TaskConfig::load(&root.join(format!("{task}.toml"))).expect("shipped task");
            t.env.num_envs = envs;
            t.env.threads = threads;
            let mut env = LocomotionEnv::new(t, r).expect("env builds");
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .expect("pool");
            // The env skips the parts of the step it never uses; so does the raw loop.
            let mut raw_model = (*env.robot().model).clone();
            anybipe_sim::model::skip_unused_physics(&mut raw_model);
            let raw_model = std::sync::Arc::new(raw_model);
            let mut datas: Vec<Data> = (0..envs).map(|_| MjData::new(raw_model.clone())).collect();
            datas.iter_mut().for_each(|d| init(&env, d));
            raw_round(&env, &mut datas, &pool, steps / 5 + 1);
            env_round(&mut env, steps / 5 + 1, threads);
            let (mut raws, mut fulls, mut overheads, mut physics, mut idles) =
                (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
            for _ in 0..rounds {
                raws.push(raw_round(&env, &mut datas, &pool, steps));
                let (rate, phys, idle) = env_round(&mut env, steps, threads);
                idles.push(idle);
                fulls.push(rate);
                physics.push(phys);
                overheads.push(phys / rate - 1.0);
            }
            let (r, f) = (median(raws), median(fulls));
            println!(
                "{task:<16} {threads:>3} {r:>11.0} {f:>11.0} {:>8.3} {:>15.0} {:>8.1}% {:>5.1}%",
                f / r,
                median(physics),
                median(overheads) * 100.0,
                median(idles) * 100.0
            );
        }
    }
    if std::env::var("BENCH_TASK").map_or(true, |only| only == "locks") {
        locks(&root, envs, steps, rounds);
    }
}
