//! The batched locomotion environment: one `MjData` per env over shared models, stepped in parallel
//! with rayon, with legged_gym's semantics (PD every physics step, commands, observations,
//! terminations, resets, domain randomisation, terrain curriculum).
mod mirror;
mod obs;
mod slot;
mod stats;

pub use mirror::{Mirror, SignedPerm};
pub use obs::ObsLayout;
pub use stats::{EpisodeStats, Termination};

use crate::codec::{CodecError, Reader, Writer};
use crate::config::{RobotConfig, TaskConfig};
use crate::error::{Result, SimError};
use crate::model::RobotModel;
use crate::terrain::Terrain;
use anybipe_rng::Rng;
use anybipe_state::RewardFn;
use anybipe_state::State;
use mujoco_rs::prelude::*;
use rayon::prelude::*;
use slot::Slot;
use std::sync::Arc;

/// One env's part of a step in the parallel loop: its slot and actions, its observation rows.
type SlotRows<'a> = ((&'a mut Slot, &'a [f32]), (&'a mut [f32], &'a mut [f32]));

/// Version tag of env snapshots.
const SNAPSHOT_MAGIC: &str = "anybipe-env-snapshot-1";

/// One randomised copy of the model, with what was drawn for it.
#[derive(Debug, Clone)]
pub struct ModelVariant {
    pub model: Arc<MjModel>,
    pub friction: f64,
    pub added_mass: f64,
    pub com_offset: [f64; 3],
    pub total_mass: f64,
}

/// Read-only data every env reads while stepping.
pub(crate) struct Shared {
    pub task: TaskConfig,
    pub robot: RobotModel,
    pub terrain: Terrain,
    pub variants: Vec<ModelVariant>,
    pub layout: ObsLayout,
    pub reward: Option<Arc<dyn RewardFn>>,
    pub term_names: Vec<String>,
    pub monitor: Option<Arc<dyn RewardFn>>,
    pub monitor_names: Vec<String>,
}

/// What one call of [`LocomotionEnv::step`] produced, borrowed from the env's buffers.
pub struct StepOutput<'a> {
    /// Policy observations, `num_envs x num_obs`, row-major.
    pub obs: &'a [f32],
    /// Critic observations, `num_envs x num_privileged`.
    pub privileged_obs: &'a [f32],
    /// Reward of this step per env (sum of terms times dt).
    pub rewards: &'a [f32],
    /// Whether each env's episode ended in this step (it has been reset already).
    pub dones: &'a [bool],
    /// Whether the ending was a time-out rather than a failure.
    pub time_outs: &'a [bool],
    /// Statistics of the episodes that ended in this step.
    pub finished: &'a [EpisodeStats],
}

/// A batch of locomotion environments.
pub struct LocomotionEnv {
    shared: Shared,
    slots: Vec<Slot>,
    pool: Arc<rayon::ThreadPool>,
    obs: Vec<f32>,
    privileged: Vec<f32>,
    rewards: Vec<f32>,
    dones: Vec<bool>,
    time_outs: Vec<bool>,
    finished: Vec<EpisodeStats>,
}

impl LocomotionEnv {
    /// Builds the environment of a parsed task.
    pub fn new(task: TaskConfig, robot: RobotConfig) -> Result<Self> {
        let terrain = Terrain::new(&task.terrain);
        let robot = RobotModel::build(&task, &robot, &terrain)?;
        if robot.num_dof() > 64 {
            return Err(SimError::invalid(
                &robot.robot.path,
                "joints",
                "at most 64 actuated joints are supported",
            ));
        }
        let variants = make_variants(&task, &robot)?;
        let layout = ObsLayout::new(&task, &robot);
        let threads = if task.env.threads == 0 {
            std::thread::available_parallelism().map_or(1, |n| n.get())
        } else {
            task.env.threads
        };
        let pool = Arc::new(
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .map_err(|e| SimError::invalid(&task.path, "env.threads", e.to_string()))?,
        );
        let n = task.env.num_envs;
        let shared = Shared {
            task,
            robot,
            terrain,
            variants,
            layout,
            reward: None,
            term_names: Vec::new(),
            monitor: None,
            monitor_names: Vec::new(),
        };
        let mut env = Self {
            slots: Vec::new(),
            pool,
            obs: vec![0.0; n * shared.layout.num_obs()],
            privileged: vec![0.0; n * shared.layout.num_privileged()],
            rewards: vec![0.0; n],
            dones: vec![false; n],
            time_outs: vec![false; n],
            finished: Vec::new(),
            shared,
        };
        env.rebuild_slots();
        Ok(env)
    }

    /// Creates every env anew (levels spread as legged_gym does: columns evenly, levels below max_init_level).
    fn rebuild_slots(&mut self) {
        let shared = &self.shared;
        let n = shared.task.env.num_envs;
        let terrain = &shared.terrain;
        let max_init = shared
            .task
            .terrain
            .max_init_level
            .min(terrain.num_levels.saturating_sub(1));
        let mut rng = Rng::new(shared.task.env.seed, 0);
        let placements: Vec<(usize, usize)> = (0..n)
            .map(|i| {
                let col = i * terrain.num_cols / n.max(1);
                let level = if terrain.is_grid() {
                    rng.below(max_init + 1)
                } else {
                    0
                };
                (level, col)
            })
            .collect();
        let slots = self.pool.install(|| {
            placements
                .par_iter()
                .enumerate()
                .map(|(i, &(level, col))| Slot::new(i, shared, level, col))
                .collect::<Vec<_>>()
        });
        self.slots = slots;
        self.gather();
        self.finished.clear();
    }

    /// Installs the reward whose terms are summed into the step reward (none: rewards are zero).
    /// All envs are reset so that episode sums start clean.
    pub fn set_reward(&mut self, reward: Option<Arc<dyn RewardFn>>) {
        self.shared.term_names = reward.as_ref().map(|r| r.term_names()).unwrap_or_default();
        self.shared.reward = reward;
        self.rebuild_slots();
    }

    /// Installs monitor terms: evaluated every step and summed per episode (`EpisodeStats::monitor_sums`)
    /// but never added to the reward. All envs are reset.
    pub fn set_monitor(&mut self, monitor: Option<Arc<dyn RewardFn>>) {
        self.shared.monitor_names = monitor.as_ref().map(|r| r.term_names()).unwrap_or_default();
        self.shared.monitor = monitor;
        self.rebuild_slots();
    }

    /// A fault the installed reward reported ([`RewardFn::failure`]), e.g. a candidate term that panicked.
    pub fn reward_failure(&self) -> Option<String> {
        self.shared.reward.as_ref().and_then(|r| r.failure())
    }

    /// Everything needed to continue this batch bit for bit (MuJoCo states, random streams, episode
    /// bookkeeping). The task, reward and monitor are not included: restore into an env built alike.
    pub fn snapshot(&self) -> Vec<u8> {
        let mut w = Writer::new();
        w.put(&SNAPSHOT_MAGIC.to_string()).put(&self.slots.len());
        for s in &self.slots {
            s.snapshot(&mut w);
        }
        w.bytes
    }

    /// Restores a [`LocomotionEnv::snapshot`] of an env built from the same task, reward and monitor.
    pub fn restore(&mut self, bytes: &[u8]) -> Result<(), CodecError> {
        let mut r = Reader::new(bytes);
        let magic: String = r.get()?;
        let n: usize = r.get()?;
        if magic != SNAPSHOT_MAGIC || n != self.slots.len() {
            return Err(CodecError(format!(
                "snapshot of {n} envs ({magic}), this env has {} ({SNAPSHOT_MAGIC})",
                self.slots.len()
            )));
        }
        let shared = &self.shared;
        for s in self.slots.iter_mut() {
            s.restore(shared, &mut r)?;
        }
        if !r.is_done() {
            return Err(CodecError("trailing bytes".into()));
        }
        self.gather();
        self.rewards.iter_mut().for_each(|x| *x = 0.0);
        self.dones.iter_mut().for_each(|x| *x = false);
        self.time_outs.iter_mut().for_each(|x| *x = false);
        Ok(())
    }

    /// Names of the installed monitor terms.
    pub fn monitor_names(&self) -> &[String] {
        &self.shared.monitor_names
    }

    /// Advances every env by one policy step; `actions` is `num_envs x num_actions`, row-major.
    pub fn step(&mut self, actions: &[f32]) -> StepOutput<'_> {
        let na = self.num_actions();
        assert_eq!(
            actions.len(),
            self.num_envs() * na,
            "actions must be num_envs x num_actions"
        );
        let (no, np) = (
            self.shared.layout.num_obs(),
            self.shared.layout.num_privileged(),
        );
        let shared = &self.shared;
        // Each env writes its observations straight into its rows of the output, in the parallel part.
        let work = |((slot, a), (o, p)): SlotRows| {
            let t0 = std::time::Instant::now();
            slot.step(shared, a);
            o.copy_from_slice(&slot.obs);
            p.copy_from_slice(&slot.privileged);
            slot.busy_ns += t0.elapsed().as_nanos() as u64;
        };
        if self.pool.current_num_threads() == 1 {
            // On one thread, step here: handing the work to a pool thread costs two thread wake-ups
            // per step, which on a VM is a measurable share of a small batch.
            self.slots
                .iter_mut()
                .zip(actions.chunks(na))
                .zip(self.obs.chunks_mut(no).zip(self.privileged.chunks_mut(np)))
                .for_each(work);
        } else {
            // A work queue: every pool thread claims the next env with one atomic add until none
            // is left. Envs differ in cost (resets, contacts, terrain tiles), so claiming one at a
            // time keeps the threads finishing together, and it costs one task per thread per
            // step instead of rayon's tree of splits and steals.
            let cells: Vec<std::sync::Mutex<_>> = self
                .slots
                .iter_mut()
                .zip(actions.chunks(na))
                .zip(self.obs.chunks_mut(no).zip(self.privileged.chunks_mut(np)))
                .map(std::sync::Mutex::new)
                .collect();
            let next = std::sync::atomic::AtomicUsize::new(0);
            // Envs finished, counted even when a step panics (so no thread spins forever on it).
            let done = std::sync::atomic::AtomicUsize::new(0);
            struct Finished<'a>(&'a std::sync::atomic::AtomicUsize);
            impl Drop for Finished<'_> {
                fn drop(&mut self) {
                    self.0.fetch_add(1, std::sync::atomic::Ordering::Release);
                }
            }
            let claim = || {
                loop {
                    let i = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                    let Some(cell) = cells.get(i) else { break };
                    let _finished = Finished(&done);
                    // Each cell is claimed exactly once, so the lock is never contended.
                    let mut guard = cell.lock().expect("an env step panicked");
                    let ((slot, a), (o, p)) = &mut *guard;
                    work(((&mut **slot, *a), (&mut **o, &mut **p)));
                }
                // A thread out of envs spins until the others finish theirs (at most one env
                // step) instead of returning to rayon, which would let it fall asleep: waking a
                // sleeping thread for the next step cost about 140 us on this VM, 3.6 % of a
                // 128-env step of the point-foot robot.
                while done.load(std::sync::atomic::Ordering::Acquire) < cells.len() {
                    std::hint::spin_loop();
                }
            };
            let threads = self.pool.current_num_threads();
            self.pool.scope(|s| {
                for _ in 1..threads {
                    s.spawn(|_| claim());
                }
                claim();
            });
        }
        self.gather_scalars();
        self.output()
    }

    /// The current observations without stepping (after construction or a step).
    pub fn output(&self) -> StepOutput<'_> {
        StepOutput {
            obs: &self.obs,
            privileged_obs: &self.privileged,
            rewards: &self.rewards,
            dones: &self.dones,
            time_outs: &self.time_outs,
            finished: &self.finished,
        }
    }

    /// Copies every env's observations into the output buffers (after construction).
    fn gather(&mut self) {
        let no = self.shared.layout.num_obs();
        let np = self.shared.layout.num_privileged();
        for (i, s) in self.slots.iter().enumerate() {
            self.obs[i * no..(i + 1) * no].copy_from_slice(&s.obs);
            self.privileged[i * np..(i + 1) * np].copy_from_slice(&s.privileged);
        }
        self.gather_scalars();
    }

    /// Collects rewards, done flags and finished episodes.
    fn gather_scalars(&mut self) {
        self.finished.clear();
        for (i, s) in self.slots.iter_mut().enumerate() {
            self.rewards[i] = s.reward;
            self.dones[i] = s.done;
            self.time_outs[i] = s.time_out;
            if let Some(f) = s.finished.take() {
                self.finished.push(f);
            }
        }
    }

    /// Number of envs.
    pub fn num_envs(&self) -> usize {
        self.slots.len()
    }

    /// Actions per env (actuated joints).
    pub fn num_actions(&self) -> usize {
        self.shared.robot.num_dof()
    }

    /// Observation layout (sizes and names).
    pub fn layout(&self) -> &ObsLayout {
        &self.shared.layout
    }

    /// The left-right mirror maps of the observations and actions (for symmetry augmentation);
    /// an error names what has no mirror image.
    pub fn mirror(&self) -> Result<Mirror> {
        Mirror::new(&self.shared.task, &self.shared.robot, &self.shared.layout)
    }

    /// The state catalog of env `i` after the last step.
    pub fn state(&self, i: usize) -> &State {
        &self.slots[i].state
    }

    /// MuJoCo's generalised positions of env `i` (all joints, locked ones included).
    pub fn qpos(&self, i: usize) -> &[f64] {
        self.slots[i].qpos()
    }

    /// Terrain level of env `i`.
    pub fn terrain_level(&self, i: usize) -> usize {
        self.slots[i].level
    }

    /// Mean terrain level over envs (legged_gym `Episode/terrain_level`).
    pub fn mean_terrain_level(&self) -> f64 {
        self.slots.iter().map(|s| s.level as f64).sum::<f64>() / self.slots.len().max(1) as f64
    }

    /// Names of the installed reward terms.
    pub fn term_names(&self) -> &[String] {
        &self.shared.term_names
    }

    /// The task.
    pub fn task(&self) -> &TaskConfig {
        &self.shared.task
    }

    /// The resolved robot model.
    pub fn robot(&self) -> &RobotModel {
        &self.shared.robot
    }

    /// The terrain.
    pub fn terrain(&self) -> &Terrain {
        &self.shared.terrain
    }

    /// The randomised model copies.
    pub fn variants(&self) -> &[ModelVariant] {
        &self.shared.variants
    }

    /// CPU seconds spent inside `mj_step`, summed over envs, since the env was built or rebuilt.
    /// Against wall time this gives the physics share of stepping (the rest is env overhead).
    pub fn physics_seconds(&self) -> f64 {
        self.slots.iter().map(|s| s.physics_ns).sum::<u64>() as f64 * 1e-9
    }

    /// CPU seconds spent in the envs' own work (physics, bookkeeping, observations), summed over
    /// envs. Wall time times threads minus this is what parallel stepping lost to waiting.
    pub fn busy_seconds(&self) -> f64 {
        self.slots.iter().map(|s| s.busy_ns).sum::<u64>() as f64 * 1e-9
    }

    /// CPU seconds spent evaluating reward terms, summed over envs.
    pub fn reward_seconds(&self) -> f64 {
        self.slots.iter().map(|s| s.reward_ns).sum::<u64>() as f64 * 1e-9
    }

    /// The env's thread pool. Running a whole loop inside `pool().install(..)` keeps the caller on a
    /// pool thread, so each step starts without waking a sleeping thread from outside the pool.
    pub fn pool(&self) -> Arc<rayon::ThreadPool> {
        self.pool.clone()
    }

    /// Worker threads used for stepping.
    pub fn threads(&self) -> usize {
        self.pool.current_num_threads()
    }
}

/// Draws the randomised model copies: friction of robot and ground, added base mass, base COM offset.
fn make_variants(task: &TaskConfig, robot: &RobotModel) -> Result<Vec<ModelVariant>> {
    let dr = &task.domain_rand;
    let randomised = dr.friction.enabled || dr.added_mass.enabled || dr.com_offset.enabled;
    let count = if randomised { dr.model_variants } else { 1 };
    let mut rng = Rng::new(task.env.seed, 0xd0_4a11);
    let mut out = Vec::with_capacity(count);
    for _ in 0..count {
        let mut m = (*robot.model).clone();
        crate::model::skip_unused_physics(&mut m);
        let friction = dr.friction.draw(&mut rng, task.terrain.friction);
        let added_mass = dr.added_mass.draw(&mut rng, 0.0);
        let com_offset = [
            dr.com_offset.draw(&mut rng, 0.0),
            dr.com_offset.draw(&mut rng, 0.0),
            dr.com_offset.draw(&mut rng, 0.0),
        ];
        if dr.friction.enabled {
            let fr = m.geom_friction_mut();
            for &g in robot
                .robot_geoms
                .iter()
                .chain(std::iter::once(&robot.ground_geom))
            {
                fr[g][0] = friction;
            }
        }
        let base = robot.base_body;
        let mass = m.body_mass()[base];
        if added_mass != 0.0 {
            let new_mass = (mass + added_mass).max(0.1 * mass);
            let ratio = new_mass / mass;
            m.body_mass_mut()[base] = new_mass;
            m.body_inertia_mut()[base]
                .iter_mut()
                .for_each(|x| *x *= ratio);
        }
        for k in 0..3 {
            m.body_ipos_mut()[base][k] += com_offset[k];
        }
        {
            let mut d = MjData::new(&mut m);
            d.set_const();
        }
        let total_mass = robot.total_mass + (m.body_mass()[base] - mass);
        out.push(ModelVariant {
            model: Arc::new(m),
            friction,
            added_mass,
            com_offset,
            total_mass,
        });
    }
    // Slots swap between variants without MuJoCo-rs's per-swap layout comparison (which cost
    // 0.7 % of a step); this is the one check that makes that sound. Copies of one model that
    // differ only in numbers always pass it.
    for v in &out {
        assert!(
            v.model.is_compatible_with_model(&out[0].model),
            "model variants must share one memory layout"
        );
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rough_env() -> LocomotionEnv {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../../tasks/pointfoot_rough.toml");
        let (mut t, r) = TaskConfig::load(&root).expect("shipped task");
        t.env.num_envs = 4;
        t.env.threads = 1;
        t.terrain.max_init_level = 2;
        LocomotionEnv::new(t, r).expect("env builds")
    }

    #[test]
    fn walking_past_half_a_tile_promotes_and_walking_too_little_demotes() {
        let mut env = rough_env();
        let shared = &env.shared;
        let slot = &mut env.slots[0];
        slot.level = 2;
        let origin = shared.terrain.origin(2, slot.col);
        // Walked 5 m on an 8 m tile: up one level.
        slot.state.base_pos = [(origin[0] + 5.0) as f32, origin[1] as f32, 0.6];
        slot.state.episode_step = 100;
        slot.reset(shared);
        assert_eq!(slot.level, 3);
        // Commanded 1 m/s for a 20 s episode but moved 0.5 m: down one level.
        let origin = shared.terrain.origin(3, slot.col);
        slot.state.base_pos = [(origin[0] + 0.5) as f32, origin[1] as f32, 0.6];
        slot.state.episode_step = 100;
        slot.commands = [1.0, 0.0, 0.0, 0.0];
        slot.reset(shared);
        assert_eq!(slot.level, 2);
        // Solving the last level sends the env to a random level.
        let last = shared.terrain.num_levels - 1;
        slot.level = last;
        let origin = shared.terrain.origin(last, slot.col);
        slot.state.base_pos = [(origin[0] + 6.0) as f32, origin[1] as f32, 0.6];
        slot.state.episode_step = 100;
        slot.reset(shared);
        assert!(slot.level < shared.terrain.num_levels);
        // The robot spawns on its new tile, above the ground there.
        let o = shared.terrain.origin(slot.level, slot.col);
        let p = slot.state.base_pos;
        assert!(
            (p[0] as f64 - o[0]).abs() <= 1.0 + 1e-3 && (p[1] as f64 - o[1]).abs() <= 1.0 + 1e-3
        );
        assert!(
            slot.state.base_height > 0.55,
            "spawned {} above ground",
            slot.state.base_height
        );
    }

    #[test]
    fn envs_spread_over_columns_and_start_below_max_init_level() {
        let env = rough_env();
        let cols: Vec<usize> = env.slots.iter().map(|s| s.col).collect();
        assert_eq!(cols, vec![0, 2, 5, 7]);
        assert!(env.slots.iter().all(|s| s.level <= 2));
        assert!(env.mean_terrain_level() <= 2.0);
    }
}
