//! The checkpoints of a training folder by name (rsl_rl's `model_<iteration>.ckpt`): the trainer
//! writes them, and the loop asks whether a folder holds one before it resumes it, without
//! reading their contents (those belong to Module 2).
use std::path::{Path, PathBuf};

/// File name of the checkpoint after `iteration` iterations.
pub fn checkpoint_file(iteration: usize) -> String {
    format!("model_{iteration}.ckpt")
}

/// The iteration a checkpoint's file name says (`None`: not a checkpoint's name).
pub fn checkpoint_iteration(file_name: &str) -> Option<usize> {
    file_name
        .strip_prefix("model_")?
        .strip_suffix(".ckpt")?
        .parse()
        .ok()
}

/// Every checkpoint in `dir` with its iteration, by iteration (empty when `dir` cannot be read).
pub fn checkpoints(dir: &Path) -> Vec<(usize, PathBuf)> {
    let mut found: Vec<(usize, PathBuf)> = std::fs::read_dir(dir)
        .into_iter()
        .flatten()
        .filter_map(|e| e.ok())
        .filter_map(|e| {
            let it = checkpoint_iteration(e.file_name().to_str()?)?;
            Some((it, e.path()))
        })
        .collect();
    found.sort();
    found
}

/// The checkpoint with the most iterations in `dir`, if any.
pub fn latest_checkpoint(dir: &Path) -> Option<PathBuf> {
    checkpoints(dir).pop().map(|(_, p)| p)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn a_checkpoint_name_gives_back_its_iteration(it in any::<usize>()) {
            prop_assert_eq!(checkpoint_iteration(&checkpoint_file(it)), Some(it));
        }

        #[test]
        fn only_checkpoint_names_have_an_iteration(name in "(model_)?[a-z_+.0-9]{0,12}(\\.ckpt)?") {
            if checkpoint_iteration(&name).is_some() {
                prop_assert!(name.starts_with("model_") && name.ends_with(".ckpt"), "{}", name);
            }
        }
    }

    #[test]
    fn the_latest_is_the_most_iterations_not_the_last_name() {
        let dir = std::env::temp_dir().join(format!("anybipe-ckpts-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        for it in [9, 10, 100] {
            std::fs::write(dir.join(checkpoint_file(it)), b"").unwrap();
        }
        std::fs::write(dir.join("model_x.ckpt"), b"").unwrap();
        assert_eq!(latest_checkpoint(&dir), Some(dir.join("model_100.ckpt")));
        assert_eq!(checkpoints(&dir).len(), 3);
        std::fs::remove_dir_all(&dir).unwrap();
        assert_eq!(latest_checkpoint(&dir), None);
    }
}
