//! `anybipe sim` and `anybipe check`: the environment on its own, before any training.
use anybipe_sim::{LocomotionEnv, TaskConfig, Termination};
use anyhow::{Context, Result};
use indicatif::{ProgressBar, ProgressStyle};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Arguments of `anybipe sim`.
#[derive(clap::Args)]
pub struct SimArgs {
    /// Task file (TOML). Relative paths that do not exist here are looked up in the anybipe checkout.
    #[arg(long, default_value = "tasks/pointfoot_flat.toml")]
    task: PathBuf,
    /// Simulated seconds.
    #[arg(long, default_value_t = 20.0)]
    seconds: f64,
    /// Number of envs (overrides the task's env.num_envs).
    #[arg(long)]
    envs: Option<usize>,
    /// Worker threads (overrides env.threads; 0: all cores).
    #[arg(long)]
    threads: Option<usize>,
    /// Seed (overrides env.seed).
    #[arg(long)]
    seed: Option<u64>,
}

/// Resolves a bundled path: as given if it exists, else relative to this checkout.
pub fn resolve(path: &Path) -> PathBuf {
    if path.exists() || path.is_absolute() {
        return path.to_path_buf();
    }
    let repo = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../..");
    let bundled = repo.join(path);
    if bundled.exists() {
        bundled
    } else {
        path.to_path_buf()
    }
}

fn load(path: &Path) -> Result<(TaskConfig, anybipe_sim::RobotConfig)> {
    Ok(TaskConfig::load(&resolve(path))?)
}

/// `anybipe check`.
pub fn check(task: &Path) -> Result<()> {
    let (mut cfg, robot) = load(task)?;
    cfg.env.num_envs = 1;
    let env = LocomotionEnv::new(cfg, robot)
        .with_context(|| format!("building the environment of {}", task.display()))?;
    let r = env.robot();
    println!(
        "task {} on robot {} ({} actuated joints, {:.2} kg)",
        env.task().name,
        r.robot.name,
        r.num_dof(),
        r.total_mass
    );
    for j in &r.joints {
        println!(
            "  {:<24} default {:+.3}  kp {:>6.1}  kd {:>5.2}  torque {:>6.1} N m  range [{:+.2}, {:+.2}]",
            j.name, j.default, j.kp, j.kd, j.torque_limit, j.range[0], j.range[1]
        );
    }
    println!(
        "policy observation: {} entries; critic observation: {}",
        env.layout().num_obs(),
        env.layout().num_privileged()
    );
    println!(
        "policy step {:.3} s ({} physics steps of {:.4} s)",
        env.task().policy_dt(),
        env.task().env.decimation,
        env.task().env.sim_dt
    );
    if env.task().env.sim_dt > r.model_timestep * (1.0 + 1e-9) {
        println!(
            "warning: the task's `env.sim_dt` {} s is larger than the model's own timestep {} s ({}); a model made for a smaller step can go non-finite at a larger one: set `sim_dt = {}` (and `decimation` for the policy rate) unless you know it holds",
            env.task().env.sim_dt,
            r.model_timestep,
            r.robot.path.display(),
            r.model_timestep
        );
    }
    println!(
        "terrain: {}",
        if env.terrain().is_grid() {
            format!(
                "{} levels x {} columns",
                env.terrain().num_levels,
                env.terrain().num_cols
            )
        } else {
            "flat".into()
        }
    );
    Ok(())
}

/// `anybipe sim`: the stand controller under pushes, and a plain account of what happened.
pub fn run(args: SimArgs) -> Result<()> {
    let (mut cfg, robot) = load(&args.task)?;
    if let Some(n) = args.envs {
        cfg.env.num_envs = n;
    }
    if let Some(t) = args.threads {
        cfg.env.threads = t;
    }
    if let Some(s) = args.seed {
        cfg.env.seed = s;
    }
    let mut env = LocomotionEnv::new(cfg, robot)
        .with_context(|| format!("building the environment of {}", args.task.display()))?;
    let task = env.task().clone();
    let steps = (args.seconds / task.policy_dt()).ceil() as usize;
    let n = env.num_envs();
    println!(
        "simulating {} envs of {} ({}) for {:.1} s under the PD stand controller, {} threads; pushes {}",
        n,
        task.name,
        env.robot().robot.name,
        args.seconds,
        env.threads(),
        if task.domain_rand.push.enabled {
            format!(
                "every {:.1} s up to {:.1} m/s",
                task.domain_rand.push.interval_s, task.domain_rand.push.max_vel_xy
            )
        } else {
            "off".into()
        }
    );
    let actions = vec![0.0f32; n * env.num_actions()];
    let bar = ProgressBar::new(steps as u64);
    bar.set_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} steps  {per_sec}  eta {eta}  {msg}")
            .expect("valid template"),
    );
    let mut episodes = Vec::new();
    let mut height_sum = 0.0f64;
    let mut height_min = f64::MAX;
    let start = Instant::now();
    for _ in 0..steps {
        let out = env.step(&actions);
        episodes.extend_from_slice(out.finished);
        for i in 0..n {
            let h = env.state(i).base_height as f64;
            height_sum += h;
            height_min = height_min.min(h);
        }
        bar.inc(1);
        bar.set_message(format!("{} episodes ended", episodes.len()));
    }
    bar.finish_and_clear();
    let wall = start.elapsed().as_secs_f64();
    let env_steps = (steps * n) as f64;
    println!(
        "{:.0} env-steps/s ({:.1}x real time per env, {:.2} s wall)",
        env_steps / wall,
        env_steps * task.policy_dt() / wall,
        wall
    );
    let mut causes: BTreeMap<String, usize> = BTreeMap::new();
    for e in &episodes {
        *causes.entry(e.cause.label()).or_default() += 1;
    }
    let failures: Vec<f32> = episodes
        .iter()
        .filter(|e| e.cause.is_failure())
        .map(|e| e.survival_s)
        .collect();
    println!(
        "episodes ended: {} ({} failures, {} time-outs)",
        episodes.len(),
        failures.len(),
        episodes.len() - failures.len()
    );
    for (cause, count) in &causes {
        println!("  {cause:<24} {count}");
    }
    if !failures.is_empty() {
        let mut sorted = failures.clone();
        sorted.sort_by(|a, b| a.partial_cmp(b).expect("finite"));
        println!(
            "time to failure: median {:.2} s, min {:.2} s, max {:.2} s",
            sorted[sorted.len() / 2],
            sorted[0],
            sorted[sorted.len() - 1]
        );
    }
    let pushes: u32 = episodes.iter().map(|e| e.pushes).sum();
    println!("pushes received in ended episodes: {pushes}");
    println!(
        "base height above ground: mean {:.3} m, min {:.3} m (nominal {:.3} m)",
        height_sum / env_steps,
        height_min,
        env.robot().robot.nominal_base_height
    );
    let standing = (0..n)
        .filter(|&i| env.state(i).episode_time as f64 > args.seconds * 0.5)
        .count();
    println!("envs upright for the last half of the run: {standing} of {n}");
    if episodes
        .iter()
        .any(|e| matches!(e.cause, Termination::Contact(_) | Termination::Orientation))
        && env.robot().robot.name == "pointfoot"
    {
        println!(
            "note: a point-foot biped cannot stand still on PD alone; it must step to balance, which training (anybipe train) teaches."
        );
    }
    Ok(())
}
