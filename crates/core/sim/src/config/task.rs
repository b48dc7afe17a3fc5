//! The task file: the one file a user edits. It names a robot and every environment setting;
//! later modules add their own sections. Defaults follow legged_gym (see docs/tasks.md).
use super::robot::RobotConfig;
use crate::error::{Result, SimError};
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// A task file as written (`tasks/<name>.toml`).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TaskConfig {
    /// Short name of the task.
    pub name: String,
    /// What the task asks of the robot, in words (goes into prompts and reports).
    #[serde(default)]
    pub description: String,
    /// Robot file, relative to the task file.
    pub robot: PathBuf,
    /// Stepping, episode and batch settings.
    #[serde(default)]
    pub env: EnvConfig,
    /// PD control overrides.
    #[serde(default)]
    pub control: ControlConfig,
    /// Velocity commands.
    #[serde(default)]
    pub commands: CommandConfig,
    /// Policy and critic observations.
    #[serde(default)]
    pub observations: ObservationConfig,
    /// Early terminations.
    #[serde(default)]
    pub terminations: TerminationConfig,
    /// Randomised initial state at reset.
    #[serde(default)]
    pub init_state: InitStateConfig,
    /// Domain randomisation.
    #[serde(default)]
    pub domain_rand: DomainRandConfig,
    /// Terrain.
    #[serde(default)]
    pub terrain: TerrainConfig,
    /// Training settings, owned and checked by the training module (`anybipe-train`).
    #[serde(default)]
    pub train: Option<toml::Table>,
    /// Selection-score weights, owned and checked by the reward module (`anybipe-rewards`).
    #[serde(default)]
    pub selection: Option<toml::Table>,
    /// LLM provider settings, owned and checked by the LLM module (`anybipe-llm`).
    #[serde(default)]
    pub llm: Option<toml::Table>,
    /// The sim-to-sim twin, owned and checked by the evaluation module (`anybipe-eval`).
    #[serde(default)]
    pub twin: Option<toml::Table>,
    /// Where the deployment world gets each state-catalog field (`anybipe-eval`).
    #[serde(default)]
    pub mapping: Option<toml::Table>,
    /// Thresholds of the safety criterion SA (`anybipe-eval`).
    #[serde(default)]
    pub safety: Option<toml::Table>,
    /// Settings of the closed loop, owned and checked by the orchestrator.
    #[serde(default, rename = "loop")]
    pub loop_: Option<toml::Table>,
    /// The deployment runtime's safety supervisor (`anybipe-deploy`).
    #[serde(default)]
    pub deploy: Option<toml::Table>,
    /// Where this task file was read from.
    #[serde(skip)]
    pub path: PathBuf,
}

/// Batch, stepping and episode settings.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EnvConfig {
    /// Number of environments stepped together.
    pub num_envs: usize,
    /// Physics time step (s), resolved by [`TaskConfig::load`]: the task's `sim_dt` when it sets
    /// one, else the model file's own `<option timestep>` (a model tuned for a small step, like
    /// Menagerie's Cassie at 0.5 ms, goes non-finite when a larger one is forced on it).
    #[serde(skip)]
    pub sim_dt: f64,
    /// Physics steps per policy step, resolved by [`TaskConfig::load`]: the task's `decimation`
    /// when it sets one, else the whole number of steps nearest to [`DEFAULT_POLICY_DT`].
    #[serde(skip)]
    pub decimation: usize,
    /// `sim_dt` as the task file wrote it (`None`: follow the model).
    #[serde(rename = "sim_dt")]
    pub written_sim_dt: Option<f64>,
    /// `decimation` as the task file wrote it (`None`: derived from the policy period).
    #[serde(rename = "decimation")]
    pub written_decimation: Option<usize>,
    /// Episode length (s); an episode that reaches it ends by time-out, not failure.
    pub episode_length_s: f64,
    /// Worker threads for stepping; 0 means all cores.
    pub threads: usize,
    /// Seed of every random stream of the environment.
    pub seed: u64,
    /// Actions are clipped to +-this before scaling.
    pub clip_actions: f64,
    /// Observations are clipped to +-this.
    pub clip_observations: f64,
    /// Clip the summed reward at zero from below (legged_gym `only_positive_rewards`).
    pub only_positive_rewards: bool,
}

impl Default for EnvConfig {
    fn default() -> Self {
        Self {
            num_envs: 256,
            sim_dt: 0.005,
            decimation: 4,
            written_sim_dt: None,
            written_decimation: None,
            episode_length_s: 20.0,
            threads: 0,
            seed: 1,
            clip_actions: 100.0,
            clip_observations: 100.0,
            only_positive_rewards: false,
        }
    }
}

/// Policy period (s) a task gets when it sets no `decimation`: legged_gym's 50 Hz
/// (`sim_dt` 0.005 x `decimation` 4), so a model with a smaller step keeps the same control rate.
pub const DEFAULT_POLICY_DT: f64 = 0.02;

impl EnvConfig {
    /// Fills `sim_dt` and `decimation` from what the file wrote, the model's own timestep
    /// `model_timestep` (asked only when the file wrote no `sim_dt`) and [`DEFAULT_POLICY_DT`].
    pub fn resolve_step(&mut self, model_timestep: impl FnOnce() -> Result<f64>) -> Result<()> {
        self.sim_dt = match self.written_sim_dt {
            Some(dt) => dt,
            None => model_timestep()?,
        };
        self.decimation = match self.written_decimation {
            Some(d) => d,
            None => decimation_for(self.sim_dt),
        };
        Ok(())
    }
}

/// Physics steps per policy step that come nearest to [`DEFAULT_POLICY_DT`] at `sim_dt` (at least 1).
pub fn decimation_for(sim_dt: f64) -> usize {
    if sim_dt > 0.0 {
        ((DEFAULT_POLICY_DT / sim_dt).round() as usize).max(1)
    } else {
        1
    }
}

/// Overrides of the robot file's drive settings for this task.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControlConfig {
    /// Action scale; the robot file's when absent.
    pub action_scale: Option<f64>,
}

/// Velocity commands, resampled on a timer.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CommandConfig {
    /// Seconds between resamples.
    pub resampling_time: f64,
    /// Sample a heading and derive the yaw rate from the heading error (legged_gym heading mode).
    pub heading_command: bool,
    /// Forward velocity range (m/s).
    pub lin_vel_x: [f64; 2],
    /// Lateral velocity range (m/s).
    pub lin_vel_y: [f64; 2],
    /// Yaw rate range (rad/s); also the clip of the heading-derived yaw rate.
    pub ang_vel_yaw: [f64; 2],
    /// Heading range (rad).
    pub heading: [f64; 2],
    /// Share of resamples that command standing still.
    pub standing_share: f64,
    /// Planar commands with a norm below this are set to zero (legged_gym uses 0.2).
    pub zero_threshold: f64,
}

impl Default for CommandConfig {
    fn default() -> Self {
        let pi = std::f64::consts::PI;
        Self {
            resampling_time: 10.0,
            heading_command: true,
            lin_vel_x: [-1.0, 1.0],
            lin_vel_y: [-1.0, 1.0],
            ang_vel_yaw: [-1.0, 1.0],
            heading: [-pi, pi],
            standing_share: 0.0,
            zero_threshold: 0.2,
        }
    }
}

/// Observation layout, scales and noise.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ObservationConfig {
    /// Put the base linear velocity first in the policy observation (legged_gym); humanoid stacks drop it.
    pub base_lin_vel: bool,
    /// Append sin and cos of a gait phase clock.
    pub gait_clock: bool,
    /// Gait clock period (s).
    pub gait_period: f64,
    /// Observation scales.
    pub scales: ObsScales,
    /// Uniform observation noise.
    pub noise: ObsNoise,
    /// Add the terrain height samples around the base to the critic observation.
    pub height_samples: bool,
    /// x offsets of the height samples in the base's yaw frame (m).
    pub measured_points_x: Vec<f64>,
    /// y offsets of the height samples in the base's yaw frame (m).
    pub measured_points_y: Vec<f64>,
}

impl Default for ObservationConfig {
    fn default() -> Self {
        Self {
            base_lin_vel: true,
            gait_clock: false,
            gait_period: 0.8,
            scales: ObsScales::default(),
            noise: ObsNoise::default(),
            height_samples: true,
            measured_points_x: (0..17).map(|i| -0.8 + 0.1 * i as f64).collect(),
            measured_points_y: (0..11).map(|i| -0.5 + 0.1 * i as f64).collect(),
        }
    }
}

/// Observation scales (legged_gym `normalization.obs_scales`).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ObsScales {
    pub lin_vel: f64,
    pub ang_vel: f64,
    pub dof_pos: f64,
    pub dof_vel: f64,
    pub height_measurements: f64,
    pub contact_forces: f64,
}

impl Default for ObsScales {
    fn default() -> Self {
        Self {
            lin_vel: 2.0,
            ang_vel: 0.25,
            dof_pos: 1.0,
            dof_vel: 0.05,
            height_measurements: 5.0,
            contact_forces: 0.01,
        }
    }
}

/// Uniform observation noise (legged_gym `noise.noise_scales`, in observed units before scaling).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ObsNoise {
    pub enabled: bool,
    pub level: f64,
    pub lin_vel: f64,
    pub ang_vel: f64,
    pub gravity: f64,
    pub dof_pos: f64,
    pub dof_vel: f64,
    pub height_measurements: f64,
}

impl Default for ObsNoise {
    fn default() -> Self {
        Self {
            enabled: true,
            level: 1.0,
            lin_vel: 0.1,
            ang_vel: 0.2,
            gravity: 0.05,
            dof_pos: 0.01,
            dof_vel: 1.5,
            height_measurements: 0.1,
        }
    }
}

/// Conditions that end an episode early (contact on the robot file's `terminate_contacts` always does).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TerminationConfig {
    /// End when the base tilts more than this from upright (rad).
    pub max_tilt: f64,
    /// End when the base is lower than this above the terrain (m); 0 disables.
    pub min_base_height: f64,
    /// Contact force norm above which a contact counts (N).
    pub contact_force_threshold: f64,
}

impl Default for TerminationConfig {
    fn default() -> Self {
        Self {
            max_tilt: 1.0,
            min_base_height: 0.0,
            contact_force_threshold: 1.0,
        }
    }
}

/// Randomised initial state at every reset.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct InitStateConfig {
    /// Joint positions: default pose plus U(-x, x) (rad).
    pub dof_pos_noise: f64,
    /// Joint velocities: U(-x, x) (rad/s).
    pub dof_vel_noise: f64,
    /// Base position around the env origin in x and y: U(-x, x) (m).
    pub base_xy_noise: f64,
    /// Base linear and angular velocity: U(-x, x).
    pub base_vel_noise: f64,
    /// Random yaw at reset.
    pub random_yaw: bool,
    /// Clearance added to the spawn height (m).
    pub spawn_clearance: f64,
}

impl Default for InitStateConfig {
    fn default() -> Self {
        Self {
            dof_pos_noise: 0.1,
            dof_vel_noise: 0.0,
            base_xy_noise: 1.0,
            base_vel_noise: 0.5,
            random_yaw: true,
            spawn_clearance: 0.01,
        }
    }
}

/// A randomisation that can be switched on and off, with its range.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Randomize {
    pub enabled: bool,
    pub range: [f64; 2],
}

impl Randomize {
    /// A draw from the range when enabled, else `off` (no random number is used then).
    pub fn draw(&self, rng: &mut anybipe_rng::Rng, off: f64) -> f64 {
        if self.enabled {
            rng.uniform(self.range[0] as f32, self.range[1] as f32) as f64
        } else {
            off
        }
    }

    fn off(lo: f64, hi: f64) -> Self {
        Self {
            enabled: false,
            range: [lo, hi],
        }
    }
    fn on(lo: f64, hi: f64) -> Self {
        Self {
            enabled: true,
            range: [lo, hi],
        }
    }
}

/// Random pushes: a base velocity kick at intervals.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PushConfig {
    pub enabled: bool,
    /// Seconds between pushes.
    pub interval_s: f64,
    /// Maximal planar velocity change (m/s).
    pub max_vel_xy: f64,
}

/// Domain randomisation. Model properties (friction, mass, centre of mass) are drawn into
/// `model_variants` copies of the model; every reset gives the env a random copy.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DomainRandConfig {
    /// Number of randomised model copies shared by the envs.
    pub model_variants: usize,
    /// Friction coefficient of robot and ground.
    pub friction: Randomize,
    /// Mass added to the base (kg).
    pub added_mass: Randomize,
    /// Offset of the base centre of mass, per axis (m).
    pub com_offset: Randomize,
    /// Scale of the PD torque.
    pub motor_strength: Randomize,
    /// Scale of Kp.
    pub kp_scale: Randomize,
    /// Scale of Kd.
    pub kd_scale: Randomize,
    /// Random pushes.
    pub push: PushConfig,
    /// Action latency in policy steps (integers, inclusive range).
    pub action_latency: Randomize,
}

impl Default for DomainRandConfig {
    fn default() -> Self {
        Self {
            model_variants: 8,
            friction: Randomize::on(0.5, 1.25),
            added_mass: Randomize::off(-1.0, 1.0),
            com_offset: Randomize::off(-0.03, 0.03),
            motor_strength: Randomize::off(0.9, 1.1),
            kp_scale: Randomize::off(0.9, 1.1),
            kd_scale: Randomize::off(0.9, 1.1),
            push: PushConfig {
                enabled: true,
                interval_s: 15.0,
                max_vel_xy: 1.0,
            },
            action_latency: Randomize::off(0.0, 2.0),
        }
    }
}

/// Kind of ground.
#[derive(Debug, Clone, Copy, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum TerrainKind {
    /// A plane.
    Flat,
    /// A height field laid out as levels x columns of terrain types.
    Grid,
}

/// Share of columns given to each terrain type.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TerrainProportions {
    pub flat: f64,
    pub rough: f64,
    pub smooth_slope: f64,
    pub rough_slope: f64,
    pub stairs_up: f64,
    pub stairs_down: f64,
    pub obstacles: f64,
}

impl Default for TerrainProportions {
    fn default() -> Self {
        Self {
            flat: 0.0,
            rough: 0.0,
            smooth_slope: 0.1,
            rough_slope: 0.1,
            stairs_up: 0.35,
            stairs_down: 0.25,
            obstacles: 0.2,
        }
    }
}

/// Terrain settings (legged_gym `terrain`).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TerrainConfig {
    pub kind: TerrainKind,
    /// Edge length of one square tile (m).
    pub tile_size: f64,
    /// Difficulty levels (rows along x).
    pub num_levels: usize,
    /// Columns (along y), split between the types by `proportions`.
    pub num_cols: usize,
    /// Height-field cell size (m).
    pub horizontal_scale: f64,
    /// Flat border around the grid (m).
    pub border_size: f64,
    pub proportions: TerrainProportions,
    /// Promote and demote envs between levels at reset.
    pub curriculum: bool,
    /// Envs start on levels below this.
    pub max_init_level: usize,
    /// Ground friction when friction is not randomised.
    pub friction: f64,
    /// Seed of the terrain generator.
    pub seed: u64,
}

impl Default for TerrainConfig {
    fn default() -> Self {
        Self {
            kind: TerrainKind::Flat,
            tile_size: 8.0,
            num_levels: 10,
            num_cols: 20,
            horizontal_scale: 0.1,
            border_size: 5.0,
            proportions: TerrainProportions::default(),
            curriculum: true,
            max_init_level: 5,
            friction: 1.0,
            seed: 0,
        }
    }
}

impl TaskConfig {
    /// Reads and checks a task file and the robot file it names.
    pub fn load(path: &Path) -> Result<(Self, RobotConfig)> {
        let cfg: TaskConfig = super::read_toml(path)?;
        cfg.finish(path)
    }

    /// Parses task text as if read from `path` (robot paths resolve against it).
    pub fn from_str(path: &Path, text: &str) -> Result<(Self, RobotConfig)> {
        let cfg: TaskConfig = super::parse_toml(path, text)?;
        cfg.finish(path)
    }

    /// Loads the robot file, resolves the physics step against the model and checks the task.
    fn finish(mut self, path: &Path) -> Result<(Self, RobotConfig)> {
        self.path = path.to_path_buf();
        let robot = RobotConfig::load(&self.robot_path())?;
        self.env.resolve_step(|| {
            let model = robot.model_path();
            if !model.is_file() {
                // The robot file's key at fault, as the model builder would say it.
                return Err(crate::SimError::invalid(
                    &robot.path,
                    "model",
                    format!("model file {} does not exist", model.display()),
                ));
            }
            crate::model::own_timestep(&model)
        })?;
        self.check()?;
        Ok((self, robot))
    }

    /// The files an env of this task opens: the task and robot files and the model's folder
    /// (what a sandboxed process must still be able to read).
    pub fn input_paths(&self, robot: &RobotConfig) -> Vec<PathBuf> {
        vec![self.path.clone(), robot.path.clone(), robot.model_dir()]
    }

    /// The robot file, resolved against the task file's folder.
    pub fn robot_path(&self) -> PathBuf {
        self.path
            .parent()
            .unwrap_or(Path::new("."))
            .join(&self.robot)
    }

    /// Policy step (s).
    pub fn policy_dt(&self) -> f64 {
        self.env.sim_dt * self.env.decimation as f64
    }

    fn check(&self) -> Result<()> {
        let p = &self.path;
        let e = &self.env;
        let bad = |key: &str, msg: &str| Err(SimError::invalid(p, key, msg));
        if e.num_envs == 0 {
            return bad("env.num_envs", "must be at least 1");
        }
        if !(e.sim_dt > 0.0 && e.sim_dt <= 0.05) {
            return bad("env.sim_dt", "must be in (0, 0.05] seconds");
        }
        if e.decimation == 0 {
            return bad("env.decimation", "must be at least 1");
        }
        if !(e.episode_length_s > self.policy_dt()) {
            return bad(
                "env.episode_length_s",
                "must be longer than one policy step",
            );
        }
        let c = &self.commands;
        for (key, r) in [
            ("commands.lin_vel_x", c.lin_vel_x),
            ("commands.lin_vel_y", c.lin_vel_y),
            ("commands.ang_vel_yaw", c.ang_vel_yaw),
            ("commands.heading", c.heading),
        ] {
            if !(r[0] <= r[1]) {
                return bad(key, "range must be [low, high] with low <= high");
            }
        }
        if !(c.resampling_time > 0.0) {
            return bad("commands.resampling_time", "must be positive");
        }
        if !(0.0..=1.0).contains(&c.standing_share) {
            return bad("commands.standing_share", "must be in [0, 1]");
        }
        let d = &self.domain_rand;
        if d.model_variants == 0 {
            return bad("domain_rand.model_variants", "must be at least 1");
        }
        for (key, r) in [
            ("domain_rand.friction", &d.friction),
            ("domain_rand.added_mass", &d.added_mass),
            ("domain_rand.com_offset", &d.com_offset),
            ("domain_rand.motor_strength", &d.motor_strength),
            ("domain_rand.kp_scale", &d.kp_scale),
            ("domain_rand.kd_scale", &d.kd_scale),
            ("domain_rand.action_latency", &d.action_latency),
        ] {
            if !(r.range[0] <= r.range[1]) {
                return bad(key, "range must be [low, high] with low <= high");
            }
        }
        if d.friction.range[0] < 0.0 {
            return bad("domain_rand.friction", "friction cannot be negative");
        }
        if d.action_latency.range[0] < 0.0 || d.action_latency.range[1] > 8.0 {
            return bad(
                "domain_rand.action_latency",
                "latency must lie within 0 to 8 policy steps",
            );
        }
        if d.push.enabled && !(d.push.interval_s > 0.0) {
            return bad("domain_rand.push.interval_s", "must be positive");
        }
        let t = &self.terrain;
        if t.kind == TerrainKind::Grid {
            if t.num_levels == 0 || t.num_cols == 0 {
                return bad("terrain", "num_levels and num_cols must be at least 1");
            }
            if !(t.horizontal_scale > 0.0 && t.tile_size >= 10.0 * t.horizontal_scale) {
                return bad(
                    "terrain.horizontal_scale",
                    "must be positive and at most a tenth of tile_size",
                );
            }
            let pr = &t.proportions;
            let sum = pr.flat
                + pr.rough
                + pr.smooth_slope
                + pr.rough_slope
                + pr.stairs_up
                + pr.stairs_down
                + pr.obstacles;
            if !(sum > 0.0)
                || [
                    pr.flat,
                    pr.rough,
                    pr.smooth_slope,
                    pr.rough_slope,
                    pr.stairs_up,
                    pr.stairs_down,
                    pr.obstacles,
                ]
                .iter()
                .any(|x| *x < 0.0)
            {
                return bad(
                    "terrain.proportions",
                    "shares must be non-negative with a positive sum",
                );
            }
        }
        let o = &self.observations;
        if o.gait_clock && !(o.gait_period > 0.0) {
            return bad("observations.gait_period", "must be positive");
        }
        Ok(())
    }
}
