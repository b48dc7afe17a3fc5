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

/// The robot's reference reward R_ref and its source: its own human-engineered one
/// (`rewards/<robot>.rs`: pointfoot, h1, humanoid12), else the generic one for its feet (the robot
/// file's `foot_shape`, or its feet's geoms: `rewards/generic_point.rs` or `generic_flat.rs`).
pub fn reference_reward(
    robot: &anybipe_sim::RobotConfig,
) -> Result<(anybipe_rewards::FnTerms, &'static str)> {
    use anybipe_rewards::reference::{self, Generic};
    if let (Some(r), Some(src)) = (
        reference::for_robot(&robot.name),
        reference::source_for_robot(&robot.name),
    ) {
        return Ok((r, src));
    }
    let shape = anybipe_onboard::robot_foot_shape(robot).with_context(|| {
        format!(
            "robot `{}` has no reward of its own; choosing the generic one by its feet",
            robot.name
        )
    })?;
    let variant = match shape {
        anybipe_sim::config::FootShape::Point => Generic::Point,
        anybipe_sim::config::FootShape::Flat => Generic::Flat,
    };
    let (r, src, file) = reference::generic(variant);
    println!(
        "reward reference: robot `{}` has no reward of its own: the generic {}-foot reward ({file})",
        robot.name,
        shape.key()
    );
    Ok((r, src))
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
