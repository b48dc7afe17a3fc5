//! `anybipe init`: a robot file and a starter task inferred from a vendor's MJCF or URDF, so a new
//! robot trains in minutes instead of an afternoon of reading its model. Everything here is a
//! proposal the user confirms: [`Proposal::notes`] says what was guessed and how.
//!
//! The steps: [`tree`] reads the kinematic tree (base, actuated joints and their limits, feet,
//! legs, upper body, passive joints, closed loops), [`feet`] classifies the feet (point or flat,
//! also what picks the generic reference reward), [`settle`] measures the standing height under PD
//! in MuJoCo, [`render`] writes the two TOML files.
pub mod feet;
mod pose;
mod render;
pub mod settle;
pub mod tree;

pub use feet::{foot_shape_of, robot_foot_shape};
pub use render::{robot_toml, summary, task_toml};
pub use tree::{Guess, JointGuess, TorqueSource};

use anybipe_sim::SimError;
use std::path::{Path, PathBuf};

/// Why `init` refused an input, naming the file and the reason.
#[derive(Debug, thiserror::Error)]
pub enum OnboardError {
    /// Neither an MJCF nor a URDF MuJoCo can load.
    #[error("{path}: not a robot model: {reason}")]
    NotAModel { path: PathBuf, reason: String },
    /// No floating base to train a walking robot on.
    #[error("{path}: no free base: {reason}")]
    NoFreeBase { path: PathBuf, reason: String },
    /// Nothing to drive.
    #[error("{path}: no actuators: {reason}")]
    NoActuators { path: PathBuf, reason: String },
    /// No foot could be found.
    #[error("{path}: no feet: {reason}")]
    NoFeet { path: PathBuf, reason: String },
    /// An output file exists and `--force` was not given.
    #[error("{path} already exists (give --force to overwrite it)")]
    Exists { path: PathBuf },
    /// Writing an output failed.
    #[error("cannot write {path}: {source}")]
    Write {
        path: PathBuf,
        source: std::io::Error,
    },
    /// The written files do not load or build (a bug of the inference, or a model it cannot handle).
    #[error("the written robot file does not load: {0}")]
    Load(#[from] SimError),
}

/// What `init` writes where.
#[derive(Debug, Clone)]
pub struct Options {
    /// The vendor's model file.
    pub model: PathBuf,
    /// Folder of the robot file and the starter task.
    pub out: PathBuf,
    /// Robot name (file stem or the model's own name when absent).
    pub name: String,
    /// Overwrite existing files.
    pub force: bool,
}

/// What `init` wrote and measured.
#[derive(Debug, Clone)]
pub struct Written {
    pub guess: Guess,
    pub settle: settle::Settled,
    pub robot_file: PathBuf,
    pub task_file: PathBuf,
}

/// The default robot name of a model file: its stem, lower case, with anything but letters, digits
/// and `_` as `_` (a name is also a file name and a TOML string).
pub fn default_name(model: &Path) -> String {
    let stem = model
        .file_stem()
        .map(|s| s.to_string_lossy().to_string())
        .unwrap_or_else(|| "robot".into());
    sanitize(&stem)
}

fn sanitize(s: &str) -> String {
    let out: String = s
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() {
                c.to_ascii_lowercase()
            } else {
                '_'
            }
        })
        .collect();
    if out.is_empty() { "robot".into() } else { out }
}

/// The path of `target` relative to the folder `from` (both made absolute first), so a robot file
/// names its model relatively and meshes keep resolving next to the vendor's file.
pub fn relative_path(from: &Path, target: &Path) -> PathBuf {
    let abs = |p: &Path| std::path::absolute(p).unwrap_or_else(|_| p.to_path_buf());
    let (from, target) = (abs(from), abs(target));
    let f: Vec<_> = from.components().collect();
    let t: Vec<_> = target.components().collect();
    let common = f.iter().zip(&t).take_while(|(a, b)| a == b).count();
    let mut out = PathBuf::new();
    for _ in common..f.len() {
        out.push("..");
    }
    for c in &t[common..] {
        out.push(c.as_os_str());
    }
    out
}

fn write_new(path: &Path, text: &str, force: bool) -> Result<(), OnboardError> {
    if path.exists() && !force {
        return Err(OnboardError::Exists { path: path.into() });
    }
    std::fs::write(path, text).map_err(|source| OnboardError::Write {
        path: path.into(),
        source,
    })
}

/// Share of the geometric standing height beyond which legs folding under PD count as gains
/// that cannot hold the pose.
pub const FOLD_SHARE: f64 = 0.10;

/// The physics step `init` proposes for a model that steps finer (legged_gym's and the shipped
/// robots'): a 0.002 s model costs 2.5x its physics per policy step. The twin checks every
/// policy at 0.001 s, so a step too coarse for the robot shows there as a policy that falls.
pub const COARSE_DT: f64 = 0.005;

/// Settled heights at the two steps may differ by this much (m) for the coarse one to be
/// proposed; and released, the robot must stay up as long (within this many s).
const COARSE_HEIGHT_TOL: f64 = 0.01;
const COARSE_UPRIGHT_TOL: f64 = 0.25;

/// Infers the robot, writes `robot.toml` and `<name>_flat.toml` into `out`, measures the standing
/// height in MuJoCo with the written files and rewrites the robot file with it.
pub fn init(options: &Options) -> Result<Written, OnboardError> {
    let mut guess = tree::infer(&options.model)?;
    let robot_file = options.out.join("robot.toml");
    let task_file = options.out.join(format!("{}_flat.toml", options.name));
    for p in [&robot_file, &task_file] {
        if p.exists() && !options.force {
            return Err(OnboardError::Exists { path: p.clone() });
        }
    }
    std::fs::create_dir_all(&options.out).map_err(|source| OnboardError::Write {
        path: options.out.clone(),
        source,
    })?;
    let model_rel = relative_path(&options.out, &options.model);
    let write_robot = |height: f64| {
        write_new(
            &robot_file,
            &robot_toml(&options.name, &model_rel, &guess, height),
            true,
        )
    };
    write_robot(guess.geometric_height)?;
    write_new(&task_file, &task_toml(&options.name, &guess), options.force)?;
    let settled = settle::settle(&robot_file, &guess, None)?;
    if guess.timestep < COARSE_DT - 1e-12 && guess.loops.is_empty() {
        propose_coarse_step(&robot_file, &mut guess, &settled);
        if guess.sim_dt.is_some() {
            write_new(&task_file, &task_toml(&options.name, &guess), true)?;
        }
    }
    // Legs that fold far under PD say the starter gains cannot hold the pose; spawning at the
    // folded height would start every episode with the feet in the ground.
    let height = if settled.height < (1.0 - FOLD_SHARE) * guess.geometric_height {
        guess.notes.push(format!(
            "under PD the legs fold from {:.3} m to {:.3} m: the starter gains do not hold the default pose; nominal_base_height is the geometric {:.3} m (a lower spawn would put the feet in the ground): raise kp in robot.toml and watch it with `anybipe sim`",
            guess.geometric_height, settled.height, guess.geometric_height
        ));
        guess.geometric_height
    } else {
        settled.height
    };
    let write_robot = |height: f64| {
        write_new(
            &robot_file,
            &robot_toml(&options.name, &model_rel, &guess, height),
            true,
        )
    };
    write_robot(height)?;
    Ok(Written {
        guess,
        settle: settled,
        robot_file,
        task_file,
    })
}

/// Settles the robot again at [`COARSE_DT`] and proposes it as the task's `sim_dt` when it
/// stands as it does at the model's own step; either way a note says what was chosen and why.
fn propose_coarse_step(robot_file: &Path, guess: &mut Guess, fine: &settle::Settled) {
    let verdict = match settle::settle(robot_file, guess, Some(COARSE_DT)) {
        Err(e) => Err(format!("settling at it failed ({e})")),
        Ok(coarse) => {
            let dh = (coarse.height - fine.height).abs();
            if dh > COARSE_HEIGHT_TOL {
                Err(format!(
                    "settled at it the base stands {dh:.3} m off the model step's height"
                ))
            } else if coarse.upright_s < fine.upright_s - COARSE_UPRIGHT_TOL {
                Err(format!(
                    "released at it the robot stays up {:.2} s against {:.2} s",
                    coarse.upright_s, fine.upright_s
                ))
            } else {
                Ok(dh)
            }
        }
    };
    match verdict {
        Ok(dh) => {
            guess.sim_dt = Some(COARSE_DT);
            guess.notes.push(format!(
                "sim_dt = {COARSE_DT} s (legged_gym's) instead of the model's {} s: {:.1}x less physics per policy step; settled at both steps the base height agrees within {:.2} mm; the twin runs every policy at 0.001 s, so a step too coarse shows there (remove sim_dt from the task to train at the model's step)",
                guess.timestep,
                COARSE_DT / guess.timestep,
                dh * 1000.0
            ));
        }
        Err(why) => guess.notes.push(format!(
            "sim_dt stays the model's {} s: {COARSE_DT} s would cost {:.1}x less physics, but {why}",
            guess.timestep,
            COARSE_DT / guess.timestep
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn relative_paths_climb_out_of_the_robot_folder() {
        assert_eq!(
            relative_path(Path::new("/a/robots/x"), Path::new("/a/vendor/x/x.xml")),
            PathBuf::from("../../vendor/x/x.xml")
        );
        assert_eq!(
            relative_path(Path::new("/a/b"), Path::new("/a/b/m.xml")),
            PathBuf::from("m.xml")
        );
    }

    #[test]
    fn names_are_safe_file_and_toml_names() {
        assert_eq!(
            default_name(Path::new("/x/Unitree-H1.v2.xml")),
            "unitree_h1_v2"
        );
        assert_eq!(sanitize(""), "robot");
    }
}
