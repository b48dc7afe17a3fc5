//! `anybipe eval`: runs an exported ONNX policy in the sim-to-sim twin and evaluates reality logs
//! (F and SA), printing Table 2 and the safety verdict and writing the evaluation folder.
use anybipe_eval::homomorphic::TermReads;
use anybipe_eval::{EvaluationFiles, Request, evaluate};
use anybipe_policy::OnnxPolicy;
use anybipe_rewards::reflection::Reflection;
use anybipe_runfiles::REFLECTION_FILE;
use anybipe_runfiles::evaluation::{EVALUATION_FILE, FEEDBACK_FILE, TABLE_FILE};
use anybipe_sim::TaskConfig;
use anybipe_stages::{EvalArgs, RewardSpec};
use anybipe_state::RewardFn;
use anyhow::{Context, Result, bail};
use std::path::Path;
use std::sync::Arc;

/// The reward and what each of its terms reads.
fn reward_for(
    args: &EvalArgs,
    task: &TaskConfig,
    robot: &anybipe_sim::RobotConfig,
) -> Result<(Arc<dyn RewardFn>, TermReads)> {
    let src = match &args.reward {
        RewardSpec::Reference => {
            let (r, src) = crate::loading::reference_reward(robot)?;
            let reads = anybipe_candidates::reads::fields_read(src)
                .context("the built-in reference reward does not parse")?;
            return Ok((Arc::new(r), reads));
        }
        RewardSpec::File(src) => src.as_path(),
    };
    let source = std::fs::read_to_string(src)
        .with_context(|| format!("reading --reward {}", src.display()))?;
    let reads = anybipe_candidates::reads::fields_read(&source).unwrap_or_default();
    // After the sandbox the evaluation still opens the model, the policy and its run's
    // reflection (the policy's folder), a --training folder and the logs.
    let mut readable = task.input_paths(robot);
    readable.extend(
        args.policy
            .iter()
            .filter_map(|p| p.parent().map(Path::to_path_buf)),
    );
    readable.extend(args.training.iter().cloned());
    readable.extend(args.logs.iter().cloned());
    let readable = readable
        .into_iter()
        .map(|p| std::path::absolute(&p).unwrap_or(p))
        .collect();
    let reward = crate::loading::compile_and_load(
        src,
        &source,
        &args.out.join("reward"),
        &args.out,
        readable,
        None,
        64,
    )?;
    Ok((reward, reads))
}

/// `anybipe eval --video`: the evaluation in a child process (which may load candidate code and
/// then confines itself: no more programs may start in it), then, here, the flat-ground twin run
/// rendered to `twin_flat.webm`.
fn run_with_video(args: EvalArgs) -> Result<()> {
    let mut plain = args.clone();
    plain.video = false;
    let exe = std::env::current_exe().context("finding the anybipe binary")?;
    let status = std::process::Command::new(exe)
        .args(anybipe_stages::Stage::Eval(plain).to_args())
        .status()
        .context("starting the evaluation")?;
    if !status.success() {
        bail!("the evaluation failed ({status}); no video");
    }
    if args.policy.is_none() {
        println!("no twin run (no policy given): no video");
        return Ok(());
    }
    let log = args.out.join("twin_flat.mcap");
    if !log.is_file() {
        bail!(
            "--video shows the flat-ground twin run, and this evaluation has none ({} is missing: add `flat` to --terrains)",
            log.display()
        );
    }
    let video = args.out.join(anybipe_runfiles::video::TWIN_VIDEO_FILE);
    let r = anybipe_stages::RenderArgs::new(log, args.task.clone(), Some(video.clone()));
    let info = crate::render::render(&r)?;
    println!("video: {}", crate::render::describe(&info, &video));
    Ok(())
}

/// Runs `anybipe eval`.
pub fn run(args: EvalArgs) -> Result<()> {
    if args.video {
        return run_with_video(args);
    }
    if args.policy.is_none() && args.logs.is_empty() {
        bail!("nothing to evaluate: give a policy (ONNX) to run in the twin, or --log <run.mcap>");
    }
    let existing = args.out.join(if args.sweep {
        "sweep.json"
    } else {
        EVALUATION_FILE
    });
    if existing.exists() && !args.overwrite {
        bail!(
            "{} already holds {}; choose another --out or pass --overwrite",
            args.out.display(),
            if args.sweep {
                "a sweep"
            } else {
                "an evaluation"
            }
        );
    }
    let path = crate::simulate::resolve(&args.task);
    let (mut task, robot) = TaskConfig::load(&path)?;
    if let Some(t) = &args.terrains {
        let list: Vec<toml::Value> = t
            .split(',')
            .map(|s| toml::Value::String(s.trim().into()))
            .collect();
        task.twin
            .get_or_insert_with(toml::Table::new)
            .insert("terrains".into(), toml::Value::Array(list));
    }
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let (reward, reads) = reward_for(&args, &task, &robot)?;
    let policy = match &args.policy {
        Some(p) => Some(OnnxPolicy::load(p)?),
        None => None,
    };
    let training_dir = args.training.clone().or_else(|| {
        args.policy
            .as_ref()
            .and_then(|p| p.parent().map(Path::to_path_buf))
    });
    let training: Option<Reflection> = match &training_dir {
        Some(dir) => {
            let file = dir.join(REFLECTION_FILE);
            match std::fs::read(&file) {
                Ok(bytes) => Some(
                    serde_json::from_slice(&bytes)
                        .with_context(|| format!("{}: not a reward reflection", file.display()))?,
                ),
                Err(_) if args.training.is_none() => None,
                Err(e) => bail!("--training: cannot read {}: {e}", file.display()),
            }
        }
        None => None,
    };
    let t0 = std::time::Instant::now();
    if args.sweep {
        let policy = policy
            .as_ref()
            .expect("clap requires a policy with --sweep");
        let rows =
            anybipe_eval::sweep::sweep(&task, &robot, policy, reward.as_ref(), &reads, &args.out)?;
        let table = anybipe_eval::sweep::table(&rows);
        anybipe_runfiles::write_atomic(&args.out.join("sweep.md"), table.as_bytes())?;
        anybipe_runfiles::write_atomic(
            &args.out.join("sweep.json"),
            &serde_json::to_vec_pretty(&rows)?,
        )?;
        print!("{table}");
        println!(
            "{} worlds in {:.1} s; wrote sweep.md, sweep.json and the logs (sweep/<difference>/) to {}",
            rows.len(),
            t0.elapsed().as_secs_f64(),
            args.out.display()
        );
        return Ok(());
    }
    let eval = evaluate(&Request {
        task: &task,
        robot: &robot,
        policy: policy.as_ref(),
        reward: reward.as_ref(),
        reads: &reads,
        training: training.as_ref(),
        logs: &args.logs,
        out: &args.out,
    })?;
    println!("{}", eval.table2());
    for w in eval.worlds() {
        println!(
            "SA {}: {}",
            w.estimate.source,
            w.verdict.light.name().to_uppercase()
        );
        for c in w.verdict.failed() {
            println!("  {} ({} level): {}", c.name, c.level.name(), c.detail);
        }
    }
    println!(
        "verdict: {} ({:.1} s); wrote {}, {}, {} and the twin logs to {}",
        eval.light().name().to_uppercase(),
        t0.elapsed().as_secs_f64(),
        EVALUATION_FILE,
        TABLE_FILE,
        FEEDBACK_FILE,
        args.out.display()
    );
    Ok(())
}
