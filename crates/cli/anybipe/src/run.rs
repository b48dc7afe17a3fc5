//! `anybipe run`: the closed loop (paper Algorithm 1) over worker processes, resumable.
use anybipe_orchestrator::config::{LoopConfig, RunConfig, SchedulerKind, SupervisorKind};
use anybipe_orchestrator::manifest::{CONFIG_FILE, MANIFEST_FILE};
use anybipe_orchestrator::{
    LocalProcesses, Preset, Runner, Scheduler, SlurmScheduler, detect_gpus,
};
use anybipe_sim::TaskConfig;
use anyhow::{Context, Result, bail};
use std::path::PathBuf;

/// Arguments of `anybipe run`.
#[derive(clap::Args)]
pub struct RunArgs {
    /// Task file; its [loop] section overrides the preset's settings.
    #[arg(default_value = "tasks/pointfoot_flat.toml")]
    task: PathBuf,
    /// The LLM (`openai:<model>`, `anthropic:<model>`, `offline`); default: the task's [llm], or
    /// the offline designer when it has none.
    #[arg(long)]
    llm: Option<String>,
    /// The loop's settings before the task's [loop] keys.
    #[arg(long, value_enum, default_value_t = Preset::Quick)]
    preset: Preset,
    /// Run folder (config.toml, manifest.json, iter_<i>/{design,train,eval,logs}, best/).
    #[arg(long, default_value = "runs/run")]
    out: PathBuf,
    /// Continue the run in this folder with its own config (after a crash or kill at any point).
    #[arg(long, conflicts_with_all = ["llm", "out", "preset", "iterations", "k", "train_iterations", "reference_iterations", "envs", "supervisor"])]
    resume: Option<PathBuf>,
    /// Override N (iterations).
    #[arg(long)]
    iterations: Option<usize>,
    /// Override K (candidates per iteration).
    #[arg(long)]
    k: Option<usize>,
    /// Override the training length of each candidate.
    #[arg(long)]
    train_iterations: Option<usize>,
    /// Override the training length of the reference reward R_ref (trained first; its policy
    /// is the first iteration's teacher). 0: as long as a candidate's.
    #[arg(long)]
    reference_iterations: Option<usize>,
    /// Override the envs per training.
    #[arg(long)]
    envs: Option<usize>,
    /// Override the training supervisor.
    #[arg(long, value_enum)]
    supervisor: Option<SupervisorKind>,
}

/// Runs `anybipe run`.
pub fn run(args: RunArgs) -> Result<()> {
    let (out, cfg) = match &args.resume {
        Some(dir) => {
            let file = dir.join(CONFIG_FILE);
            let text = std::fs::read_to_string(&file).with_context(|| {
                format!(
                    "--resume: reading {} (written by `anybipe run`)",
                    file.display()
                )
            })?;
            let cfg: RunConfig = toml::from_str(&text)
                .with_context(|| format!("--resume: {} is not a run config", file.display()))?;
            (dir.clone(), cfg)
        }
        None => {
            if args.out.join(MANIFEST_FILE).exists() || args.out.join(CONFIG_FILE).exists() {
                bail!(
                    "{} already holds a run; continue it with --resume {} or choose another --out",
                    args.out.display(),
                    args.out.display()
                );
            }
            let preset = args.preset;
            let path = crate::simulate::resolve(&args.task);
            let (task, _) = TaskConfig::load(&path)?;
            let mut loop_cfg = LoopConfig::resolve(preset, &path, task.loop_.as_ref())?;
            if let Some(n) = args.iterations {
                loop_cfg.iterations = n;
            }
            if let Some(k) = args.k {
                loop_cfg.k = k;
            }
            if let Some(t) = args.train_iterations {
                loop_cfg.train_iterations = t;
            }
            if let Some(t) = args.reference_iterations {
                loop_cfg.reference_iterations = t;
            }
            if let Some(e) = args.envs {
                loop_cfg.envs = e;
            }
            match args.supervisor {
                Some(SupervisorKind::Fixed) => loop_cfg.supervisor = SupervisorKind::Fixed,
                Some(SupervisorKind::Halving) => {
                    loop_cfg.supervisor = SupervisorKind::Halving;
                    loop_cfg.rungs = loop_cfg.rungs.max(2);
                }
                None => {}
            }
            let cfg = RunConfig {
                task: std::path::absolute(&path)?,
                llm: args.llm.clone(),
                loop_cfg,
            };
            std::fs::create_dir_all(&args.out)
                .with_context(|| format!("creating {}", args.out.display()))?;
            anybipe_runfiles::write_atomic(
                &args.out.join(CONFIG_FILE),
                toml::to_string_pretty(&cfg)?.as_bytes(),
            )?;
            (args.out.clone(), cfg)
        }
    };
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    let gpus = detect_gpus();
    let c = &cfg.loop_cfg;
    println!(
        "run {}: {} iterations x {} candidates, {} training iterations each ({:?} supervisor), top {} to the twin; {} CPU threads{}",
        out.display(),
        c.iterations,
        c.k,
        c.train_iterations,
        c.supervisor,
        c.evaluated(c.k),
        threads,
        if gpus.is_empty() {
            String::new()
        } else {
            format!(", GPUs {}", gpus.join(","))
        }
    );
    let exe = std::env::current_exe().context("locating the anybipe binary")?;
    let mut local;
    let mut slurm = None;
    let scheduler: &mut dyn Scheduler = match c.scheduler {
        SchedulerKind::Local => {
            local = LocalProcesses::new(threads, gpus);
            &mut local
        }
        SchedulerKind::Slurm => {
            let run_dir = std::path::absolute(&out)?;
            println!(
                "scheduler: Slurm{}; probing the cluster (a job that runs this binary on a node and writes into {})",
                if c.slurm.partition.is_empty() {
                    String::new()
                } else {
                    format!(" partition {}", c.slurm.partition)
                },
                run_dir.display()
            );
            let (s, probe) = SlurmScheduler::new(&c.slurm, &run_dir, &exe, c.threads_per_job)
                .context("the Slurm scheduler")?;
            println!(
                "scheduler: the probe job waited {:.0} s in the queue, {:.1} s submission to answer; up to {} jobs at once",
                probe.queued.as_secs_f64(),
                probe.total.as_secs_f64(),
                c.slurm.max_jobs
            );
            slurm.insert(s)
        }
    };
    let t0 = std::time::Instant::now();
    let mut terminal = crate::live::Terminal::new(t0);
    let mut runner = Runner::new(
        exe,
        cfg.task.clone(),
        std::path::absolute(&out)?,
        cfg.loop_cfg.clone(),
        cfg.llm.clone(),
        scheduler,
        &mut terminal,
    );
    let manifest = runner.run()?;
    drop(runner);
    if let Some(s) = &slurm
        && !s.adopted.is_empty()
    {
        println!(
            "scheduler: adopted {} Slurm job(s) of the earlier loop instead of submitting them again: {:?}",
            s.adopted.len(),
            s.adopted
        );
    }
    drop(terminal);
    for it in &manifest.iterations {
        println!(
            "iteration {}: SR {:.0} % -> {:.0} %; best {}; passed SA: {}",
            it.index,
            100.0 * it.success_rate.0,
            100.0 * it.success_rate.1,
            it.best.as_deref().unwrap_or("none"),
            it.best_safe.as_deref().unwrap_or("none")
        );
    }
    match &manifest.best {
        Some(b) => println!(
            "best policy: iteration {} candidate {} (score {:.3}) -> {}/best/policy.onnx, reward {}/best/reward.rs",
            b.iteration,
            b.name,
            b.score,
            out.display(),
            out.display()
        ),
        None => println!(
            "no candidate passed SA's base level; nothing is deployable (see each iteration's eval/)"
        ),
    }
    // The run's work is done and saved; a report that cannot be written is a warning only.
    let report = match crate::report::write(&out, None, &[]) {
        Ok((page, _)) => format!(
            "report: {} (terminal summary: anybipe report {})",
            page.display(),
            out.display()
        ),
        Err(e) => format!(
            "warning: no report ({e:#}); try anybipe report {}",
            out.display()
        ),
    };
    println!(
        "done in {:.0} s; manifest: {}; {report}",
        t0.elapsed().as_secs_f64(),
        out.join(MANIFEST_FILE).display(),
    );
    Ok(())
}
