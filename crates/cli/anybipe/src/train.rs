//! `anybipe train`: PPO on a task with a reward, optionally pulled by a reference policy.
use anybipe_candidates::smoke::{SmokeSettings, smoke_check};
use anybipe_rewards::selection::SelectionConfig;
use anybipe_sim::{LocomotionEnv, TaskConfig};
use anybipe_stages::{RewardSpec, TrainArgs};
use anybipe_state::RewardFn;
use anybipe_train::reference::from_spec;
use anybipe_train::{TrainOptions, Trainer};
use anyhow::{Context, Result, bail};
use indicatif::{ProgressBar, ProgressStyle};
use std::path::Path;
use std::sync::Arc;

fn reward_for(
    args: &TrainArgs,
    task: &TaskConfig,
    robot: &anybipe_sim::RobotConfig,
) -> Result<Arc<dyn RewardFn>> {
    match &args.reward {
        RewardSpec::Reference => Ok(Arc::new(crate::loading::reference_reward(robot)?.0)),
        RewardSpec::File(path) => candidate_reward(path, args, task, robot),
    }
}

/// Validates and compiles a reward file into <out>/reward/, enters the sandbox, loads the library
/// and smoke-checks it. Must run before any thread exists (the sandbox refuses otherwise).
fn candidate_reward(
    src: &Path,
    args: &TrainArgs,
    task: &TaskConfig,
    robot: &anybipe_sim::RobotConfig,
) -> Result<Arc<dyn RewardFn>> {
    let source = std::fs::read_to_string(src)
        .with_context(|| format!("reading --reward {}", src.display()))?;
    if !args.resume
        && let Some(existing) = anybipe_train::checkpoint::Checkpoint::latest(&args.out)
    {
        bail!(
            "{} already holds a run ({}); resume it with --resume or choose another --out",
            args.out.display(),
            existing.display()
        );
    }
    let dir = args.out.join("reward");
    let kept = dir.join(anybipe_candidates::diagnostics::CANDIDATE_FILE);
    if args.resume
        && let Ok(old) = std::fs::read_to_string(&kept)
        && old != source
    {
        bail!(
            "--reward {}: this run was trained with another reward ({}); resume with that file or start a new --out",
            src.display(),
            kept.display()
        );
    }
    // After the sandbox the run still opens the model and the reference policy's file.
    let mut readable = task.input_paths(robot);
    if let Some(file) = args.reference.as_ref().and_then(|r| r.file()) {
        readable.push(std::path::absolute(file).unwrap_or_else(|_| file.to_path_buf()));
    }
    let reward: Arc<dyn RewardFn> = crate::loading::compile_and_load(
        src,
        &source,
        &dir,
        &args.out,
        readable,
        args.cpu_limit,
        args.memory_limit_gib,
    )?;
    let mut smoke_task = task.clone();
    smoke_task.env.num_envs = 8;
    smoke_task.env.threads = 1;
    let mut env = LocomotionEnv::new(smoke_task, robot.clone())?;
    let report = smoke_check(reward.clone(), &mut env, SmokeSettings::default());
    if !report.category.is_runnable() {
        bail!(
            "--reward {}: the smoke check failed ({}):\n{}",
            src.display(),
            report.category.label(),
            report.feedback()
        );
    }
    for w in &report.warnings {
        println!("warning ({}): {}", w.kind, w.message);
    }
    Ok(reward)
}

/// Raises the task's `[train.algorithm.smoothness_cfg]` `temporal_coef` and `spatial_coef` to at
/// least `lambda` (`--smoothness`): a weight the task already sets higher stays.
fn raise_smoothness(task: &mut TaskConfig, path: &Path, lambda: f32) -> Result<()> {
    let mut table = task.train.take().unwrap_or_default();
    let mut section = &mut table;
    for key in ["algorithm", "smoothness_cfg"] {
        section = section
            .entry(key)
            .or_insert_with(|| toml::Value::Table(Default::default()))
            .as_table_mut()
            .with_context(|| format!("{}: [train] `{key}` is not a table", path.display()))?;
    }
    for key in ["temporal_coef", "spatial_coef"] {
        let now = section
            .get(key)
            .and_then(|v| v.as_float().or_else(|| v.as_integer().map(|i| i as f64)))
            .unwrap_or(0.0);
        section.insert(key.into(), toml::Value::Float(now.max(f64::from(lambda))));
    }
    task.train = Some(table);
    Ok(())
}

/// Runs `anybipe train`.
pub fn run(args: TrainArgs) -> Result<()> {
    let path = crate::simulate::resolve(&args.task);
    let (mut task, robot) = TaskConfig::load(&path)?;
    if let Some(n) = args.envs {
        task.env.num_envs = n;
    }
    if let Some(t) = args.threads {
        task.env.threads = t;
    }
    if let Some(seed) = args.seed {
        task.env.seed = seed;
    }
    if let Some(lambda) = args.smoothness {
        if !(lambda.is_finite() && lambda >= 0.0) {
            bail!("--smoothness {lambda}: give a CAPS weight of at least 0");
        }
        raise_smoothness(&mut task, &path, lambda)?;
    }
    if let Some(u) = args.until_success
        && !(u > 0.0 && u <= 1.0)
    {
        bail!("--until-success {u}: E_train per episode lies in (0, 1]");
    }
    // Refused before a reward file is compiled: the sandboxed run could not start the checks.
    if args.until_walks {
        if args.loads_candidate_code() {
            bail!(
                "--until-walks: a run with a reward file is sandboxed and may not start the twin's evaluation; train with --reward reference, or evaluate its checkpoints with `anybipe export` and `anybipe eval`"
            );
        }
        if args.walk_check_every == Some(0) {
            bail!("--walk-check-every 0: give the iterations between walk checks (at least 1)");
        }
    }
    let selection = SelectionConfig::from_task(&path, task.selection.as_ref())?;
    let reward = reward_for(&args, &task, &robot)?;
    // Ctrl-C or `timeout` ends the iteration under way, then checkpoints and exports the policy
    // (installed after the sandbox: its watcher is a thread; a signal before this, during the
    // reward's compilation, ends a process that has nothing to save yet).
    anybipe_train::stop::install().context("installing the SIGINT/SIGTERM handlers")?;
    let mut known = reward.term_names();
    known.extend(
        anybipe_rewards::monitor::NAMES
            .iter()
            .map(|n| n.to_string()),
    );
    known.extend(["terrain_level".to_string(), "episode_length_s".to_string()]);
    selection.check(&known)?;
    let env = LocomotionEnv::new(task, robot)
        .with_context(|| format!("building the environment of {}", path.display()))?;
    let build = args.reference.clone().map(|spec| {
        move |env: &LocomotionEnv, cfg: &anybipe_train::TrainConfig| {
            from_spec(&spec, env, &cfg.reference)
        }
    });
    let opts = TrainOptions {
        out_dir: args.out.clone(),
        resume: args.resume,
        stop_after: None,
        max_iterations: args.iterations,
        until_success: args.until_success,
        walk_check_every: args.until_walks.then(|| {
            args.walk_check_every
                .unwrap_or(anybipe_stages::WALK_CHECK_EVERY)
        }),
    };
    let mut trainer = Trainer::new(env, reward, build.as_ref().map(|b| b as _), opts)?;
    if args.until_walks {
        let task = std::path::absolute(&path).unwrap_or_else(|_| path.clone());
        trainer.set_walk_check(crate::walk_check::twin_check(task, args.out.clone()));
    }
    println!("{}", trainer.describe());
    if trainer.iteration() > 0 {
        println!("resuming after iteration {}", trainer.iteration());
    } else if args.resume {
        println!(
            "no checkpoint in {}: starting a new run",
            args.out.display()
        );
    }
    let total = trainer.cfg.max_iterations as u64;
    let bar = ProgressBar::new(total);
    bar.set_position(trainer.iteration() as u64);
    bar.set_style(
        ProgressStyle::with_template("{bar:30} it {pos}/{len}  {msg}  eta {eta}")
            .expect("valid template"),
    );
    anybipe_train::stop::set_iteration(trainer.iteration() + 1);
    let summary = trainer.run(&mut |log| {
        anybipe_train::stop::set_iteration(log.iteration + 1);
        // Best effort: the live view of `anybipe run` reads it; training goes on without it.
        let _ = anybipe_train::progress::of(log).write(&args.out);
        bar.set_position(log.iteration as u64);
        bar.set_message(format!(
            "{:>7.0} steps/s  reward {:>8.2}  ep len {:>6.1}  success {:.3}  std {:.2}",
            log.env_steps_per_s, log.mean_reward, log.mean_episode_length, log.mean_success, log.mean_std
        ));
        if log.iteration % 10 == 0 || log.iteration == 1 {
            let line = format!(
                "it {:>5}  {:>7.0} steps/s  reward {:>9.3}  ep len {:>6.1}  success {:.3}  value loss {:.4}  lr {:.2e}  std {:.3}  wall {:.0} s",
                log.iteration, log.env_steps_per_s, log.mean_reward, log.mean_episode_length, log.mean_success, log.losses.value, log.losses.learning_rate, log.mean_std, log.total_s
            );
            // Without a terminal the bar is hidden and swallows its lines: print them plainly.
            if bar.is_hidden() { println!("{line}") } else { bar.println(line) }
        }
    })?;
    bar.finish_and_clear();
    let l = &summary.final_log;
    let total_s = summary.collection_s + summary.learning_s;
    let threads = trainer.env.pool().current_num_threads();
    println!(
        "trained {} iterations ({} env steps in total) in {:.1} s this session",
        summary.iterations, summary.total_steps, total_s
    );
    println!(
        "final: mean reward {:.3}, mean episode length {:.1} steps, success (E_train / episode) {:.3}, noise std {:.3}",
        l.mean_reward, l.mean_episode_length, l.mean_success, l.mean_std
    );
    if total_s > 0.0 {
        println!(
            "cost split: collection {:.1} s ({:.0} %, of which MuJoCo physics {:.1} CPU-s and reward evaluation {:.2} CPU-s over {} threads), learning {:.1} s ({:.0} %)",
            summary.collection_s,
            100.0 * summary.collection_s / total_s,
            summary.physics_s,
            summary.reward_s,
            threads,
            summary.learning_s,
            100.0 * summary.learning_s / total_s
        );
    }
    match summary.early_stop {
        Some(anybipe_train::EarlyStop::Signal(sig)) => println!(
            "stopped by {} after iteration {}: checkpoint and ONNX policy written",
            anybipe_train::stop::name(sig),
            trainer.iteration()
        ),
        Some(anybipe_train::EarlyStop::Success { threshold }) => println!(
            "time to E_train {threshold}: {:.1} s of training (collection + learning), iteration {}, {} env steps (E_train {:.3})",
            summary.total_seconds,
            trainer.iteration(),
            summary.total_steps,
            l.mean_success
        ),
        Some(anybipe_train::EarlyStop::Walks) => {
            if let Some(w) = &summary.walked {
                println!(
                    "time to walk: {:.1} s of training (collection + learning; walk checks {:.1} s more), iteration {}, {} env steps: {}",
                    w.train_seconds, summary.walk_check_s, w.iteration, w.env_steps, w.summary
                );
            }
        }
        None if args.until_walks => println!(
            "did not walk by iteration {} ({:.1} s of training; walk checks {:.1} s)",
            trainer.iteration(),
            summary.total_seconds,
            summary.walk_check_s
        ),
        None => {}
    }
    if let Some(c) = &summary.checkpoint {
        println!("checkpoint: {}", c.display());
    }
    if let Some(o) = &summary.onnx {
        println!("ONNX policy: {}", o.display());
    }
    report_selection(&selection, &summary, &args.out)
}

/// Prints the selection score `c_e * E_train + sum(c_obs * obs)` and writes it to <out>/selection.json.
fn report_selection(
    selection: &SelectionConfig,
    summary: &anybipe_train::Summary,
    out: &Path,
) -> Result<()> {
    let e_train = f64::from(summary.final_log.mean_success);
    let metrics = summary.reflection.final_metrics();
    if metrics.is_empty() {
        println!("selection score: no episode finished at a reflection point; no score");
        return Ok(());
    }
    let score = selection.score(e_train, &metrics)?;
    let weights: Vec<String> = selection
        .obs
        .iter()
        .map(|(k, w)| format!("{w} x {k} ({:.3})", metrics[k]))
        .collect();
    println!(
        "selection score {score:.4} = {} x E_train ({e_train:.3}){}{}",
        selection.c_e,
        if weights.is_empty() { "" } else { " + " },
        weights.join(" + ")
    );
    let l = &summary.final_log;
    let finite = [
        l.losses.surrogate,
        l.losses.value,
        l.losses.entropy,
        l.mean_std,
        l.mean_reward,
    ]
    .iter()
    .all(|x| x.is_finite());
    // The run's state at its end, for the loop's training supervisor.
    let json = anybipe_runfiles::Selection {
        e_train,
        score,
        c_e: selection.c_e,
        c_obs: selection.obs.clone(),
        metrics,
        iteration: l.iteration,
        noise_std: l.mean_std,
        episode_steps: l.mean_episode_length,
        finite,
    };
    anybipe_runfiles::write_json(&out.join(anybipe_runfiles::SELECTION_FILE), &json)?;
    println!(
        "reward reflection (ten samples of every term): {}",
        out.join(anybipe_runfiles::REFLECTION_FILE).display()
    );
    Ok(())
}
