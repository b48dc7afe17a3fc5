//! The training run (rsl_rl's `OnPolicyRunner`): collect a rollout, update, log, checkpoint,
//! and at the end export the actor to ONNX.
use crate::checkpoint::Checkpoint;
use crate::config::TrainConfig;
use crate::error::TrainError;
use crate::nn::Par;
use crate::normalizer::Normalizer;
use crate::ppo::{ActorCritic, Ppo, Rollout, UpdateStats, normal};
use crate::reference::ReferencePolicy;
use crate::walk::WalkCheck;
use anybipe_rewards::monitor;
use anybipe_rewards::reflection::{Reflection, Sample, sample_iterations};
use anybipe_rng::Rng;
use anybipe_runfiles::{REFLECTION_FILE, WALKED_FILE, Walked};
use anybipe_sim::LocomotionEnv;
use anybipe_state::RewardFn;
use anybipe_tensorboard::writer::EventWriter;
use std::collections::VecDeque;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

/// Episodes kept for the rolling means of the logs (rsl_rl keeps 100).
const WINDOW: usize = 100;

/// How to run.
#[derive(Debug, Clone, Default)]
pub struct TrainOptions {
    /// Run folder: checkpoints, TensorBoard events, the ONNX policy.
    pub out_dir: PathBuf,
    /// Continue from the latest checkpoint in `out_dir`.
    pub resume: bool,
    /// Stop after this many iterations in total even if the config asks for more (a deliberate
    /// interruption, as if the run were killed after its checkpoint).
    pub stop_after: Option<usize>,
    /// Override of `[train] max_iterations`.
    pub max_iterations: Option<usize>,
    /// Stop once the rolling E_train per episode (`mean_success`) reaches this value: the
    /// time-to-walk benchmark's threshold.
    pub until_success: Option<f32>,
    /// With a walk check set ([`Trainer::set_walk_check`]): check every this many iterations
    /// (a checkpoint is saved there too) and stop at the first policy that walks.
    pub walk_check_every: Option<usize>,
}

/// Why a run ended before `max_iterations`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum EarlyStop {
    /// A signal (SIGINT, SIGTERM) asked it to ([`crate::stop`]).
    Signal(i32),
    /// E_train per episode reached `until_success` at this iteration.
    Success {
        /// The threshold.
        threshold: f32,
    },
    /// The policy of this iteration walks in the twin (`Summary::walked` says when).
    Walks,
}

/// What one iteration measured.
#[derive(Debug, Clone, Default)]
pub struct IterationLog {
    pub iteration: usize,
    pub max_iterations: usize,
    pub env_steps_per_s: f64,
    pub mean_reward: f32,
    pub mean_episode_length: f32,
    /// Rolling mean of E_train per episode, normalised by the episode length (upper bound 1).
    pub mean_success: f32,
    pub collection_s: f64,
    pub learning_s: f64,
    /// CPU seconds (summed over the env threads) inside the reward's terms.
    pub reward_s: f64,
    /// CPU seconds (summed over the env threads) inside MuJoCo's `mj_step`: the floor of the
    /// collection that no trainer on the same physics can go below.
    pub physics_s: f64,
    pub total_s: f64,
    pub eta_s: f64,
    pub beta: f32,
    pub mean_std: f32,
    pub losses: UpdateStats,
    pub terrain_level: f64,
}

/// The whole run, summed.
#[derive(Debug, Clone, Default)]
pub struct Summary {
    pub iterations: usize,
    pub total_steps: u64,
    pub total_seconds: f64,
    pub collection_s: f64,
    pub learning_s: f64,
    pub reward_s: f64,
    pub physics_s: f64,
    pub final_log: IterationLog,
    pub checkpoint: Option<PathBuf>,
    pub onnx: Option<PathBuf>,
    /// The reward reflection: ten samples of every term and monitor term over the run.
    pub reflection: Reflection,
    /// Why the run ended early, if it did (it still saved a checkpoint and the ONNX policy).
    pub early_stop: Option<EarlyStop>,
    /// Seconds spent in walk checks this session (not in `total_seconds`).
    pub walk_check_s: f64,
    /// The first checked policy that walked.
    pub walked: Option<Walked>,
}

/// Builds the teacher for the env and config a run has (after a resume, from the same spec).
pub type BuildReference =
    dyn Fn(&LocomotionEnv, &TrainConfig) -> Result<Box<dyn ReferencePolicy>, TrainError>;

/// What one rollout gave besides the rollout storage: the finished episodes' term and monitor
/// sums, their count, and the seconds it took.
struct Collected {
    term_sums: Vec<f64>,
    monitor_sums: Vec<f64>,
    finished: usize,
    seconds: f64,
}

/// A training run in progress.
pub struct Trainer {
    pub env: LocomotionEnv,
    pub cfg: TrainConfig,
    pub ac: ActorCritic,
    ppo: Ppo,
    obs_norm: Normalizer,
    critic_norm: Normalizer,
    rng: Rng,
    rollout: Rollout,
    reference: Option<Box<dyn ReferencePolicy>>,
    writer: EventWriter,
    opts: TrainOptions,
    iteration: usize,
    total_steps: u64,
    total_seconds: f64,
    recent_returns: VecDeque<f32>,
    recent_lengths: VecDeque<f32>,
    recent_success: VecDeque<f32>,
    par: Par,
    reflection: Reflection,
    /// Per-second episode means of the terms and monitor terms of the last iteration that ended episodes.
    last_means: Option<(Vec<f64>, Vec<f64>)>,
    /// Who answers `--until-walks`' question (none: never asked).
    walk_check: Option<Box<WalkCheck>>,
}

impl Trainer {
    /// Sets up a run of `env` (built from its task) with `reward`; `reference` builds pi_ref from the env.
    pub fn new(
        mut env: LocomotionEnv,
        reward: Arc<dyn RewardFn>,
        reference: Option<&BuildReference>,
        opts: TrainOptions,
    ) -> Result<Self, TrainError> {
        let task_path = env.task().path.clone();
        let mut cfg = TrainConfig::from_task(&task_path, env.task().train.as_ref())?;
        if let Some(m) = opts.max_iterations {
            cfg.max_iterations = m;
        }
        env.set_reward(Some(reward));
        env.set_monitor(Some(Arc::new(monitor::terms())));
        let reference = match reference {
            Some(build) => Some(build(&env, &cfg)?),
            None => None,
        };
        let (no, nc, na) = (
            env.layout().num_obs(),
            env.layout().num_privileged(),
            env.num_actions(),
        );
        let mut rng = Rng::new(cfg.seed, 0x7a1);
        let p = &cfg.policy;
        let ac = ActorCritic::new(
            no,
            nc,
            na,
            &p.actor_hidden_dims,
            &p.critic_hidden_dims,
            p.activation,
            p.init_noise_std,
            &mut rng,
        );
        let threads = if cfg.threads == 0 {
            env.threads()
        } else {
            cfg.threads
        };
        let par = if threads <= 1 {
            Par::Seq
        } else {
            Par::Threads(threads)
        };
        // Never overwrite a run the user already has: a folder with checkpoints is resumed or refused.
        if !opts.resume
            && let Some(existing) = Checkpoint::latest(&opts.out_dir)
        {
            return Err(TrainError::Config {
                path: opts.out_dir.clone(),
                message: format!(
                    "already holds a run ({}); resume it with --resume or choose another --out",
                    existing.display()
                ),
            });
        }
        std::fs::create_dir_all(&opts.out_dir).map_err(|e| TrainError::io(&opts.out_dir, e))?;
        let writer = EventWriter::create(&opts.out_dir)?;
        let mut t = Self {
            ppo: Ppo::new(cfg.algorithm.clone(), ac.params.len()),
            obs_norm: Normalizer::new(no, cfg.empirical_normalization),
            critic_norm: Normalizer::new(nc, cfg.empirical_normalization),
            rollout: Rollout::new(
                env.num_envs(),
                cfg.num_steps_per_env,
                no,
                nc,
                na,
                reference.is_some(),
            ),
            ac,
            rng,
            reference,
            writer,
            iteration: 0,
            total_steps: 0,
            total_seconds: 0.0,
            recent_returns: VecDeque::new(),
            recent_lengths: VecDeque::new(),
            recent_success: VecDeque::new(),
            par,
            reflection: Reflection::new(
                env.term_names().to_vec(),
                monitor::NAMES.iter().map(|n| n.to_string()).collect(),
            ),
            last_means: None,
            walk_check: None,
            env,
            cfg,
            opts,
        };
        if t.cfg.algorithm.symmetry_cfg.use_data_augmentation {
            t.ppo.mirror = Some(t.env.mirror()?);
        }
        if t.opts.resume
            && let Some(path) = Checkpoint::latest(&t.opts.out_dir)
        {
            t.restore(&path)?;
        }
        Ok(t)
    }

    /// The run's configuration as logged at its start.
    pub fn describe(&self) -> String {
        let task = self.env.task();
        format!(
            "task {} ({}), robot {}, {} envs, {} threads\nreward terms: {}\nreference: {}\n{}[train]\n{}",
            task.name,
            task.path.display(),
            self.env.robot().robot.name,
            self.env.num_envs(),
            self.env.threads(),
            self.env.term_names().join(", "),
            self.reference
                .as_ref()
                .map_or("none".into(), |r| r.describe()),
            self.ppo.mirror.as_ref().map_or(String::new(), |m| format!(
                "symmetry augmentation, mirror pairs: {}\n",
                m.pairs.join(", ")
            )),
            self.cfg.to_toml()
        )
    }

    /// Stop at the first checkpoint (every `TrainOptions::walk_check_every` iterations) whose
    /// policy `check` says walks.
    pub fn set_walk_check(&mut self, check: Box<WalkCheck>) {
        self.walk_check = Some(check);
    }

    /// Iterations completed so far.
    pub fn iteration(&self) -> usize {
        self.iteration
    }

    /// Runs to `max_iterations` (or `stop_after`), calling `progress` after each iteration.
    pub fn run(
        &mut self,
        progress: &mut (dyn FnMut(&IterationLog) + Send),
    ) -> Result<Summary, TrainError> {
        let pool = self.env.pool();
        pool.install(|| self.run_inner(progress))
    }

    fn run_inner(
        &mut self,
        progress: &mut (dyn FnMut(&IterationLog) + Send),
    ) -> Result<Summary, TrainError> {
        if self.iteration == 0 {
            self.writer.add_text("config", 0, &self.describe())?;
        }
        let end = self
            .opts
            .stop_after
            .map_or(self.cfg.max_iterations, |s| s.min(self.cfg.max_iterations));
        let mut summary = Summary::default();
        let start_it = self.iteration;
        let mut last_ckpt = None;
        while self.iteration < end {
            let log = self.iterate()?;
            summary.collection_s += log.collection_s;
            summary.learning_s += log.learning_s;
            summary.reward_s += log.reward_s;
            summary.physics_s += log.physics_s;
            progress(&log);
            if let Some(signal) = crate::stop::requested() {
                summary.early_stop = Some(EarlyStop::Signal(signal));
            } else if let Some(threshold) = self.opts.until_success
                && log.mean_success >= threshold
            {
                summary.early_stop = Some(EarlyStop::Success { threshold });
            }
            let done = self.iteration == end || summary.early_stop.is_some();
            let check_due = self.walk_check.is_some()
                && summary.early_stop.is_none()
                && self
                    .opts
                    .walk_check_every
                    .is_some_and(|n| self.iteration.is_multiple_of(n.max(1)));
            if self.iteration.is_multiple_of(self.cfg.save_interval.max(1)) || done || check_due {
                let path = self
                    .opts
                    .out_dir
                    .join(Checkpoint::file_name(self.iteration));
                self.checkpoint().save(&path)?;
                last_ckpt = Some(path);
            }
            if check_due {
                self.check_walking(&mut summary)?;
            }
            summary.final_log = log;
            if summary.early_stop.is_some() {
                break;
            }
        }
        self.writer.flush()?;
        summary.iterations = self.iteration - start_it;
        summary.total_steps = self.total_steps;
        summary.total_seconds = self.total_seconds;
        summary.checkpoint = last_ckpt;
        let onnx = self.opts.out_dir.join(anybipe_runfiles::POLICY_FILE);
        self.export_onnx(&onnx)?;
        summary.onnx = Some(onnx);
        summary.reflection = self.reflection.clone();
        Ok(summary)
    }

    /// Exports this iteration's policy and asks the walk check about it; a policy that walks
    /// ends the run here (its checkpoint is already saved).
    fn check_walking(&mut self, summary: &mut Summary) -> Result<(), TrainError> {
        let t0 = Instant::now();
        let onnx = crate::walk::policy_path(&self.opts.out_dir, self.iteration);
        if let Some(dir) = onnx.parent() {
            std::fs::create_dir_all(dir).map_err(|e| TrainError::io(dir, e))?;
        }
        self.export_onnx(&onnx)?;
        let Some(check) = self.walk_check.as_mut() else {
            return Ok(());
        };
        let verdict = check(self.iteration, &onnx);
        summary.walk_check_s += t0.elapsed().as_secs_f64();
        if verdict.walks {
            let walked = Walked {
                iteration: self.iteration,
                env_steps: self.total_steps,
                train_seconds: self.total_seconds,
                summary: verdict.summary,
            };
            let file = self.opts.out_dir.join(WALKED_FILE);
            anybipe_runfiles::write_json(&file, &walked)?;
            summary.early_stop = Some(EarlyStop::Walks);
            summary.walked = Some(walked);
        }
        Ok(())
    }

    /// One iteration: rollout, returns, update, logs.
    fn iterate(&mut self) -> Result<IterationLog, TrainError> {
        let reward0 = self.env.reward_seconds();
        let physics0 = self.env.physics_seconds();
        let c = self.collect()?;
        let (losses, beta, learning_s) = self.learn()?;
        let (collection_s, finished) = (c.seconds, c.finished);
        let (finished_sums, finished_monitor) = (c.term_sums, c.monitor_sums);
        let episode_s = self.env.task().env.episode_length_s as f32;
        let n = self.env.num_envs();
        self.iteration += 1;
        let steps = (n * self.cfg.num_steps_per_env) as u64;
        self.total_steps += steps;
        let total_s = collection_s + learning_s;
        self.total_seconds += total_s;
        let mean = |q: &VecDeque<f32>| {
            if q.is_empty() {
                0.0
            } else {
                q.iter().sum::<f32>() / q.len() as f32
            }
        };
        let remaining = self.cfg.max_iterations.saturating_sub(self.iteration) as f64;
        let log = IterationLog {
            iteration: self.iteration,
            max_iterations: self.cfg.max_iterations,
            env_steps_per_s: steps as f64 / total_s,
            mean_reward: mean(&self.recent_returns),
            mean_episode_length: mean(&self.recent_lengths),
            mean_success: mean(&self.recent_success),
            collection_s,
            learning_s,
            reward_s: self.env.reward_seconds() - reward0,
            physics_s: self.env.physics_seconds() - physics0,
            total_s: self.total_seconds,
            eta_s: remaining * self.total_seconds / self.iteration.max(1) as f64,
            beta,
            mean_std: self.ac.mean_std(),
            losses,
            terrain_level: self.env.mean_terrain_level(),
        };
        self.write_logs(&log, &finished_sums, &finished_monitor, finished)?;
        if finished > 0 {
            let per_s = |v: &[f64]| {
                v.iter()
                    .map(|s| s / finished as f64 / episode_s as f64)
                    .collect()
            };
            self.last_means = Some((per_s(&finished_sums), per_s(&finished_monitor)));
        }
        self.sample_reflection(&log)?;
        Ok(log)
    }

    /// The rollout: `num_steps_per_env` steps of every env under the current policy (and the
    /// teacher's actions beside them), the finished episodes' sums, then the returns and
    /// advantages (GAE) with the last value as bootstrap.
    fn collect(&mut self) -> Result<Collected, TrainError> {
        let it_start = Instant::now();
        let (n, na) = (self.env.num_envs(), self.env.num_actions());
        let (no, nc) = (self.rollout.num_obs, self.rollout.num_critic_obs);
        let sigma: Vec<f32> = self.ac.log_std().iter().map(|l| l.exp()).collect();
        self.rollout.sigma.clone_from(&sigma);
        let log_norm: f32 =
            self.ac.log_std().iter().sum::<f32>() + na as f32 * crate::ppo::LN_SQRT_2PI;
        let mut finished_sums: Vec<f64> = vec![0.0; self.env.term_names().len()];
        let mut finished_monitor: Vec<f64> = vec![0.0; monitor::NAMES.len()];
        let mut finished = 0usize;
        let episode_s = self.env.task().env.episode_length_s as f32;
        let gamma = self.cfg.algorithm.gamma;
        let (mut obs_n, mut cobs_n, mut mu, mut values, mut scratch) =
            (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
        let mut scratch_critic = Vec::new();
        let mut actions = vec![0.0f32; n * na];
        let mut both = Vec::new();
        for t in 0..self.cfg.num_steps_per_env {
            let out = self.env.output();
            if let Some(m) = &self.ppo.mirror {
                // The normalisers see every sample and its mirror image, so that normalising
                // commutes with mirroring and the augmented samples are exact reflections.
                for (norm, x, p) in [
                    (&mut self.obs_norm, out.obs, &m.policy),
                    (&mut self.critic_norm, out.privileged_obs, &m.privileged),
                ] {
                    both.clear();
                    both.extend_from_slice(x);
                    p.extend_rows(x, &mut both);
                    norm.update(&both, 2 * n);
                }
            } else {
                self.obs_norm.update(out.obs, n);
                self.critic_norm.update(out.privileged_obs, n);
            }
            self.obs_norm.apply(out.obs, &mut obs_n);
            self.critic_norm.apply(out.privileged_obs, &mut cobs_n);
            if let Some(reference) = self.reference.as_mut() {
                reference.act(
                    &self.env,
                    out.obs,
                    &mut self.rollout.ref_actions[t * n * na..(t + 1) * n * na],
                )?;
            }
            // Actor and critic side by side, one thread each (see `minibatch_loss`).
            let ac = &self.ac;
            self.par.join(
                || {
                    ac.actor.infer(
                        ac.actor_params(),
                        &obs_n,
                        n,
                        &mut mu,
                        &mut scratch,
                        Par::Seq,
                    )
                },
                || {
                    ac.critic.infer(
                        ac.critic_params(),
                        &cobs_n,
                        n,
                        &mut values,
                        &mut scratch_critic,
                        Par::Seq,
                    )
                },
            );
            let base = t * n;
            for e in 0..n {
                let mut logp = -log_norm;
                for k in 0..na {
                    let eps = normal(&mut self.rng);
                    actions[e * na + k] = mu[e * na + k] + sigma[k] * eps;
                    logp -= 0.5 * eps * eps;
                }
                self.rollout.log_prob[base + e] = logp;
            }
            self.rollout.obs[base * no..(base + n) * no].copy_from_slice(&obs_n);
            self.rollout.critic_obs[base * nc..(base + n) * nc].copy_from_slice(&cobs_n);
            self.rollout.actions[base * na..(base + n) * na].copy_from_slice(&actions);
            self.rollout.mu[base * na..(base + n) * na].copy_from_slice(&mu);
            self.rollout.values[base..base + n].copy_from_slice(&values);
            let out = self.env.step(&actions);
            for e in 0..n {
                // Time-outs are not failures: bootstrap with the value (rsl_rl).
                let bootstrap = if out.time_outs[e] {
                    gamma * values[e]
                } else {
                    0.0
                };
                self.rollout.rewards[base + e] = out.rewards[e] + bootstrap;
                self.rollout.dones[base + e] = out.dones[e];
            }
            for f in out.finished {
                finished += 1;
                for (s, v) in finished_sums.iter_mut().zip(&f.term_sums) {
                    *s += *v as f64;
                }
                for (s, v) in finished_monitor.iter_mut().zip(&f.monitor_sums) {
                    *s += *v as f64;
                }
                push(&mut self.recent_returns, f.total_reward);
                push(&mut self.recent_lengths, f.steps as f32);
                push(
                    &mut self.recent_success,
                    f.monitor_sums[monitor::SUCCESS] / episode_s,
                );
            }
        }
        if let Some(what) = self.env.reward_failure() {
            return Err(TrainError::Reward {
                iteration: self.iteration,
                what,
            });
        }
        let out = self.env.output();
        self.critic_norm.apply(out.privileged_obs, &mut cobs_n);
        self.ac.critic.infer(
            self.ac.critic_params(),
            &cobs_n,
            n,
            &mut values,
            &mut scratch,
            Par::Seq,
        );
        let a = &self.cfg.algorithm;
        self.rollout
            .compute_returns(&values, a.gamma, a.lam, a.normalize_advantage);
        Ok(Collected {
            term_sums: finished_sums,
            monitor_sums: finished_monitor,
            finished,
            seconds: it_start.elapsed().as_secs_f64(),
        })
    }

    /// The PPO update on the collected rollout, with the teacher term at this iteration's beta;
    /// returns the losses, the beta and the seconds it took. A parameter that went non-finite
    /// ends the run.
    fn learn(&mut self) -> Result<(UpdateStats, f32, f64), TrainError> {
        let learn_start = Instant::now();
        let beta = if self.reference.is_some() {
            self.cfg.reference.beta_at(self.iteration)
        } else {
            0.0
        };
        let losses = self
            .ppo
            .update(&mut self.ac, &self.rollout, beta, &mut self.rng, self.par);
        let learning_s = learn_start.elapsed().as_secs_f64();
        if !self.ac.params.iter().all(|p| p.is_finite()) {
            return Err(TrainError::Diverged {
                iteration: self.iteration,
                what: "a network parameter is NaN or infinite".into(),
            });
        }
        Ok((losses, beta, learning_s))
    }

    /// At the reflection's sampling iterations, records the latest episode means and rewrites the file.
    fn sample_reflection(&mut self, log: &IterationLog) -> Result<(), TrainError> {
        if !sample_iterations(self.cfg.max_iterations).contains(&self.iteration) {
            return Ok(());
        }
        let Some((terms, monitor)) = self.last_means.clone() else {
            return Ok(());
        };
        self.reflection.samples.push(Sample {
            iteration: self.iteration,
            terms,
            monitor,
            terrain_level: log.terrain_level,
            episode_length_s: f64::from(log.mean_episode_length) * self.env.task().policy_dt(),
        });
        let path = self.opts.out_dir.join(REFLECTION_FILE);
        let json = serde_json::to_vec_pretty(&self.reflection).expect("reflection serialises");
        anybipe_runfiles::write_atomic(&path, &json).map_err(|e| TrainError::io(&path, e))
    }

    /// The reward reflection so far (samples of every term's episode mean over the run).
    pub fn reflection(&self) -> &Reflection {
        &self.reflection
    }

    fn write_logs(
        &mut self,
        log: &IterationLog,
        sums: &[f64],
        monitor_sums: &[f64],
        finished: usize,
    ) -> Result<(), TrainError> {
        let w = &mut self.writer;
        let it = log.iteration as i64;
        let episode_s = self.env.task().env.episode_length_s;
        if finished > 0 {
            // legged_gym logs each term's mean episode sum divided by the episode length.
            for (name, s) in self.env.term_names().iter().zip(sums) {
                w.add_scalar(
                    &format!("Episode/rew_{name}"),
                    it,
                    (s / finished as f64 / episode_s) as f32,
                )?;
            }
            for (name, s) in monitor::NAMES.iter().zip(monitor_sums) {
                w.add_scalar(
                    &format!("Episode/{name}"),
                    it,
                    (s / finished as f64 / episode_s) as f32,
                )?;
            }
        }
        w.add_scalar("Episode/terrain_level", it, log.terrain_level as f32)?;
        w.add_scalar("Train/mean_reward", it, log.mean_reward)?;
        w.add_scalar("Train/mean_episode_length", it, log.mean_episode_length)?;
        w.add_scalar("Train/mean_success", it, log.mean_success)?;
        w.add_scalar("Loss/value_function", it, log.losses.value)?;
        w.add_scalar("Loss/surrogate", it, log.losses.surrogate)?;
        w.add_scalar("Loss/entropy", it, log.losses.entropy)?;
        w.add_scalar("Loss/learning_rate", it, log.losses.learning_rate)?;
        w.add_scalar("Loss/teacher", it, log.losses.teacher)?;
        w.add_scalar("Loss/beta", it, log.beta)?;
        w.add_scalar("Loss/kl", it, log.losses.kl)?;
        if self.cfg.algorithm.smoothness_cfg.temporal_coef > 0.0 {
            w.add_scalar("Loss/smoothness_temporal", it, log.losses.temporal)?;
        }
        if self.cfg.algorithm.smoothness_cfg.spatial_coef > 0.0 {
            w.add_scalar("Loss/smoothness_spatial", it, log.losses.spatial)?;
        }
        w.add_scalar("Policy/mean_noise_std", it, log.mean_std)?;
        w.add_scalar("Perf/total_fps", it, log.env_steps_per_s as f32)?;
        w.add_scalar("Perf/collection time", it, log.collection_s as f32)?;
        w.add_scalar("Perf/learning_time", it, log.learning_s as f32)?;
        w.add_scalar("Perf/reward_time", it, log.reward_s as f32)?;
        w.add_scalar("Perf/physics_time", it, log.physics_s as f32)?;
        Ok(())
    }

    fn checkpoint(&self) -> Checkpoint {
        Checkpoint {
            iteration: self.iteration,
            ac: self.ac.clone(),
            adam: self.ppo.adam.clone(),
            obs_norm: self.obs_norm.clone(),
            critic_norm: self.critic_norm.clone(),
            rng: self.rng.to_state(),
            env: self.env.snapshot(),
            total_steps: self.total_steps,
            total_seconds: self.total_seconds,
            recent_returns: self.recent_returns.iter().copied().collect(),
            recent_lengths: self.recent_lengths.iter().copied().collect(),
            recent_success: self.recent_success.iter().copied().collect(),
            obs_names: self.env.layout().policy.clone(),
            config: self.cfg.to_toml(),
        }
    }

    fn restore(&mut self, path: &Path) -> Result<(), TrainError> {
        let ck = Checkpoint::load(path)?;
        let bad = |m: &str| TrainError::Checkpoint {
            path: path.to_path_buf(),
            message: m.to_string(),
        };
        if ck.ac.actor != self.ac.actor || ck.ac.critic != self.ac.critic {
            return Err(bad("its networks differ from this task's [train.policy]"));
        }
        if ck.obs_names != self.env.layout().policy {
            return Err(bad("it was trained on another observation layout"));
        }
        self.env.restore(&ck.env).map_err(|e| bad(&e.0))?;
        self.ac = ck.ac;
        self.ppo.adam = ck.adam;
        self.obs_norm = ck.obs_norm;
        self.critic_norm = ck.critic_norm;
        self.rng = Rng::from_state(ck.rng);
        self.iteration = ck.iteration;
        self.total_steps = ck.total_steps;
        self.total_seconds = ck.total_seconds;
        self.recent_returns = ck.recent_returns.into();
        self.recent_lengths = ck.recent_lengths.into();
        self.recent_success = ck.recent_success.into();
        // The reflection file may run ahead of an older checkpoint: keep what the checkpoint reached.
        let file = self.opts.out_dir.join(REFLECTION_FILE);
        if let Ok(bytes) = std::fs::read(&file) {
            let mut r: Reflection =
                serde_json::from_slice(&bytes).map_err(|e| TrainError::Config {
                    path: file.clone(),
                    message: format!("unreadable reward reflection: {e}"),
                })?;
            if r.term_names == self.reflection.term_names {
                r.samples.retain(|s| s.iteration <= self.iteration);
                self.reflection = r;
            }
        }
        Ok(())
    }

    /// Exports the actor with the observation normaliser folded in (input `obs`, output `actions`).
    pub fn export_onnx(&self, path: &Path) -> Result<(), TrainError> {
        crate::checkpoint::export_policy(path, &self.ac, &self.obs_norm, &self.env.layout().policy)
    }

    /// The deterministic action (actor mean) for a raw observation batch, as the ONNX file computes it.
    pub fn act_mean(&self, obs: &[f32], batch: usize) -> Vec<f32> {
        let mut normed = Vec::new();
        self.obs_norm.apply(obs, &mut normed);
        let (mut out, mut scratch) = (Vec::new(), Vec::new());
        self.ac.actor.infer(
            self.ac.actor_params(),
            &normed,
            batch,
            &mut out,
            &mut scratch,
            Par::Seq,
        );
        out
    }
}

fn push(q: &mut VecDeque<f32>, v: f32) {
    if q.len() == WINDOW {
        q.pop_front();
    }
    q.push_back(v);
}
