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

pub use feet::{FootShape, foot_shape_of, robot_foot_shape};
pub use render::{robot_toml, summary, task_toml};
pub use tree::{Guess, JointGuess, TorqueSource};

use crate::error::SimError;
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
    let settled = settle::settle(&robot_file, &guess)?;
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
