//! The rewards `train` and `eval` take: the robot's built-in reference reward, or a reward source
//! file turned into a loaded reward (validate and compile it into a folder, enter the sandbox, only
//! `writable` stays writable, and load the library); the latter must run before any thread exists
//! (the sandbox refuses otherwise).
use anybipe_candidates::loaded::LoadedReward;
use anybipe_candidates::sandbox::{self, Policy};
use anybipe_candidates::{Prepared, prepare};
use anyhow::{Context, Result, bail};
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// The robot's human-engineered reward (`rewards/<robot>.rs`) and its source.
pub fn reference_reward(robot: &str) -> Result<(anybipe_rewards::FnTerms, &'static str)> {
    match (
        anybipe_rewards::reference::for_robot(robot),
        anybipe_rewards::reference::source_for_robot(robot),
    ) {
        (Some(r), Some(src)) => Ok((r, src)),
        _ => bail!(
            "robot `{robot}` has no built-in reference reward (shipped: pointfoot, h1, humanoid12); give a reward file with --reward <file.rs>"
        ),
    }
}

/// Compiles `source` (read from `src`) into `dir`, sandboxes this process (writable: `writable`;
/// readable besides: `readable`, the files the run still opens) and loads the library.
pub fn compile_and_load(
    src: &Path,
    source: &str,
    dir: &Path,
    writable: &Path,
    readable: Vec<PathBuf>,
    cpu_limit: Option<u64>,
    memory_limit_gib: u64,
) -> Result<Arc<LoadedReward>> {
    let library = match prepare(source, dir)? {
        Prepared::Ready { library, terms } => {
            println!(
                "reward {}: {} terms compiled ({})",
                src.display(),
                terms.len(),
                terms.join(", ")
            );
            library
        }
        Prepared::Rejected { category, feedback } => {
            bail!(
                "--reward {}: rejected ({}):\n{feedback}",
                src.display(),
                category.label()
            )
        }
    };
    let out = std::path::absolute(writable)
        .with_context(|| format!("resolving {}", writable.display()))?;
    let writable = vec![out];
    let proof = sandbox::enter(&Policy {
        writable: writable.clone(),
        readable,
        cpu_seconds: cpu_limit.unwrap_or(u64::MAX),
        address_space: memory_limit_gib.saturating_mul(1 << 30),
        max_file_size: u64::MAX,
        require_single_thread: true,
    })?;
    println!(
        "sandbox entered ({}); environment cleared",
        proof.describe(&writable)
    );
    Ok(Arc::new(LoadedReward::open(&library, &proof)?))
}
