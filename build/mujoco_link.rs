//! Shared build script of every crate that links MuJoCo: it fails early with the set-up command when
//! the library is missing, and bakes the library folder into the rpath of this crate's binaries,
//! tests and benches so that they run without `LD_LIBRARY_PATH`. It also records the exact compiler
//! (`ANYBIPE_RUSTC_COMMIT`): reward candidates must be compiled by the same one, since they receive
//! `&State` (with its `Vec`s) across a library boundary.
use std::path::PathBuf;

fn main() {
    println!("cargo::rerun-if-env-changed=MUJOCO_DYNAMIC_LINK_DIR");
    let dir = match std::env::var("MUJOCO_DYNAMIC_LINK_DIR") {
        Ok(dir) => PathBuf::from(dir),
        Err(_) => {
            let manifest = PathBuf::from(
                std::env::var("CARGO_MANIFEST_DIR").expect("cargo sets CARGO_MANIFEST_DIR"),
            );
            manifest
                .ancestors()
                .find(|p| p.join(".mujoco").is_dir())
                .map(|p| p.join(".mujoco/lib"))
                .unwrap_or_default()
        }
    };
    if !dir.join("libmujoco.so").exists() {
        panic!(
            "MuJoCo 3.17.0 is not set up ({} has no libmujoco.so): run scripts/setup-mujoco.sh from the repository root",
            dir.display()
        );
    }
    println!("cargo::rustc-link-arg=-Wl,-rpath,{}", dir.display());
    let rustc = std::env::var("RUSTC").unwrap_or_else(|_| "rustc".into());
    let version = std::process::Command::new(&rustc)
        .arg("-vV")
        .output()
        .ok()
        .and_then(|o| String::from_utf8(o.stdout).ok())
        .and_then(|v| {
            v.lines()
                .find_map(|l| l.strip_prefix("commit-hash: ").map(str::to_string))
        })
        .unwrap_or_default();
    println!("cargo::rustc-env=ANYBIPE_RUSTC_COMMIT={version}");
}
