//! Shared by the training tests: a small single-threaded point-foot run.
#![allow(dead_code)]
use anybipe_sim::{LocomotionEnv, TaskConfig};
use anybipe_train::reference::from_spec;
use anybipe_train::{TrainConfig, TrainOptions, Trainer};
use std::path::{Path, PathBuf};
use std::sync::Arc;

#[path = "../../../../dev/paths.rs"]
mod paths;
pub use paths::repo;

pub fn out_dir(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// A small, single-threaded point-foot task: 8 envs, short rollouts, small networks.
pub fn small_env(extra_train: &str) -> LocomotionEnv {
    small_env_on(extra_train, 1)
}

/// [`small_env`] stepped on `threads` threads.
pub fn small_env_on(extra_train: &str, threads: usize) -> LocomotionEnv {
    let text = std::fs::read_to_string(repo().join("tasks/pointfoot_flat.toml")).unwrap();
    let mut doc: toml::Table = text.parse().unwrap();
    let env = doc.get_mut("env").and_then(|v| v.as_table_mut()).unwrap();
    env.insert("num_envs".into(), 8.into());
    env.insert("threads".into(), (threads as i64).into());
    let train: toml::Table = format!(
        "num_steps_per_env = 8\nmax_iterations = 4\nsave_interval = 2\n{extra_train}\n[policy]\nactor_hidden_dims = [32, 16]\ncritic_hidden_dims = [32, 16]\n"
    )
    .parse()
    .unwrap();
    doc.insert("train".into(), toml::Value::Table(train));
    let path = repo().join("tasks/pointfoot_flat.toml");
    let (t, r) = TaskConfig::from_str(&path, &toml::to_string(&doc).unwrap()).unwrap();
    LocomotionEnv::new(t, r).unwrap()
}

pub fn reward() -> Arc<dyn anybipe_state::RewardFn> {
    Arc::new(anybipe_rewards::reference::for_robot("pointfoot").unwrap())
}

pub fn train(
    dir: &Path,
    opts: TrainOptions,
    reference: Option<&str>,
    extra: &str,
) -> (Trainer, anybipe_train::Summary) {
    train_on(dir, opts, reference, extra, 1)
}

/// [`train`] on `threads` threads.
pub fn train_on(
    dir: &Path,
    opts: TrainOptions,
    reference: Option<&str>,
    extra: &str,
    threads: usize,
) -> (Trainer, anybipe_train::Summary) {
    let spec = reference.map(str::to_string);
    let build = move |env: &LocomotionEnv, cfg: &TrainConfig| {
        let spec: anybipe_stages::ReferenceSpec = spec.as_deref().unwrap().parse().unwrap();
        from_spec(&spec, env, &cfg.reference)
    };
    let opts = TrainOptions {
        out_dir: dir.to_path_buf(),
        ..opts
    };
    let mut t = Trainer::new(
        small_env_on(extra, threads),
        reward(),
        reference.map(|_| &build as _),
        opts,
    )
    .unwrap();
    let s = t.run(&mut |_| {}).unwrap();
    (t, s)
}
