//! Paths of the integration tests, one file for every crate's tests (included with `#[path]`, as
//! `python_env.rs` is): the checkout's root and scratch folders.
#![allow(dead_code)] // each test binary uses a part
use std::path::{Path, PathBuf};

/// The repository root: the nearest folder above the including crate that holds the workspace's
/// `Cargo.lock`, so a crate's depth in the tree does not matter.
pub fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .ancestors()
        .find(|d| d.join("Cargo.lock").is_file())
        .expect("no Cargo.lock above the crate: not inside the checkout")
        .canonicalize()
        .expect("repo root")
}

/// A fresh scratch folder under the target directory (real files, removed on the next run).
pub fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("scratch dir");
    dir
}
