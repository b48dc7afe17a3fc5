//! One environment: its MjData, random stream, buffers and episode bookkeeping. Everything here
//! runs inside the parallel loop and touches nothing but its own slot and read-only shared data.
use super::Shared;
use super::stats::{EpisodeStats, Termination};
use crate::codec::{CodecError, Reader, Writer};
use crate::math::{quat_rotate, quat_rotate_inverse, quat_to_euler, wrap_angle, yaw_quat};
use anybipe_rng::Rng;
use anybipe_state::State;
use mujoco_rs::prelude::*;
use std::sync::Arc;

/// Count of MuJoCo's instability warnings (bad qpos, qvel, qacc or ctrl) so far.
fn instability_warnings(data: &MjData<Arc<MjModel>>) -> i64 {
    use mujoco_rs::mujoco_c::mjtWarning::*;
    let w = data.warning();
    [
        mjWARN_BADQPOS,
        mjWARN_BADQVEL,
        mjWARN_BADQACC,
        mjWARN_BADCTRL,
    ]
    .iter()
    .map(|k| w[*k as usize].number as i64)
    .sum()
}

/// Writes or reads every field of `State`, in declaration order.
macro_rules! state_fields {
    ($m:ident, $s:expr, $x:expr) => {
        state_fields!(@ $m, $s, $x; dt episode_time max_episode_time episode_step base_pos base_quat base_euler
            base_lin_vel base_ang_vel last_base_lin_vel projected_gravity base_height base_height_target
            dof_pos default_dof_pos dof_vel last_dof_vel dof_acc torques dof_pos_limits_lower
            dof_pos_limits_upper dof_vel_limits torque_limits actions last_actions last_last_actions commands
            feet_pos feet_vel feet_height feet_contact feet_first_contact feet_contact_forces feet_air_time
            feet_last_air_time feet_last_swing_height feet_contact_time body_contact body_contact_forces
            gait_phase gait_period terrain_level total_mass)
    };
    (@ put, $s:expr, $w:expr; $($f:ident)*) => {
        // Exhaustive on purpose: a field added to `State` but not listed here fails to compile.
        let State { $($f: _),* } = &$s;
        $( $w.put(&$s.$f); )*
    };
    (@ get, $s:expr, $r:expr; $($f:ident)*) => { $( $s.$f = $r.get()?; )* };
}

/// Per-env randomised drive parameters, drawn at every reset.
#[derive(Debug, Clone)]
struct Drive {
    kp_scale: f64,
    kd_scale: f64,
    motor_strength: f64,
    latency: usize,
}

/// One environment of the batch.
pub(crate) struct Slot {
    pub index: usize,
    data: MjData<Arc<MjModel>>,
    variant: usize,
    rng: Rng,
    pub state: State,
    pub obs: Vec<f32>,
    pub privileged: Vec<f32>,
    pub reward: f32,
    pub done: bool,
    pub time_out: bool,
    pub finished: Option<EpisodeStats>,
    terms: Vec<f32>,
    episode_sums: Vec<f32>,
    episode_reward: f32,
    monitor_terms: Vec<f32>,
    monitor_sums: Vec<f32>,
    pub level: usize,
    pub col: usize,
    origin: [f64; 3],
    pub commands: [f64; 4],
    drive: Drive,
    /// Last actions, newest first; index = latency.
    history: Vec<Vec<f32>>,
    targets: Vec<f64>,
    body_forces: Vec<[f64; 3]>,
    pushes: u32,
    last_contacts: Vec<bool>,
    /// Highest foot height of the current swing, per foot.
    swing_peak: Vec<f32>,
    /// Time spent inside `mj_step` since the env was built (ns): the physics share of a step.
    pub physics_ns: u64,
    /// Time spent evaluating the reward terms (ns).
    pub reward_ns: u64,
    /// Time spent in this env's share of `LocomotionEnv::step` (ns): physics, bookkeeping, observation.
    pub busy_ns: u64,
    /// Scratch for the height samples of the critic observation.
    heights: Vec<f32>,
}

impl Slot {
    pub fn new(index: usize, shared: &Shared, level: usize, col: usize) -> Self {
        let r = &shared.robot;
        let n = r.num_dof();
        let variant = 0;
        let mut slot = Self {
            index,
            data: MjData::new(shared.variants[variant].model.clone()),
            variant,
            rng: Rng::new(shared.task.env.seed, index as u64 + 1),
            state: State::sized(n, r.feet.len(), r.penalize_bodies.len()),
            obs: vec![0.0; shared.layout.num_obs()],
            privileged: vec![0.0; shared.layout.num_privileged()],
            reward: 0.0,
            done: false,
            time_out: false,
            finished: None,
            terms: vec![0.0; shared.term_names.len()],
            episode_sums: vec![0.0; shared.term_names.len()],
            episode_reward: 0.0,
            monitor_terms: vec![0.0; shared.monitor_names.len()],
            monitor_sums: vec![0.0; shared.monitor_names.len()],
            level,
            col,
            origin: shared.terrain.origin(level, col),
            commands: [0.0; 4],
            drive: Drive {
                kp_scale: 1.0,
                kd_scale: 1.0,
                motor_strength: 1.0,
                latency: 0,
            },
            history: vec![vec![0.0; n]; 3],
            targets: vec![0.0; n],
            body_forces: vec![[0.0; 3]; shared.robot.model.ffi().nbody as usize],
            pushes: 0,
            last_contacts: vec![false; r.feet.len()],
            swing_peak: vec![0.0; r.feet.len()],
            physics_ns: 0,
            reward_ns: 0,
            busy_ns: 0,
            heights: vec![
                0.0;
                shared.task.observations.measured_points_x.len()
                    * shared.task.observations.measured_points_y.len()
            ],
        };
        let st = &mut slot.state;
        st.dt = shared.task.policy_dt() as f32;
        st.max_episode_time = shared.task.env.episode_length_s as f32;
        st.base_height_target = r.robot.nominal_base_height as f32;
        st.gait_period = shared.task.observations.gait_period as f32;
        for (i, j) in r.joints.iter().enumerate() {
            st.default_dof_pos[i] = j.default as f32;
            st.dof_pos_limits_lower[i] = j.range[0] as f32;
            st.dof_pos_limits_upper[i] = j.range[1] as f32;
            st.dof_vel_limits[i] = j.velocity_limit as f32;
            st.torque_limits[i] = j.torque_limit as f32;
        }
        slot.reset(shared);
        slot.finished = None;
        slot.observe(shared);
        slot
    }

    /// One policy step: PD over `decimation` physics steps, then bookkeeping, reward, reset, observation.
    pub fn step(&mut self, shared: &Shared, action: &[f32]) {
        let task = &shared.task;
        let robot = &shared.robot;
        let clip = task.env.clip_actions as f32;
        // Newest first: shift by swapping the buffers (no copies; `rotate_right` showed up at
        // 1 % of a step in a profile).
        for i in (1..self.history.len()).rev() {
            self.history.swap(i, i - 1);
        }
        for (h, a) in self.history[0].iter_mut().zip(action) {
            *h = a.clamp(-clip, clip);
        }
        let applied = &self.history[self.drive.latency.min(self.history.len() - 1)];
        for ((t, j), a) in self.targets.iter_mut().zip(&robot.joints).zip(applied) {
            *t = j.default + robot.action_scale * *a as f64;
        }
        let time0 = self.data.time();
        let warnings0 = instability_warnings(&self.data);
        for _ in 0..task.env.decimation {
            self.apply_pd(shared);
            let t0 = std::time::Instant::now();
            self.data.step();
            self.physics_ns += t0.elapsed().as_nanos() as u64;
        }
        // MuJoCo handles a diverged simulation itself: it resets the data (which rewinds its clock) or
        // drops a huge control, and counts a warning. Either means this step's physics is not valid.
        let expected = time0 + task.env.decimation as f64 * task.env.sim_dt;
        let finite = (self.data.time() - expected).abs() < 0.5 * task.env.sim_dt
            && instability_warnings(&self.data) == warnings0
            && self.data.qpos().iter().all(|x| x.is_finite());
        self.post_physics(shared, finite);
    }

    fn apply_pd(&mut self, shared: &Shared) {
        let d = &self.drive;
        let (qpos, qvel) = (self.data.qpos(), self.data.qvel());
        let mut taus = [0.0f64; 64];
        for (i, (j, t)) in shared.robot.joints.iter().zip(&self.targets).enumerate() {
            let tau = d.motor_strength
                * (j.kp * d.kp_scale * (t - qpos[j.qpos_adr])
                    - j.kd * d.kd_scale * qvel[j.dof_adr]);
            taus[i] = tau.clamp(-j.torque_limit, j.torque_limit);
        }
        let ctrl = self.data.ctrl_mut();
        for (i, j) in shared.robot.joints.iter().enumerate() {
            ctrl[j.actuator] = taus[i] / j.gear;
            self.state.torques[i] = taus[i] as f32;
        }
    }

    fn post_physics(&mut self, shared: &Shared, finite: bool) {
        let task = &shared.task;
        let robot = &shared.robot;
        let dt = task.policy_dt();
        self.state.episode_step += 1;
        self.state.episode_time = self.state.episode_step as f32 * dt as f32;
        self.read_state(shared);
        let step = self.state.episode_step;
        let every = |seconds: f64| ((seconds / dt).round() as u32).max(1);
        if step.is_multiple_of(every(task.commands.resampling_time)) {
            self.resample_commands(shared);
        }
        self.update_heading_command(shared);
        let push = &task.domain_rand.push;
        if push.enabled && step.is_multiple_of(every(push.interval_s)) {
            let m = push.max_vel_xy as f32;
            let (vx, vy) = (
                self.rng.uniform(-m, m) as f64,
                self.rng.uniform(-m, m) as f64,
            );
            let adr = robot.base_dof_adr;
            let qvel = self.data.qvel_mut();
            qvel[adr] = vx;
            qvel[adr + 1] = vy;
            self.pushes += 1;
        }
        let cause = self.check_termination(shared, finite);
        // Rewards.
        self.reward = 0.0;
        if let Some(reward) = &shared.reward {
            let t0 = std::time::Instant::now();
            reward.evaluate(&self.state, &mut self.terms);
            self.reward_ns += t0.elapsed().as_nanos() as u64;
            let dt = dt as f32;
            for (sum, t) in self.episode_sums.iter_mut().zip(&self.terms) {
                let v = if t.is_finite() { *t } else { 0.0 };
                *sum += v * dt;
                self.reward += v * dt;
            }
            if task.env.only_positive_rewards {
                self.reward = self.reward.max(0.0);
            }
        }
        self.episode_reward += self.reward;
        // Monitor terms are measured like reward terms but never reach the optimised reward.
        if let Some(monitor) = &shared.monitor {
            monitor.evaluate(&self.state, &mut self.monitor_terms);
            for (sum, t) in self.monitor_sums.iter_mut().zip(&self.monitor_terms) {
                *sum += if t.is_finite() { *t * dt as f32 } else { 0.0 };
            }
        }
        self.done = cause.is_some();
        self.time_out = cause == Some(Termination::TimeOut);
        if let Some(cause) = cause {
            self.finished = Some(EpisodeStats {
                env: self.index,
                steps: self.state.episode_step,
                survival_s: self.state.episode_time,
                total_reward: self.episode_reward,
                term_sums: self.episode_sums.clone(),
                monitor_sums: self.monitor_sums.clone(),
                terrain_level: self.level,
                pushes: self.pushes,
                cause,
            });
            self.reset(shared);
        }
        self.observe(shared);
        let st = &mut self.state;
        st.last_last_actions.copy_from_slice(&st.last_actions);
        st.last_actions.copy_from_slice(&st.actions);
        st.last_dof_vel.copy_from_slice(&st.dof_vel);
        st.last_base_lin_vel = st.base_lin_vel;
    }

    /// Fills the state catalog from MjData (everything but rewards).
    fn read_state(&mut self, shared: &Shared) {
        let robot = &shared.robot;
        let terrain = &shared.terrain;
        let m = &*robot.model;
        let d = &self.data;
        let st = &mut self.state;
        let qpos = d.qpos();
        let qvel = d.qvel();
        let b = robot.base_qpos_adr;
        let pos = [qpos[b], qpos[b + 1], qpos[b + 2]];
        let quat = [qpos[b + 3], qpos[b + 4], qpos[b + 5], qpos[b + 6]];
        let v = robot.base_dof_adr;
        let lin_world = [qvel[v], qvel[v + 1], qvel[v + 2]];
        let lin = quat_rotate_inverse(quat, lin_world);
        let grav = quat_rotate_inverse(quat, [0.0, 0.0, -1.0]);
        st.base_pos = pos.map(|x| x as f32);
        st.base_quat = quat.map(|x| x as f32);
        st.base_euler = quat_to_euler(quat).map(|x| x as f32);
        st.base_lin_vel = lin.map(|x| x as f32);
        st.base_ang_vel = [qvel[v + 3] as f32, qvel[v + 4] as f32, qvel[v + 5] as f32];
        st.projected_gravity = grav.map(|x| x as f32);
        st.base_height = (pos[2] - terrain.height_at(pos[0], pos[1])) as f32;
        let dt = st.dt;
        for (i, j) in robot.joints.iter().enumerate() {
            st.dof_pos[i] = qpos[j.qpos_adr] as f32;
            st.dof_vel[i] = qvel[j.dof_adr] as f32;
            st.dof_acc[i] = (st.dof_vel[i] - st.last_dof_vel[i]) / dt;
        }
        st.actions.copy_from_slice(&self.history[0]);
        // Net contact force on every body (world frame), from the contacts of the last physics step.
        crate::contact::net_body_forces(m, d, robot.ground_geom, &mut self.body_forces);
        let threshold = shared.task.terminations.contact_force_threshold;
        let xpos = d.xpos();
        for (i, &body) in robot.feet.iter().enumerate() {
            let p = xpos[body];
            st.feet_pos[i] = p.map(|x| x as f32);
            let vel = d.object_velocity(MjtObjBase::mjOBJ_BODY, body, false);
            st.feet_vel[i] = [vel[3] as f32, vel[4] as f32, vel[5] as f32];
            st.feet_height[i] = (p[2] - terrain.height_at(p[0], p[1])) as f32;
            let f = self.body_forces[body];
            st.feet_contact_forces[i] = f.map(|x| x as f32);
            let contact = f[2] > threshold;
            crate::contact::update_foot_timing(
                st,
                i,
                contact,
                &mut self.last_contacts[i],
                &mut self.swing_peak[i],
                dt,
            );
        }
        for (i, &body) in robot.penalize_bodies.iter().enumerate() {
            let f = self.body_forces[body];
            let norm = (f[0] * f[0] + f[1] * f[1] + f[2] * f[2]).sqrt();
            st.body_contact_forces[i] = norm as f32;
            st.body_contact[i] = norm > threshold;
        }
        st.commands = self.commands.map(|x| x as f32);
        st.terrain_level = self.level as f32;
        st.gait_phase = if shared.task.observations.gait_clock {
            (st.episode_time / st.gait_period).fract()
        } else {
            0.0
        };
    }

    fn check_termination(&self, shared: &Shared, finite: bool) -> Option<Termination> {
        if !finite {
            return Some(Termination::NonFinite);
        }
        let t = &shared.task.terminations;
        let st = &self.state;
        for &body in &shared.robot.terminate_bodies {
            let f = self.body_forces[body];
            if (f[0] * f[0] + f[1] * f[1] + f[2] * f[2]).sqrt() > t.contact_force_threshold {
                let name = shared
                    .robot
                    .model
                    .id_to_name(MjtObjBase::mjOBJ_BODY, body)
                    .unwrap_or("?");
                return Some(Termination::Contact(name.to_string()));
            }
        }
        let tilt = (-st.projected_gravity[2] as f64).clamp(-1.0, 1.0).acos();
        if tilt > t.max_tilt {
            return Some(Termination::Orientation);
        }
        if t.min_base_height > 0.0 && (st.base_height as f64) < t.min_base_height {
            return Some(Termination::BaseHeight);
        }
        if st.episode_time as f64 >= shared.task.env.episode_length_s - 1e-6 {
            return Some(Termination::TimeOut);
        }
        None
    }

    fn resample_commands(&mut self, shared: &Shared) {
        let c = &shared.task.commands;
        let r = &mut self.rng;
        let u = |r: &mut Rng, range: [f64; 2]| r.uniform(range[0] as f32, range[1] as f32) as f64;
        let mut cmd = [
            u(r, c.lin_vel_x),
            u(r, c.lin_vel_y),
            u(r, c.ang_vel_yaw),
            u(r, c.heading),
        ];
        if (cmd[0] * cmd[0] + cmd[1] * cmd[1]).sqrt() < c.zero_threshold {
            cmd[0] = 0.0;
            cmd[1] = 0.0;
        }
        if c.standing_share > 0.0 && (r.unit() as f64) < c.standing_share {
            cmd = [0.0, 0.0, 0.0, self.state.base_euler[2] as f64];
        }
        self.commands = cmd;
        self.state.commands = cmd.map(|x| x as f32);
        self.update_heading_command(shared);
    }

    fn update_heading_command(&mut self, shared: &Shared) {
        let c = &shared.task.commands;
        if c.heading_command {
            let yaw = self.state.base_euler[2] as f64;
            self.commands[2] = (0.5 * wrap_angle(self.commands[3] - yaw))
                .clamp(c.ang_vel_yaw[0], c.ang_vel_yaw[1]);
            self.state.commands[2] = self.commands[2] as f32;
        }
    }

    /// Switches this env's data to model variant `k` (a no-op when it already uses it).
    fn use_variant(&mut self, shared: &Shared, k: usize) {
        if k != self.variant {
            // SAFETY: every variant is a copy of one model with only numeric fields changed, and
            // `make_variants` checked that all of them share one memory layout, which is what
            // `swap_model_unchecked` requires.
            unsafe {
                self.data
                    .swap_model_unchecked(shared.variants[k].model.clone());
            }
            self.variant = k;
        }
    }

    /// Curriculum, new model variant, randomised initial state, fresh buffers and commands.
    pub fn reset(&mut self, shared: &Shared) {
        let task = &shared.task;
        let robot = &shared.robot;
        let terrain = &shared.terrain;
        if terrain.is_grid() && task.terrain.curriculum && self.state.episode_step > 0 {
            let dx = self.state.base_pos[0] as f64 - self.origin[0];
            let dy = self.state.base_pos[1] as f64 - self.origin[1];
            let distance = (dx * dx + dy * dy).sqrt();
            let cmd =
                (self.commands[0] * self.commands[0] + self.commands[1] * self.commands[1]).sqrt();
            let up = distance > terrain.tile_size / 2.0;
            let down = !up && distance < cmd * task.env.episode_length_s * 0.5;
            if up {
                self.level += 1;
                if self.level >= terrain.num_levels {
                    self.level = self.rng.below(terrain.num_levels);
                }
            } else if down {
                self.level = self.level.saturating_sub(1);
            }
        }
        self.origin = terrain.origin(self.level, self.col);
        if shared.variants.len() > 1 {
            let k = self.rng.below(shared.variants.len());
            self.use_variant(shared, k);
        }
        self.data.reset();
        let init = &task.init_state;
        let r = &mut self.rng;
        let noise = |r: &mut Rng, amp: f64| {
            if amp > 0.0 {
                r.uniform(-amp as f32, amp as f32) as f64
            } else {
                0.0
            }
        };
        let x = self.origin[0] + noise(r, init.base_xy_noise);
        let y = self.origin[1] + noise(r, init.base_xy_noise);
        let ground = terrain.max_height_near(x, y, 0.3);
        let yaw = if init.random_yaw {
            r.uniform(-std::f32::consts::PI, std::f32::consts::PI) as f64
        } else {
            0.0
        };
        let quat = yaw_quat(yaw);
        let b = robot.base_qpos_adr;
        let v = robot.base_dof_adr;
        let z = ground + robot.robot.nominal_base_height + init.spawn_clearance;
        let lin = [
            noise(r, init.base_vel_noise),
            noise(r, init.base_vel_noise),
            noise(r, init.base_vel_noise),
        ];
        let ang = [
            noise(r, init.base_vel_noise),
            noise(r, init.base_vel_noise),
            noise(r, init.base_vel_noise),
        ];
        let dof_noise: Vec<(f64, f64)> = robot
            .joints
            .iter()
            .map(|_| (noise(r, init.dof_pos_noise), noise(r, init.dof_vel_noise)))
            .collect();
        {
            let qpos = self.data.qpos_mut();
            qpos[b..b + 3].copy_from_slice(&[x, y, z]);
            qpos[b + 3..b + 7].copy_from_slice(&quat);
            for (j, (dp, _)) in robot.joints.iter().zip(&dof_noise) {
                let lo = j.range[0].max(-1e9);
                let hi = j.range[1].min(1e9);
                qpos[j.qpos_adr] = (j.default + dp).clamp(lo, hi);
            }
        }
        {
            let qvel = self.data.qvel_mut();
            // The free joint's linear velocity is in the world frame, its angular velocity in the body frame.
            qvel[v..v + 3].copy_from_slice(&quat_rotate(quat, lin));
            qvel[v + 3..v + 6].copy_from_slice(&ang);
            for (j, (_, dv)) in robot.joints.iter().zip(&dof_noise) {
                qvel[j.dof_adr] = *dv;
            }
        }
        self.data.forward();
        let dr = &task.domain_rand;
        self.drive = Drive {
            kp_scale: dr.kp_scale.draw(r, 1.0),
            kd_scale: dr.kd_scale.draw(r, 1.0),
            motor_strength: dr.motor_strength.draw(r, 1.0),
            latency: if dr.action_latency.enabled {
                let (lo, hi) = (
                    dr.action_latency.range[0].round() as usize,
                    dr.action_latency.range[1].round() as usize,
                );
                lo + r.below(hi - lo + 1)
            } else {
                0
            },
        };
        for h in self.history.iter_mut() {
            h.iter_mut().for_each(|x| *x = 0.0);
        }
        self.episode_sums.iter_mut().for_each(|x| *x = 0.0);
        self.monitor_sums.iter_mut().for_each(|x| *x = 0.0);
        self.episode_reward = 0.0;
        self.pushes = 0;
        self.last_contacts.iter_mut().for_each(|x| *x = false);
        self.swing_peak.iter_mut().for_each(|x| *x = 0.0);
        let st = &mut self.state;
        st.episode_step = 0;
        st.episode_time = 0.0;
        st.actions.iter_mut().for_each(|x| *x = 0.0);
        st.feet_air_time.iter_mut().for_each(|x| *x = 0.0);
        st.feet_last_air_time.iter_mut().for_each(|x| *x = 0.0);
        st.feet_last_swing_height.iter_mut().for_each(|x| *x = 0.0);
        st.feet_contact_time.iter_mut().for_each(|x| *x = 0.0);
        st.feet_first_contact.iter_mut().for_each(|x| *x = false);
        st.total_mass = shared.variants[self.variant].total_mass as f32;
        self.read_state(shared);
        let st = &mut self.state;
        st.last_actions.iter_mut().for_each(|x| *x = 0.0);
        st.last_last_actions.iter_mut().for_each(|x| *x = 0.0);
        st.last_dof_vel.copy_from_slice(&st.dof_vel);
        st.dof_acc.iter_mut().for_each(|x| *x = 0.0);
        st.last_base_lin_vel = st.base_lin_vel;
        st.torques.iter_mut().for_each(|x| *x = 0.0);
        self.resample_commands(shared);
    }

    /// MuJoCo's generalised positions.
    pub fn qpos(&self) -> &[f64] {
        self.data.qpos()
    }

    /// Appends everything this env needs to continue bit for bit: its MuJoCo state and its bookkeeping.
    pub fn snapshot(&self, w: &mut Writer) {
        let spec = mujoco_rs::mujoco_c::mjtState::mjSTATE_INTEGRATION as u32;
        w.put(&self.variant)
            .put(&self.data.state(spec).to_vec())
            .put(&self.rng.to_state());
        state_fields!(put, self.state, w);
        w.put(&self.obs)
            .put(&self.privileged)
            .put(&self.episode_sums)
            .put(&self.episode_reward)
            .put(&self.monitor_sums);
        w.put(&self.level)
            .put(&self.col)
            .put(&self.origin)
            .put(&self.commands);
        let d = &self.drive;
        w.put(&d.kp_scale)
            .put(&d.kd_scale)
            .put(&d.motor_strength)
            .put(&d.latency);
        w.put(&self.history)
            .put(&self.targets)
            .put(&self.pushes)
            .put(&self.last_contacts)
            .put(&self.swing_peak);
    }

    /// Restores what [`Slot::snapshot`] wrote.
    pub fn restore(&mut self, shared: &Shared, r: &mut Reader) -> Result<(), CodecError> {
        let variant: usize = r.get()?;
        if variant >= shared.variants.len() {
            return Err(CodecError(format!(
                "model variant {variant} of {}",
                shared.variants.len()
            )));
        }
        self.use_variant(shared, variant);
        let spec = mujoco_rs::mujoco_c::mjtState::mjSTATE_INTEGRATION as u32;
        let mj: Vec<f64> = r.get()?;
        self.data
            .set_state(&mj, spec)
            .map_err(|e| CodecError(e.to_string()))?;
        self.rng = Rng::from_state(r.get()?);
        state_fields!(get, self.state, r);
        self.obs = r.get()?;
        self.privileged = r.get()?;
        self.episode_sums = r.get()?;
        self.episode_reward = r.get()?;
        self.monitor_sums = r.get()?;
        self.level = r.get()?;
        self.col = r.get()?;
        self.origin = r.get()?;
        self.commands = r.get()?;
        self.drive = Drive {
            kp_scale: r.get()?,
            kd_scale: r.get()?,
            motor_strength: r.get()?,
            latency: r.get()?,
        };
        self.history = r.get()?;
        self.targets = r.get()?;
        self.pushes = r.get()?;
        self.last_contacts = r.get()?;
        self.swing_peak = r.get()?;
        if self.obs.len() != shared.layout.num_obs()
            || self.episode_sums.len() != shared.term_names.len()
            || self.monitor_sums.len() != shared.monitor_names.len()
        {
            return Err(CodecError(
                "snapshot of another task, reward or monitor".into(),
            ));
        }
        // Derived MuJoCo quantities (positions, contacts) are recomputed by the next step's forward pass.
        self.data.forward();
        Ok(())
    }

    /// Writes the policy and privileged observations.
    fn observe(&mut self, shared: &Shared) {
        let o = &shared.task.observations;
        let s = &o.scales;
        let st = &self.state;
        let clip = shared.task.env.clip_observations as f32;
        let p = &mut self.privileged;
        let mut k = 0;
        let mut put = |x: f32| {
            p[k] = x;
            k += 1;
        };
        for a in st.base_lin_vel {
            put(a * s.lin_vel as f32);
        }
        for a in st.base_ang_vel {
            put(a * s.ang_vel as f32);
        }
        st.projected_gravity.iter().for_each(|g| put(*g));
        put(st.commands[0] * s.lin_vel as f32);
        put(st.commands[1] * s.lin_vel as f32);
        put(st.commands[2] * s.ang_vel as f32);
        for (q, q0) in st.dof_pos.iter().zip(&st.default_dof_pos) {
            put((q - q0) * s.dof_pos as f32);
        }
        st.dof_vel.iter().for_each(|x| put(x * s.dof_vel as f32));
        st.actions.iter().for_each(|x| put(*x));
        if o.gait_clock {
            let phase = st.gait_phase * std::f32::consts::TAU;
            put(phase.sin());
            put(phase.cos());
        }
        if o.height_samples && shared.terrain.is_grid() {
            let (bx, by, bz) = (st.base_pos[0] as f64, st.base_pos[1] as f64, st.base_pos[2]);
            let heights = &mut self.heights;
            shared.terrain.sample_grid(
                bx,
                by,
                st.base_euler[2] as f64,
                &o.measured_points_x,
                &o.measured_points_y,
                heights,
            );
            let scale = s.height_measurements as f32;
            for h in heights.iter() {
                put((bz - 0.5 - h).clamp(-1.0, 1.0) * scale);
            }
        }
        for f in &st.feet_contact_forces {
            f.iter().for_each(|x| put(x * s.contact_forces as f32));
        }
        let variant = &shared.variants[self.variant];
        put(variant.friction as f32);
        put(variant.added_mass as f32);
        put(self.drive.motor_strength as f32);
        debug_assert_eq!(k, p.len());
        for x in p.iter_mut() {
            *x = x.clamp(-clip, clip);
        }
        // The policy observation is the privileged prefix, without base velocity if so configured, plus noise.
        let start = if o.base_lin_vel { 0 } else { 3 };
        let src = &self.privileged[start..start + self.obs.len()];
        for ((dst, x), amp) in self.obs.iter_mut().zip(src).zip(&shared.layout.noise) {
            let n = if *amp > 0.0 {
                self.rng.symmetric() * amp
            } else {
                0.0
            };
            *dst = (x + n).clamp(-clip, clip);
        }
    }
}
