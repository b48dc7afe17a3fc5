//! `anybipe export`: a checkpoint to the ONNX policy `anybipe train` writes at its end, for a run
//! that was killed before it got there (or to export any iteration's policy).
use anybipe_runfiles::POLICY_FILE;
use anybipe_train::checkpoint::{Checkpoint, export_policy};
use anyhow::{Context, Result};
use std::path::PathBuf;

/// Arguments of `anybipe export`.
#[derive(clap::Args)]
pub struct ExportArgs {
    /// The checkpoint (`model_<it>.ckpt` of a training run folder).
    checkpoint: PathBuf,
    /// Where to write the policy (default: `policy.onnx` beside the checkpoint).
    #[arg(long)]
    out: Option<PathBuf>,
}

/// Runs `anybipe export`.
pub fn run(args: ExportArgs) -> Result<()> {
    let ck = Checkpoint::load(&args.checkpoint)
        .with_context(|| format!("reading the checkpoint {}", args.checkpoint.display()))?;
    let out = args.out.unwrap_or_else(|| {
        args.checkpoint
            .parent()
            .map_or_else(|| PathBuf::from(POLICY_FILE), |d| d.join(POLICY_FILE))
    });
    export_policy(&out, &ck.ac, &ck.obs_norm, &ck.obs_names)
        .with_context(|| format!("writing {}", out.display()))?;
    println!(
        "ONNX policy of iteration {} ({} observations, {} actions): {}",
        ck.iteration,
        ck.obs_names.len(),
        ck.ac.actor.sizes.last().copied().unwrap_or(0),
        out.display()
    );
    Ok(())
}
