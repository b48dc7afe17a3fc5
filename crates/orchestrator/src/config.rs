//! The task file's `[loop]` section: Algorithm 1's hyperparameters, with the presets `quick` (every
//! stage on 2 cores in minutes) and `paper` (N=5, K=16, c_bs=0.15, temperature 0.4, fixed length).
//! Keys set in the task file override the preset; unknown keys are errors naming the file.
use anybipe_stages::ReferenceSpec;
use serde::{Deserialize, Deserializer, Serialize};
use std::path::{Path, PathBuf};
use std::str::FromStr;

/// A `[loop]` section that cannot be used.
#[derive(Debug, thiserror::Error)]
#[error("{path}: [loop]: {message}")]
pub struct LoopConfigError {
    /// The task file.
    pub path: PathBuf,
    /// What is wrong.
    pub message: String,
}

/// What a run folder's `config.toml` holds: everything needed to resume it (`anybipe run`
/// writes it at the start; `--resume` and the report read it).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunConfig {
    /// The task file (absolute).
    pub task: std::path::PathBuf,
    /// `provider:model`, or None for the task's `[llm]` (or the offline designer).
    pub llm: Option<String>,
    #[serde(rename = "loop")]
    pub loop_cfg: LoopConfig,
}

impl SupervisorKind {
    /// Lower-case name, as in `[loop] supervisor`.
    pub fn name(self) -> &'static str {
        match self {
            SupervisorKind::Fixed => "fixed",
            SupervisorKind::Halving => "halving",
        }
    }
}

/// How long candidates train.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum SupervisorKind {
    /// Every candidate trains the full length, as the paper does.
    Fixed,
    /// Successive halving on E_train.
    Halving,
}

/// The resolved loop settings (what `config.toml` of a run holds).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LoopConfig {
    /// N: iterations of Algorithm 1.
    pub iterations: usize,
    /// K: candidates per iteration.
    pub k: usize,
    /// c_bs: share of the batch evaluated in the twin (the top ceil(c_bs * K) by score).
    pub c_bs: f64,
    /// LLM sampling temperature.
    pub temperature: f64,
    /// Training iterations of each candidate (the full length).
    pub train_iterations: usize,
    /// Envs per training (0: the task's).
    pub envs: usize,
    /// CPU threads per training job.
    pub threads_per_job: usize,
    /// Wall-clock limit per training job (s).
    pub time_limit_s: u64,
    /// Training supervisor and its rungs and survivor share.
    pub supervisor: SupervisorKind,
    pub rungs: usize,
    pub keep: f64,
    /// Round the survivors of a rung up to fill the last wave of jobs that run at once (a
    /// candidate that would leave a slot idle continues: no wall time, more CPU time).
    #[serde(default)]
    pub fill_waves: bool,
    /// The supervisor stops a training as diverged when its action std falls below this
    /// (collapsed exploration) ...
    #[serde(default = "default_min_std")]
    pub divergence_min_std: f64,
    /// ... or its mean episode is at most this many steps (stuck falling at once).
    #[serde(default = "default_min_episode_steps")]
    pub divergence_min_episode_steps: f64,
    /// Train the robot's reference reward first and use its policy as pi_ref.
    pub reference_first: bool,
    /// Training iterations of the reference reward R_ref (0: `train_iterations`). Its policy is
    /// every first-iteration candidate's teacher, so it trains until it walks: a teacher that
    /// stands teaches standing.
    #[serde(default)]
    pub reference_iterations: usize,
    /// R_ref trains with `--until-walks`: a checkpoint every sixth of its length runs in the
    /// twin, and it stops at the first that walks, up to half as long again.
    #[serde(default)]
    pub reference_until_walks: bool,
    /// CPU threads of R_ref's training (0: all the run's; it trains alone).
    #[serde(default)]
    pub reference_threads: usize,
    /// A reference policy of the user's as the first pi_ref (`anybipe train --reference` syntax:
    /// `onnx:<file>`, `checkpoint:<file>`, `sine`, `pd`; files relative to the task file); with
    /// `reference_first` it is the teacher of R_ref's training. Absent: none.
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        deserialize_with = "reference_spec"
    )]
    pub reference: Option<ReferenceSpec>,
    /// A reward of the user's (a reward source file, relative to the task file) the loop starts
    /// from instead of the robot's reference reward: the first design round mutates it, and an
    /// LLM is shown it as the coding reference. Needs `reference_first = false` (with R_ref
    /// trained first, the first round starts from R_ref's code).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub template: Option<PathBuf>,
    /// Seed of the offline designer.
    pub seed: u64,
    /// Reality: a folder of real-robot logs, `<folder>/iter_<i>/<candidate>/*.mcap` (relative to
    /// the task file), evaluated with the twin for candidates that passed SA; absent: none.
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        deserialize_with = "none_if_empty"
    )]
    pub reality_logs: Option<PathBuf>,
    /// Reality: a shell command that deploys a candidate that passed SA in the twin and writes
    /// the state-tracker log of the deployment to `$ANYBIPE_LOG` (it is given `$ANYBIPE_POLICY`,
    /// `$ANYBIPE_TASK`, `$ANYBIPE_ITERATION`, `$ANYBIPE_CANDIDATE`, and `$ANYBIPE_EVALUATION`, the
    /// twin evaluation's folder that `anybipe deploy --evaluation` checks); absent: none.
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        deserialize_with = "none_if_empty"
    )]
    pub deploy_hook: Option<String>,
    /// Where stage jobs run: `local` (child processes of this machine) or `slurm` (batch jobs
    /// of a Slurm cluster, `[loop.slurm]`; the run folder must be on a filesystem the nodes see).
    #[serde(default)]
    pub scheduler: SchedulerKind,
    /// `[loop.slurm]`: the cluster's settings.
    #[serde(default)]
    pub slurm: SlurmConfig,
    /// Render a video of every twin-evaluated policy's flat-ground run for the report (a job
    /// of its own after the evaluation; needs ffmpeg and an offscreen OpenGL, and a failure
    /// costs the report the video only).
    #[serde(default = "default_true")]
    pub videos: bool,
}

fn default_true() -> bool {
    true
}

/// An optional value; `""` is none too, as run folders written before these were options say.
fn none_if_empty<'de, D: Deserializer<'de>, T: FromStr>(d: D) -> Result<Option<T>, D::Error>
where
    T::Err: std::fmt::Display,
{
    match Option::<String>::deserialize(d)? {
        Some(s) if !s.is_empty() => s.parse().map(Some).map_err(serde::de::Error::custom),
        _ => Ok(None),
    }
}

/// `reference`, with the key named in its error.
fn reference_spec<'de, D: Deserializer<'de>>(d: D) -> Result<Option<ReferenceSpec>, D::Error> {
    none_if_empty(d).map_err(|e: D::Error| serde::de::Error::custom(format!("`reference`: {e}")))
}

/// Where stage jobs run.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SchedulerKind {
    #[default]
    Local,
    Slurm,
}

/// `[loop.slurm]`: how stage jobs are submitted to Slurm.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SlurmConfig {
    /// `--partition` (empty: the cluster's default).
    pub partition: String,
    /// `--account` (empty: the user's default).
    pub account: String,
    /// `--qos` (empty: the default).
    pub qos: String,
    /// More `sbatch` options, each one word (`--constraint=avx2`, `--exclude=node07`).
    pub extra: Vec<String>,
    /// The most jobs queued or running at once (the rest wait in the loop).
    pub max_jobs: usize,
    /// Seconds between two looks at the queue (`squeue`).
    pub poll_s: f64,
    /// `--mem-per-cpu` in MB (0: the cluster's default, which on some clusters is a whole node).
    pub mem_per_cpu_mb: u64,
    /// GPUs per training job (`--gres=gpu:N`; 0: none).
    pub gpus: u32,
    /// How long the start-up probe job may wait in the queue and run (s).
    pub probe_timeout_s: f64,
}

impl Default for SlurmConfig {
    fn default() -> Self {
        Self {
            partition: String::new(),
            account: String::new(),
            qos: String::new(),
            extra: Vec::new(),
            max_jobs: 16,
            poll_s: 5.0,
            mem_per_cpu_mb: 2048,
            gpus: 0,
            probe_timeout_s: 600.0,
        }
    }
}

fn default_min_std() -> f64 {
    crate::training_supervisor::Divergence::default().min_std
}

fn default_min_episode_steps() -> f64 {
    crate::training_supervisor::Divergence::default().min_episode_steps
}

/// The two presets.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Preset {
    /// Every stage on 2 cores in minutes.
    Quick,
    /// N=5, K=16, c_bs=0.15, fixed length.
    Paper,
}

impl Preset {
    /// The preset's settings.
    pub fn config(self) -> LoopConfig {
        match self {
            Preset::Quick => LoopConfig {
                iterations: 2,
                k: 4,
                c_bs: 0.5,
                temperature: 0.4,
                // A candidate with a walking teacher walks in the twin after 500-1000 iterations;
                // R_ref needs about 3000 to walk from scratch (docs/results/main_job.md).
                train_iterations: 1000,
                envs: 128,
                threads_per_job: 1,
                time_limit_s: 900,
                supervisor: SupervisorKind::Halving,
                rungs: 2,
                keep: 0.5,
                fill_waves: false,
                divergence_min_std: default_min_std(),
                divergence_min_episode_steps: default_min_episode_steps(),
                reference_first: true,
                reference_iterations: 3000,
                reference_until_walks: true,
                reference_threads: 0,
                reference: None,
                template: None,
                seed: 1,
                reality_logs: None,
                deploy_hook: None,
                scheduler: SchedulerKind::Local,
                slurm: SlurmConfig::default(),
                videos: true,
            },
            // The paper's settings; the rest (temperature 0.4, R_ref first, ...) as in quick.
            Preset::Paper => LoopConfig {
                iterations: 5,
                k: 16,
                c_bs: 0.15,
                train_iterations: 3000,
                envs: 0,
                time_limit_s: 6 * 3600,
                supervisor: SupervisorKind::Fixed,
                rungs: 1,
                keep: 1.0,
                reference_iterations: 0,
                ..Preset::Quick.config()
            },
        }
    }
}

impl LoopConfig {
    /// The preset overridden by the task file's `[loop]` keys.
    pub fn resolve(
        preset: Preset,
        path: &Path,
        table: Option<&toml::Table>,
    ) -> Result<Self, LoopConfigError> {
        let err = |message: String| LoopConfigError {
            path: path.to_path_buf(),
            message,
        };
        let base = toml::Value::try_from(preset.config()).map_err(|e| err(e.to_string()))?;
        let mut merged = base.as_table().cloned().unwrap_or_default();
        if let Some(t) = table {
            for (k, v) in t {
                // An unknown key is refused below: `LoopConfig` denies unknown fields, and
                // serde's message names the key and every known one (the options too).
                merged.insert(k.clone(), v.clone());
            }
        }
        let mut cfg: Self = toml::Value::Table(merged)
            .try_into()
            .map_err(|e: toml::de::Error| err(e.message().to_string()))?;
        if cfg.iterations == 0 || cfg.k == 0 || cfg.train_iterations == 0 {
            return Err(err(
                "`iterations`, `k` and `train_iterations` must be at least 1".into(),
            ));
        }
        // Written so that NaN is out of range too.
        let share = |x: f64| x > 0.0 && x <= 1.0;
        if !share(cfg.c_bs) || !share(cfg.keep) {
            return Err(err("`c_bs` and `keep` must be in (0, 1]".into()));
        }
        if cfg.slurm.max_jobs == 0 || !(cfg.slurm.poll_s > 0.0 && cfg.slurm.poll_s.is_finite()) {
            return Err(err(
                "`slurm.max_jobs` must be at least 1 and `slurm.poll_s` positive".into(),
            ));
        }
        if let Some(bad) = cfg.slurm.extra.iter().find(|o| !o.starts_with('-')) {
            return Err(err(format!(
                "`slurm.extra`: `{bad}` is not an sbatch option (each entry is one `--name=value`)"
            )));
        }
        let base = path.parent().unwrap_or(Path::new("."));
        cfg.reality_logs = cfg.reality_logs.map(|d| base.join(d));
        if let Some(spec) = cfg.reference.take() {
            let spec = spec.relative_to(base);
            if let Some(file) = spec.file().filter(|f| !f.is_file()) {
                return Err(err(format!(
                    "`reference`: {} file {} does not exist",
                    spec.kind(),
                    file.display()
                )));
            }
            cfg.reference = Some(spec);
        }
        if let Some(file) = cfg.template.take() {
            let file = base.join(file);
            if cfg.reference_first {
                return Err(err(format!(
                    "`template` ({}) needs `reference_first = false`: with R_ref trained first, the first round starts from R_ref's code",
                    file.display()
                )));
            }
            if !file.is_file() {
                return Err(err(format!(
                    "`template`: reward file {} does not exist",
                    file.display()
                )));
            }
            cfg.template = Some(file);
        }
        Ok(cfg)
    }

    /// R_ref's training length.
    pub fn reference_target(&self) -> usize {
        if self.reference_iterations == 0 {
            self.train_iterations
        } else {
            self.reference_iterations
        }
    }

    /// How many of a batch of `k` go to the twin: ceil(c_bs * k), at least one.
    pub fn evaluated(&self, k: usize) -> usize {
        ((self.c_bs * k as f64).ceil() as usize).clamp(1, k.max(1))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn task_keys_override_the_preset_and_unknown_keys_are_named() {
        let path = Path::new("tasks/x.toml");
        let t: toml::Table = toml::from_str("k = 8\nc_bs = 0.25").unwrap();
        let c = LoopConfig::resolve(Preset::Paper, path, Some(&t)).unwrap();
        assert_eq!((c.k, c.iterations, c.c_bs), (8, 5, 0.25));
        assert_eq!(c.evaluated(8), 2);
        assert_eq!(
            Preset::Paper.config().evaluated(16),
            3,
            "the paper's top 15 % of 16"
        );
        let t: toml::Table = toml::from_str("candidates = 8").unwrap();
        let e = LoopConfig::resolve(Preset::Quick, path, Some(&t))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("tasks/x.toml")
                && e.contains("unknown field `candidates`")
                && e.contains("deploy_hook"),
            "{e}"
        );
        let t: toml::Table = toml::from_str("c_bs = 0.0").unwrap();
        assert!(LoopConfig::resolve(Preset::Quick, path, Some(&t)).is_err());
        let t: toml::Table = toml::from_str("reality_logs = \"logs\"").unwrap();
        let c = LoopConfig::resolve(Preset::Quick, path, Some(&t)).unwrap();
        assert_eq!(
            c.reality_logs.as_deref(),
            Some(Path::new("tasks/logs")),
            "relative to the task file"
        );
        // R_ref trains longer than a candidate in the quick preset; 0 means as long.
        assert_eq!(Preset::Quick.config().reference_target(), 3000);
        let t: toml::Table = toml::from_str("reference_iterations = 0").unwrap();
        let c = LoopConfig::resolve(Preset::Quick, path, Some(&t)).unwrap();
        assert_eq!(c.reference_target(), c.train_iterations);
        for (spec, wanted) in [
            ("sine", Ok(Some(ReferenceSpec::Sine))),
            ("", Ok(None)),
            (
                "onnx:nowhere.onnx",
                Err("onnx file tasks/nowhere.onnx does not exist"),
            ),
            (
                "pid",
                Err("`reference`: `pid`: expected onnx:<file>, checkpoint:<file>, sine or pd"),
            ),
        ] {
            let t: toml::Table = toml::from_str(&format!("reference = \"{spec}\"")).unwrap();
            let got = LoopConfig::resolve(Preset::Quick, path, Some(&t))
                .map(|c| c.reference)
                .map_err(|e| e.to_string());
            match wanted {
                Ok(w) => assert_eq!(got.unwrap(), w),
                Err(w) => assert!(got.as_ref().unwrap_err().contains(w), "{got:?}"),
            }
        }
        // A template of the user's: relative to the task file, it must exist, and it starts the
        // loop only without R_ref first.
        let dir = std::env::temp_dir().join(format!("anybipe-template-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("mine.rs"), "").unwrap();
        let task = dir.join("task.toml");
        let resolve = |keys: &str| {
            let t: toml::Table = toml::from_str(keys).unwrap();
            LoopConfig::resolve(Preset::Quick, &task, Some(&t)).map_err(|e| e.to_string())
        };
        let c = resolve("template = \"mine.rs\"\nreference_first = false").unwrap();
        assert_eq!(c.template, Some(dir.join("mine.rs")));
        let e = resolve("template = \"mine.rs\"").unwrap_err();
        assert!(
            e.contains("task.toml") && e.contains("needs `reference_first = false`"),
            "{e}"
        );
        let e = resolve("template = \"gone.rs\"\nreference_first = false").unwrap_err();
        assert!(e.contains("gone.rs does not exist"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
