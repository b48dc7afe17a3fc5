//! The sim-to-sim twin (the paper's Gazebo/MuJoCo stage): the exported ONNX policy, run through
//! tract, in a MuJoCo world set up the way a deployment differs from training (physics and PD at
//! 1 kHz, another solver and contact softness, heavier joint losses, a torque-speed curve, latency,
//! noisy sensors). The policy only sees what a robot measures: IMU, encoders, a leg-odometry
//! velocity estimate, the command and its own last action, with joints remapped by name between
//! the policy's order and the hardware's. Every control step goes to the state-tracker log.
use crate::config::{JointOrder, Segment, Solver, TwinConfig};
use crate::error::EvalError;
use crate::estimator::{self, PoseSlots};
use crate::observe::{Measurement, ObservationBuilder};
use crate::tracker::{Event, EventKind, Imu, Meta, SimTruth, StepRecord, TrackerWriter};
use anybipe_policy::OnnxPolicy;
use anybipe_rng::Rng;
use anybipe_sim::config::TerrainKind;
use anybipe_sim::contact::net_body_forces;
use anybipe_sim::math::quat_rotate_inverse;
use anybipe_sim::{RobotConfig, RobotModel, TaskConfig, Terrain};
use mujoco_rs::mujoco_c::mjtSolver;
use mujoco_rs::prelude::*;
use std::collections::VecDeque;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Hardware order of the joints: index `k` of a log vector is policy joint `order[k]`.
pub fn hardware_order(
    order: &JointOrder,
    joints: &[String],
    task: &Path,
) -> Result<Vec<usize>, EvalError> {
    match order {
        JointOrder::Named(n) if n == "policy" => Ok((0..joints.len()).collect()),
        JointOrder::Named(_) => {
            let mut idx: Vec<usize> = (0..joints.len()).collect();
            idx.sort_by(|a, b| joints[*a].cmp(&joints[*b]));
            Ok(idx)
        }
        JointOrder::List(list) => {
            let bad = |m: String| {
                EvalError::Config(crate::config::ConfigError::Invalid {
                    path: task.to_path_buf(),
                    section: "twin",
                    message: m,
                })
            };
            if list.len() != joints.len() {
                return Err(bad(format!(
                    "`joint_order` lists {} joints, the robot has {}",
                    list.len(),
                    joints.len()
                )));
            }
            let mut seen = vec![false; joints.len()];
            list.iter()
                .map(|n| {
                    let i = joints.iter().position(|j| j == n).ok_or_else(|| {
                        bad(format!(
                            "`joint_order` names `{n}`, which is not an actuated joint (joints: {})",
                            joints.join(", ")
                        ))
                    })?;
                    if std::mem::replace(&mut seen[i], true) {
                        return Err(bad(format!("`joint_order` names `{n}` twice")));
                    }
                    Ok(i)
                })
                .collect()
        }
    }
}

/// The terrain scenarios a twin config asks for on a task: `flat` and tile-type names.
pub fn scenarios(twin: &TwinConfig, task: &TaskConfig) -> Result<Vec<String>, EvalError> {
    let terrain = Terrain::new(&task.terrain);
    let mut types: Vec<&'static str> = Vec::new();
    if terrain.is_grid() {
        for t in &terrain.column_types {
            if !types.contains(&t.name()) {
                types.push(t.name());
            }
        }
    }
    let mut out = Vec::new();
    for s in &twin.terrains {
        let names: Vec<String> = if s == "all" {
            std::iter::once("flat".to_string())
                .chain(
                    types
                        .iter()
                        .filter(|t| **t != "flat")
                        .map(|t| t.to_string()),
                )
                .collect()
        } else if s == "flat" || types.contains(&s.as_str()) {
            vec![s.clone()]
        } else {
            return Err(EvalError::Config(crate::config::ConfigError::Invalid {
                path: task.path.clone(),
                section: "twin",
                message: format!(
                    "`terrains` names `{s}`, which this task's terrain does not have (flat{}{})",
                    if types.is_empty() { "" } else { ", " },
                    types.join(", ")
                ),
            }));
        };
        for n in names {
            if !out.contains(&n) {
                out.push(n);
            }
        }
    }
    Ok(out)
}

/// The result of one twin run.
#[derive(Debug, Clone)]
pub struct TwinRun {
    /// Terrain scenario (`flat`, `rough`, ...).
    pub scenario: String,
    /// The state-tracker log written.
    pub log: PathBuf,
    /// Planned duration of the schedule (s).
    pub planned_s: f64,
    /// Time of the fall, if the robot fell.
    pub fell_at: Option<f64>,
    /// What ended the run early, in words.
    pub fall_cause: Option<String>,
}

/// A twin world for one task and policy.
pub struct Twin<'a> {
    pub task: &'a TaskConfig,
    pub robot: &'a RobotConfig,
    pub config: &'a TwinConfig,
    pub policy: &'a OnnxPolicy,
}

fn gaussian(rng: &mut Rng) -> f64 {
    let u1 = (rng.unit() as f64).max(1e-12);
    let u2 = rng.unit() as f64;
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// Multiplies `q` by a small rotation about the base's x and y axes (IMU tilt error).
fn tilt(q: [f64; 4], ex: f64, ey: f64) -> [f64; 4] {
    let (hx, hy) = (0.5 * ex, 0.5 * ey);
    let d = [1.0, hx, hy, 0.0];
    let n = (1.0 + hx * hx + hy * hy).sqrt();
    let d = d.map(|x| x / n);
    [
        q[0] * d[0] - q[1] * d[1] - q[2] * d[2] - q[3] * d[3],
        q[0] * d[1] + q[1] * d[0] + q[2] * d[3] - q[3] * d[2],
        q[0] * d[2] - q[1] * d[3] + q[2] * d[0] + q[3] * d[1],
        q[0] * d[3] + q[1] * d[2] - q[2] * d[1] + q[3] * d[0],
    ]
}

/// The command of the schedule at time `t` (zero after its end).
pub fn command_at(schedule: &[Segment], t: f64) -> [f64; 3] {
    let mut start = 0.0;
    for s in schedule {
        if t < start + s.duration_s {
            return s.command;
        }
        start += s.duration_s;
    }
    [0.0; 3]
}

/// Builds a scenario's world with the twin's differences applied: the robot, its MuJoCo model and
/// the spawn point on the ground (x, y, ground height). The deployment runtime's `sim` robot
/// stands in this same world.
pub fn world(
    task_cfg: &TaskConfig,
    robot_cfg: &RobotConfig,
    config: &TwinConfig,
    scenario: &str,
) -> Result<(RobotModel, Arc<MjModel>, [f64; 3]), EvalError> {
    let mut task = task_cfg.clone();
    task.env.sim_dt = config.sim_dt;
    task.terrain.friction = config.friction;
    let terrain_cfg = task.terrain.clone();
    if scenario == "flat" {
        task.terrain.kind = TerrainKind::Flat;
    }
    let terrain = Terrain::new(&task.terrain);
    let origin = if scenario == "flat" {
        [0.0, 0.0, 0.0]
    } else {
        let col = terrain
            .column_types
            .iter()
            .position(|t| t.name() == scenario)
            .ok_or_else(|| EvalError::Policy {
                path: task_cfg.path.clone(),
                message: format!("no terrain column of type `{scenario}`"),
            })?;
        terrain.origin(config.level.min(terrain_cfg.num_levels - 1), col)
    };
    let robot = RobotModel::build(&task, robot_cfg, &terrain)?;
    let mut m = (*robot.model).clone();
    m.opt_mut().solver = match config.solver {
        Solver::Pgs => mjtSolver::mjSOL_PGS,
        Solver::Cg => mjtSolver::mjSOL_CG,
        Solver::Newton => mjtSolver::mjSOL_NEWTON,
    } as i32;
    for j in &robot.joints {
        m.dof_armature_mut()[j.dof_adr] *= config.armature_scale;
        m.dof_damping_mut()[j.dof_adr] *= config.damping_scale;
        m.dof_frictionloss_mut()[j.dof_adr] *= config.frictionloss_scale;
    }
    for r in m.geom_solref_mut().iter_mut() {
        r[0] = config.contact_timeconst;
        r[1] = config.contact_dampratio;
    }
    for &g in robot
        .robot_geoms
        .iter()
        .chain(std::iter::once(&robot.ground_geom))
    {
        m.geom_friction_mut()[g][0] = config.friction;
    }
    let ground = terrain.max_height_near(origin[0], origin[1], 0.3);
    Ok((robot, Arc::new(m), [origin[0], origin[1], ground]))
}

/// Stands the robot upright on `spawn` (the ground point `world` returns), its base at the nominal
/// height plus the task's spawn clearance, the joints at `joints` (policy order); forwards the
/// kinematics.
pub fn place(
    data: &mut MjData<Arc<MjModel>>,
    robot: &RobotModel,
    task: &TaskConfig,
    spawn: [f64; 3],
    joints: &[f64],
) {
    let pos = [
        spawn[0],
        spawn[1],
        spawn[2] + robot.robot.nominal_base_height + task.init_state.spawn_clearance,
    ];
    PoseSlots::of(robot).write(data.qpos_mut(), pos, [1.0, 0.0, 0.0, 0.0], joints);
    data.forward();
}

impl Twin<'_> {
    /// Physics steps per policy step.
    pub fn decimation(&self) -> usize {
        if self.config.decimation > 0 {
            self.config.decimation
        } else {
            ((self.task.policy_dt() / self.config.sim_dt).round() as usize).max(1)
        }
    }

    /// The default tracking command: the paper's 1.0 m/s and 0.1 rad/s, inside the task's ranges.
    pub fn default_track(&self) -> [f64; 3] {
        let c = &self.task.commands;
        [
            1.0f64.min(c.lin_vel_x[1]).max(0.0),
            0.0,
            0.1f64.min(c.ang_vel_yaw[1]).max(0.0),
        ]
    }

    /// Builds the scenario's model with the twin's differences applied.
    fn world(&self, scenario: &str) -> Result<(RobotModel, Arc<MjModel>, [f64; 3]), EvalError> {
        world(self.task, self.robot, self.config, scenario)
    }

    /// Runs the policy through the schedule on one scenario and writes `<dir>/twin_<scenario>.mcap`.
    pub fn run(&self, scenario: &str, dir: &Path) -> Result<TwinRun, EvalError> {
        let cfg = self.config;
        let (robot, model, spawn) = self.world(scenario)?;
        let joint_names: Vec<String> = robot.joints.iter().map(|j| j.name.clone()).collect();
        let n = joint_names.len();
        let hw = hardware_order(&cfg.joint_order, &joint_names, &self.task.path)?;
        let decimation = self.decimation();
        let control_dt = cfg.sim_dt * decimation as f64;
        let schedule = cfg.schedule_or(self.default_track());
        let planned_s: f64 = schedule.iter().map(|s| s.duration_s).sum();
        let steps = (planned_s / control_dt).round() as usize;
        let clip_act = self.task.env.clip_actions as f32;
        let latency_steps = (cfg.latency_s / cfg.sim_dt).round() as usize;
        let mut rng = Rng::new(cfg.seed, 0x7_717);
        let mut builder = ObservationBuilder::new(
            self.task,
            &robot,
            self.policy,
            control_dt,
            cfg.estimator_alpha,
        )?;
        let mut data = MjData::new(model.clone());
        let (b, v) = (robot.base_qpos_adr, robot.base_dof_adr);
        let defaults: Vec<f64> = robot.joints.iter().map(|j| j.default).collect();
        place(&mut data, &robot, self.task, spawn, &defaults);
        std::fs::create_dir_all(dir).map_err(|source| EvalError::Io {
            path: dir.to_path_buf(),
            source,
        })?;
        let path = dir.join(format!("twin_{scenario}.mcap"));
        let meta = Meta {
            schema_version: crate::tracker::SCHEMA_VERSION,
            robot: self.robot.name.clone(),
            source: format!("twin:{scenario}"),
            joint_names: hw.iter().map(|&i| joint_names[i].clone()).collect(),
            feet: self.robot.feet.clone(),
            control_dt,
            policy: None,
        };
        let mut log = TrackerWriter::create(&path, &meta)?;
        let bodies = crate::foxglove::Bodies::new(&model, &robot);
        log.scene(bodies.scene())?;
        log.event(&Event {
            t: 0.0,
            kind: EventKind::Start,
            note: format!("policy {}", self.policy.path().display()),
        })?;
        // Motor targets as the drivers receive them: (physics step from which they apply, targets).
        let mut pending: VecDeque<(usize, Vec<f64>)> = VecDeque::new();
        let mut targets = defaults.clone();
        let mut obs = vec![0.0f32; builder.len()];
        let mut out = Vec::new();
        let mut torques = vec![0.0f64; n];
        let mut body_forces = vec![[0.0f64; 3]; model.ffi().nbody as usize];
        let mut self_collisions = 0u32;
        let counts = cfg.encoder_counts;
        let quantise = |q: f64| {
            if counts == 0 {
                q
            } else {
                let step = std::f64::consts::TAU / counts as f64;
                (q / step).round() * step
            }
        };
        let mut fell: Option<(f64, String)> = None;
        let mut physics_step = 0usize;
        let mut fall_logged = false;
        let mut prev_v_world = [0.0f64; 3];
        for k in 0..steps {
            let t = k as f64 * control_dt;
            // What the robot measures.
            let (qpos, qvel) = (data.qpos(), data.qvel());
            let quat_true = [qpos[b + 3], qpos[b + 4], qpos[b + 5], qpos[b + 6]];
            let quat = tilt(
                quat_true,
                cfg.imu_tilt_noise * gaussian(&mut rng),
                cfg.imu_tilt_noise * gaussian(&mut rng),
            );
            let gyro = [0, 1, 2].map(|a| qvel[v + 3 + a] + cfg.gyro_noise * gaussian(&mut rng));
            let enc: Vec<f64> = robot
                .joints
                .iter()
                .map(|j| quantise(qpos[j.qpos_adr] + cfg.encoder_noise * gaussian(&mut rng)))
                .collect();
            let enc_vel: Vec<f64> = robot
                .joints
                .iter()
                .map(|j| qvel[j.dof_adr] + cfg.encoder_vel_noise * gaussian(&mut rng))
                .collect();
            let true_lin = quat_rotate_inverse(quat_true, [qvel[v], qvel[v + 1], qvel[v + 2]]);
            let base_pos = [qpos[b], qpos[b + 1], qpos[b + 2]];
            let threshold = self.task.terminations.contact_force_threshold;
            let foot_forces: Vec<[f64; 3]> = robot.feet.iter().map(|&f| body_forces[f]).collect();
            let sensed: Option<Vec<bool>> = cfg
                .foot_contact_sensors
                .then(|| foot_forces.iter().map(|f| f[2] > threshold).collect());
            // Accelerometer: specific force in the base frame over the last control step.
            let v_world = [qvel[v], qvel[v + 1], qvel[v + 2]];
            let acc = cfg.accelerometer.then(|| {
                let a = [0, 1, 2].map(|i| (v_world[i] - prev_v_world[i]) / control_dt);
                let f =
                    quat_rotate_inverse(quat_true, [a[0], a[1], a[2] + crate::estimator::GRAVITY]);
                f.map(|x| x + cfg.acc_noise * gaussian(&mut rng))
            });
            prev_v_world = v_world;
            let cmd = command_at(&schedule, t);
            let measured = Measurement {
                quat,
                gyro,
                acc,
                joint_pos: &enc,
                joint_vel: &enc_vel,
                foot_contacts: sensed.as_deref(),
            };
            builder.build(&measured, cmd, t, &mut obs);
            self.policy.run(&obs, 1, &mut out)?;
            let action: Vec<f32> = out.iter().map(|a| a.clamp(-clip_act, clip_act)).collect();
            let hw_vec = |x: &[f64]| hw.iter().map(|&i| x[i]).collect::<Vec<f64>>();
            log.step(&StepRecord {
                t,
                imu: Imu { quat, gyro, acc },
                joint_pos: hw_vec(&enc),
                joint_vel: hw_vec(&enc_vel),
                joint_torque: hw_vec(&torques),
                command: cmd,
                action: hw.iter().map(|&i| action[i] as f64).collect(),
                foot_contacts: sensed.clone(),
                foot_forces: cfg.foot_contact_sensors.then(|| foot_forces.clone()),
            })?;
            // Body poses from the last physics step's kinematics (at most one step old).
            log.transforms(t, &bodies.transforms(t, &data, [0.0; 3]))?;
            log.sim(&SimTruth {
                t,
                base_pos,
                base_quat: Some(quat_true),
                base_lin_vel: true_lin,
                foot_forces,
                self_collisions,
            })?;
            if let Some((_, cause)) = &fell {
                log.event(&Event {
                    t,
                    kind: EventKind::Fall,
                    note: cause.clone(),
                })?;
                fall_logged = true;
                break;
            }
            let new_targets: Vec<f64> = robot
                .joints
                .iter()
                .zip(&action)
                .map(|(j, a)| j.default + robot.action_scale * *a as f64)
                .collect();
            pending.push_back((physics_step + latency_steps, new_targets));
            builder.set_last_action(&action);
            // The motor drivers: PD at the physics rate on the true joint state, torque-speed limit.
            let mut finite = true;
            for _ in 0..decimation {
                while pending.front().is_some_and(|(at, _)| *at <= physics_step) {
                    targets = pending.pop_front().expect("front exists").1;
                }
                let (qpos, qvel) = (data.qpos(), data.qvel());
                for (i, j) in robot.joints.iter().enumerate() {
                    let w = qvel[j.dof_adr];
                    let limit = if cfg.torque_speed_curve && j.velocity_limit.is_finite() {
                        let knee = cfg.torque_speed_knee * j.velocity_limit;
                        let over = (w.abs() - knee).max(0.0) / (j.velocity_limit - knee);
                        j.torque_limit * (1.0 - over).max(0.0)
                    } else {
                        j.torque_limit
                    };
                    let tau = j.kp * (targets[i] - qpos[j.qpos_adr]) - j.kd * w;
                    torques[i] = tau.clamp(-limit, limit);
                }
                let ctrl = data.ctrl_mut();
                for (i, j) in robot.joints.iter().enumerate() {
                    ctrl[j.actuator] = torques[i] / j.gear;
                }
                data.step();
                physics_step += 1;
                if !data.qpos().iter().all(|x| x.is_finite()) {
                    finite = false;
                    break;
                }
            }
            self_collisions = net_body_forces(&model, &data, robot.ground_geom, &mut body_forces);
            let t_next = (k + 1) as f64 * control_dt;
            let qpos = data.qpos();
            let quat_now = [qpos[b + 3], qpos[b + 4], qpos[b + 5], qpos[b + 6]];
            let tilt_now = estimator::tilt(quat_now);
            let terms = &self.task.terminations;
            let ground_z = spawn[2];
            if !finite {
                fell = Some((t_next, "the simulation diverged".into()));
            } else if let Some(&body) = robot.terminate_bodies.iter().find(|&&bd| {
                let f = body_forces[bd];
                (f[0] * f[0] + f[1] * f[1] + f[2] * f[2]).sqrt() > terms.contact_force_threshold
            }) {
                let name = model
                    .id_to_name(MjtObjBase::mjOBJ_BODY, body)
                    .unwrap_or("?")
                    .to_string();
                fell = Some((t_next, format!("`{name}` touched the ground")));
            } else if tilt_now > terms.max_tilt {
                fell = Some((
                    t_next,
                    format!("tilted {tilt_now:.2} rad (limit {:.2})", terms.max_tilt),
                ));
            } else if terms.min_base_height > 0.0 && qpos[b + 2] - ground_z < terms.min_base_height
            {
                fell = Some((t_next, "the base dropped below min_base_height".into()));
            }
        }
        let fell_at = fell.as_ref().map(|(t, _)| *t);
        if let Some((t, cause)) = &fell
            && !fall_logged
        {
            log.event(&Event {
                t: *t,
                kind: EventKind::Fall,
                note: cause.clone(),
            })?;
        }
        if fell.is_none() {
            log.event(&Event {
                t: planned_s,
                kind: EventKind::End,
                note: String::new(),
            })?;
        }
        let log = log.finish()?;
        Ok(TwinRun {
            scenario: scenario.to_string(),
            log,
            planned_s,
            fell_at,
            fall_cause: fell.map(|(_, c)| c),
        })
    }
}
