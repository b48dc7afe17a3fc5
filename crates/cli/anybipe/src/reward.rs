//! `anybipe reward ...`: reward candidates from the command line (check a batch, print the form).
use anybipe_candidates::worker::WorkerCommand;
use anybipe_candidates::{BatchOptions, CandidateInput, check_batch};
use anyhow::{Context, Result, bail};
use std::path::PathBuf;

/// Subcommands of `anybipe reward`.
#[derive(clap::Subcommand)]
pub enum RewardCommand {
    /// Run reward candidates through the whole path: validation, compilation (in parallel),
    /// a smoke check in a sandboxed worker. Prints one line per candidate and the timings;
    /// each candidate's files, report.json and feedback.txt land in <out>/<name>/.
    Check(CheckArgs),
    /// Print the guide to the reward form (what the prompts quote).
    Form,
}

/// Arguments of `anybipe reward check`.
#[derive(clap::Args)]
pub struct CheckArgs {
    /// Candidate source files (Rust, `pub fn <term>(s: &State) -> f32` per term).
    #[arg(required = true)]
    files: Vec<PathBuf>,
    /// Task whose environment the smoke check runs.
    #[arg(long, default_value = "tasks/pointfoot_flat.toml")]
    task: PathBuf,
    /// Batch folder.
    #[arg(long, default_value = "runs/reward-check")]
    out: PathBuf,
    /// Compilations and workers at once (default: all cores).
    #[arg(long)]
    parallel: Option<usize>,
    /// CPU seconds a smoke worker may use.
    #[arg(long, default_value_t = 20)]
    cpu_limit: u64,
}

/// Runs `anybipe reward ...`.
pub fn run(cmd: RewardCommand) -> Result<()> {
    match cmd {
        RewardCommand::Form => {
            print!("{}", anybipe_candidates::GUIDE);
            Ok(())
        }
        RewardCommand::Check(args) => check(args),
    }
}

fn check(args: CheckArgs) -> Result<()> {
    let mut inputs = Vec::new();
    for f in &args.files {
        let source =
            std::fs::read_to_string(f).with_context(|| format!("reading {}", f.display()))?;
        let name = f
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "candidate".into());
        inputs.push(CandidateInput { name, source });
    }
    let task = crate::simulate::resolve(&args.task);
    if !task.is_file() {
        bail!("--task {}: no such file", task.display());
    }
    let mut opts = BatchOptions::new(&args.out, &task, worker_command()?);
    if let Some(p) = args.parallel {
        opts.parallel = p.max(1);
    }
    opts.cpu_seconds = args.cpu_limit;
    let batch = check_batch(&inputs, &opts)?;
    println!(
        "{:<32} {:<15} {:>5} {:>9}  first line of feedback",
        "candidate", "category", "terms", "rustc s"
    );
    for c in &batch.candidates {
        let first = c.headline();
        println!(
            "{:<32} {:<15} {:>5} {:>9}  {}",
            c.name,
            c.category.label(),
            c.terms.len(),
            c.compile_seconds.map_or("-".into(), |s| format!("{s:.2}")),
            first.chars().take(110).collect::<String>()
        );
    }
    let runnable = batch
        .candidates
        .iter()
        .filter(|c| c.category.is_runnable())
        .count();
    let compiled = batch
        .candidates
        .iter()
        .filter(|c| c.compile_seconds.is_some())
        .count();
    println!(
        "{} candidates: {runnable} runnable; compiled {compiled} in {:.2} s wall ({} at once), smoke-checked in {:.2} s; reports in {}",
        batch.candidates.len(),
        batch.compile_wall_seconds,
        opts.parallel,
        batch.smoke_wall_seconds,
        args.out.display()
    );
    Ok(())
}

/// This binary's own hidden `worker` subcommand.
pub fn worker_command() -> Result<WorkerCommand> {
    Ok(WorkerCommand {
        program: std::env::current_exe().context("locating the anybipe binary for its workers")?,
        args: vec!["worker".into()],
    })
}
