//! Builds the MuJoCo model of a task: the robot (MJCF or URDF) plus floating base, torque motors,
//! locked joints and the terrain, all through MuJoCo's model editing, and resolves every name in the
//! robot file to an index.
//!
//! Locked joints are welded: deleted from the model, so that their bodies ride rigidly at the
//! joints' `qpos0`. An equality constraint per joint holds the same pose, but it adds degrees of
//! freedom and constraint rows to every physics step: welded, humanoid12's 9 locked joints cost
//! nothing and its raw physics runs 1.38x as fast (`BENCH_TASK=locks cargo bench -p anybipe-sim
//! --bench env_step`).
use crate::config::{RobotConfig, TaskConfig};
use crate::error::{Result, SimError};
use crate::terrain::Terrain;
use mujoco_rs::mujoco_c::{mjtEq, mjtJoint, mjtTrn};
use mujoco_rs::prelude::*;
use std::path::Path;
use std::sync::Arc;

/// Name of the ground geom the builder adds.
pub const GROUND_GEOM: &str = "anybipe_ground";

/// One actuated joint, resolved.
#[derive(Debug, Clone)]
pub struct JointInfo {
    pub name: String,
    pub qpos_adr: usize,
    pub dof_adr: usize,
    /// Actuator driving it and its gear (ctrl = torque / gear).
    pub actuator: usize,
    pub gear: f64,
    /// Joint axis in the frame of its body.
    pub axis: [f64; 3],
    /// Position limits; infinite when the joint is unlimited.
    pub range: [f64; 2],
    pub default: f64,
    pub kp: f64,
    pub kd: f64,
    pub torque_limit: f64,
    pub velocity_limit: f64,
}

/// The compiled model of a task with every robot-file name resolved.
#[derive(Debug, Clone)]
pub struct RobotModel {
    pub model: Arc<MjModel>,
    pub robot: RobotConfig,
    pub joints: Vec<JointInfo>,
    pub base_body: usize,
    pub base_qpos_adr: usize,
    pub base_dof_adr: usize,
    pub feet: Vec<usize>,
    pub terminate_bodies: Vec<usize>,
    pub penalize_bodies: Vec<usize>,
    /// Geoms of the robot (all geoms of bodies under the base).
    pub robot_geoms: Vec<usize>,
    pub ground_geom: usize,
    /// Total robot mass (kg) of the unrandomised model.
    pub total_mass: f64,
    pub action_scale: f64,
    /// The model file's own physics step (s), which the task's `sim_dt` replaced: a model made
    /// for a smaller step (stiff springs, closed loops) can blow up at a larger one.
    pub model_timestep: f64,
}

fn model_error(path: &Path, message: impl std::fmt::Display) -> SimError {
    SimError::Model {
        path: path.to_path_buf(),
        message: message.to_string(),
    }
}

/// Names of objects of `kind` in `model`, for hints.
fn names(model: &MjModel, kind: MjtObjBase, count: usize) -> Vec<String> {
    (0..count)
        .filter_map(|i| model.id_to_name(kind, i).map(str::to_string))
        .filter(|n| !n.is_empty())
        .collect()
}

fn hint(candidates: &[String], wanted: &str) -> String {
    let lower = wanted.to_lowercase();
    let close: Vec<&String> = candidates
        .iter()
        .filter(|c| {
            let c = c.to_lowercase();
            c.contains(&lower) || lower.contains(&c) || common_prefix(&c, &lower) >= 3
        })
        .take(5)
        .collect();
    let shown: Vec<&String> = if close.is_empty() {
        candidates.iter().take(12).collect()
    } else {
        close
    };
    if shown.is_empty() {
        String::new()
    } else {
        format!(
            " (did you mean one of: {})",
            shown
                .iter()
                .map(|s| format!("`{s}`"))
                .collect::<Vec<_>>()
                .join(", ")
        )
    }
}

fn common_prefix(a: &str, b: &str) -> usize {
    a.chars().zip(b.chars()).take_while(|(x, y)| x == y).count()
}

/// How the robot file's `locked_joints` are held still.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Locks {
    /// Deleted from the model (with their motors, joint sensors and keyframe entries): the bodies
    /// are welded at the joints' `qpos0`. What every task uses.
    Weld,
    /// Kept, each held at `qpos0` by a joint equality constraint: the same pose, at a higher
    /// physics cost. For the benchmark that measures the difference.
    Equality,
}

impl RobotModel {
    /// Builds the task's model: robot, floating base, motors, welded locks and terrain.
    pub fn build(task: &TaskConfig, robot: &RobotConfig, terrain: &Terrain) -> Result<Self> {
        Self::build_with(task, robot, terrain, Locks::Weld)
    }

    /// [`RobotModel::build`] with a choice of how locked joints are held.
    pub fn build_with(
        task: &TaskConfig,
        robot: &RobotConfig,
        terrain: &Terrain,
        locks: Locks,
    ) -> Result<Self> {
        let model_path = robot.model_path();
        if !model_path.is_file() {
            return Err(SimError::invalid(
                &robot.path,
                "model",
                format!("model file {} does not exist", model_path.display()),
            ));
        }
        let load = || MjSpec::from_xml(&model_path).map_err(|e| model_error(&model_path, e));
        // First pass: compile the model as written to check names against it.
        let plain = load()?.compile().map_err(|e| model_error(&model_path, e))?;
        let body_names = names(&plain, MjtObjBase::mjOBJ_BODY, plain.ffi().nbody as usize);
        let joint_names = names(&plain, MjtObjBase::mjOBJ_JOINT, plain.ffi().njnt as usize);
        let unknown =
            |key: &str, kind: &'static str, name: &str, all: &[String]| SimError::UnknownName {
                path: robot.path.clone(),
                key: key.to_string(),
                kind,
                name: name.to_string(),
                model: model_path.clone(),
                hint: hint(all, name),
            };
        let body_id = |key: &str, name: &str| {
            plain
                .name_to_id(MjtObjBase::mjOBJ_BODY, name)
                .ok_or_else(|| unknown(key, "body", name, &body_names))
        };
        let base_plain = body_id("base_body", &robot.base_body)?;
        if plain.body_parentid()[base_plain] != 0 {
            return Err(SimError::invalid(
                &robot.path,
                "base_body",
                format!(
                    "`{}` must be a direct child of the world body to float",
                    robot.base_body
                ),
            ));
        }
        for (key, list) in [
            ("feet", &robot.feet),
            ("terminate_contacts", &robot.terminate_contacts),
            ("penalize_contacts", &robot.penalize_contacts),
        ] {
            for name in list {
                body_id(key, name)?;
            }
        }
        let mut needs_motor = Vec::new();
        for (key, list) in [
            ("joints", &robot.joints),
            ("locked_joints", &robot.locked_joints),
        ] {
            for name in list {
                let j = plain
                    .name_to_id(MjtObjBase::mjOBJ_JOINT, name)
                    .ok_or_else(|| unknown(key, "joint", name, &joint_names))?;
                let ty = plain.jnt_type()[j];
                if ty != mjtJoint::mjJNT_HINGE && ty != mjtJoint::mjJNT_SLIDE {
                    return Err(SimError::invalid(
                        &robot.path,
                        key,
                        format!("joint `{name}` is not a hinge or slide joint"),
                    ));
                }
                if key == "joints" {
                    match find_actuator(&plain, j) {
                        Some(a)
                            if plain.actuator_biastype()[a]
                                != mujoco_rs::mujoco_c::mjtBias::mjBIAS_NONE =>
                        {
                            let act = plain
                                .id_to_name(MjtObjBase::mjOBJ_ACTUATOR, a)
                                .unwrap_or("?")
                                .to_string();
                            return Err(SimError::invalid(
                                &model_path,
                                "actuator",
                                format!(
                                    "actuator `{act}` on joint `{name}` is a servo; anybipe computes PD torques itself and needs a <motor> (or none, and it adds one)"
                                ),
                            ));
                        }
                        Some(_) => {}
                        None => needs_motor.push(name.clone()),
                    }
                }
            }
        }
        let has_free = {
            let adr = plain.body_jntadr()[base_plain];
            adr >= 0 && plain.jnt_type()[adr as usize] == mjtJoint::mjJNT_FREE
        };

        // Second pass: edit the spec and compile the task model.
        let mut spec = load()?;
        if !has_free {
            let base = spec
                .body_mut(&robot.base_body)
                .ok_or_else(|| unknown("base_body", "body", &robot.base_body, &body_names))?;
            base.add_free_joint();
        }
        let torque_limits =
            robot
                .torque_limits
                .expand(robot.joints.len(), &robot.path, "torque_limits")?;
        for name in &needs_motor {
            let i = robot
                .joints
                .iter()
                .position(|j| j == name)
                .expect("listed joint");
            let limit = torque_limits[i];
            let act = spec.add_actuator().with_trntype(mjtTrn::mjTRN_JOINT);
            act.set_to_motor();
            act.set_target(name);
            act.set_name(&format!("{name}_motor"))
                .map_err(|e| model_error(&model_path, e))?;
            act.ctrlrange_mut().copy_from_slice(&[-limit, limit]);
            act.set_ctrllimited(mujoco_rs::mujoco_c::mjtLimited::mjLIMITED_TRUE);
        }
        match locks {
            Locks::Weld => weld(&mut spec, &plain, &robot.locked_joints)
                .map_err(|e| model_error(&model_path, e))?,
            Locks::Equality => {
                for name in &robot.locked_joints {
                    let eq = spec.add_equality().with_type(mjtEq::mjEQ_JOINT);
                    eq.set_name1(name);
                    eq.data_mut()[..5].copy_from_slice(&[0.0; 5]);
                }
            }
        }
        terrain.add_to_spec(&mut spec, task.terrain.friction);
        let mut model = spec.compile().map_err(|e| model_error(&model_path, e))?;
        if let Some(key) = &robot.passive_keyframe {
            passive_from_keyframe(&mut model, robot, key)?;
        }
        let own = model.opt().timestep;
        model.opt_mut().timestep = task.env.sim_dt;
        let mut built = Self::resolve(model, task, robot)?;
        built.model_timestep = own;
        Ok(built)
    }

    fn resolve(model: MjModel, task: &TaskConfig, robot: &RobotConfig) -> Result<Self> {
        let n = robot.joints.len();
        let p = &robot.path;
        let default = robot.default_pose.expand(n, p, "default_pose")?;
        let kp = robot.kp.expand(n, p, "kp")?;
        let kd = robot.kd.expand(n, p, "kd")?;
        let tl = robot.torque_limits.expand(n, p, "torque_limits")?;
        let vl = robot.velocity_limits.expand(n, p, "velocity_limits")?;
        let id = |kind, name: &str| {
            model
                .name_to_id(kind, name)
                .expect("checked on the plain model")
        };
        let mut joints = Vec::with_capacity(n);
        for (i, name) in robot.joints.iter().enumerate() {
            let j = id(MjtObjBase::mjOBJ_JOINT, name);
            let actuator = find_actuator(&model, j).expect("every joint has a motor after editing");
            let range = if model.jnt_limited()[j] {
                model.jnt_range()[j]
            } else {
                [f64::NEG_INFINITY, f64::INFINITY]
            };
            joints.push(JointInfo {
                name: name.clone(),
                qpos_adr: model.jnt_qposadr()[j] as usize,
                dof_adr: model.jnt_dofadr()[j] as usize,
                actuator,
                gear: model.actuator_gear()[actuator][0],
                axis: model.jnt_axis()[j],
                range,
                default: default[i],
                kp: kp[i],
                kd: kd[i],
                torque_limit: tl[i],
                velocity_limit: vl[i],
            });
        }
        let base_body = id(MjtObjBase::mjOBJ_BODY, &robot.base_body);
        let free = model.body_jntadr()[base_body] as usize;
        let bodies = |list: &[String]| {
            list.iter()
                .map(|b| id(MjtObjBase::mjOBJ_BODY, b))
                .collect::<Vec<_>>()
        };
        let ground_geom = id(MjtObjBase::mjOBJ_GEOM, GROUND_GEOM);
        let robot_geoms = (0..model.ffi().ngeom as usize)
            .filter(|&g| model.body_rootid()[model.geom_bodyid()[g] as usize] as usize == base_body)
            .collect();
        let total_mass = (0..model.ffi().nbody as usize)
            .filter(|&b| model.body_rootid()[b] as usize == base_body)
            .map(|b| model.body_mass()[b])
            .sum();
        Ok(Self {
            model_timestep: task.env.sim_dt,
            joints,
            base_body,
            base_qpos_adr: model.jnt_qposadr()[free] as usize,
            base_dof_adr: model.jnt_dofadr()[free] as usize,
            feet: bodies(&robot.feet),
            terminate_bodies: bodies(&robot.terminate_contacts),
            penalize_bodies: bodies(&robot.penalize_contacts),
            robot_geoms,
            ground_geom,
            total_mass,
            action_scale: task.control.action_scale.unwrap_or(robot.action_scale),
            robot: robot.clone(),
            model: Arc::new(model),
        })
    }

    /// Number of actuated joints.
    pub fn num_dof(&self) -> usize {
        self.joints.len()
    }
}

/// Deletes the locked joints from `spec`, with the motors that drive them, the sensors that read
/// them or those motors, and their entries in every keyframe, so that the model still compiles
/// and its keyframes keep the other joints' values. `plain` is `spec` compiled as written.
fn weld(spec: &mut MjSpec, plain: &MjModel, locked: &[String]) -> std::result::Result<(), String> {
    if locked.is_empty() {
        return Ok(());
    }
    let is_locked = |n: &str| locked.iter().any(|l| l == n);
    // Spec order is compiled order, so the n-th actuator of the spec is actuator n of `plain`.
    let motors: Vec<(usize, String)> = spec
        .actuator_iter()
        .enumerate()
        .filter(|(_, a)| a.trntype() == mjtTrn::mjTRN_JOINT && is_locked(a.target()))
        .map(|(i, a)| (i, a.name().to_string()))
        .collect();
    let mut qpos_drop = Vec::new();
    let mut qvel_drop = Vec::new();
    for name in locked {
        let j = plain
            .name_to_id(MjtObjBase::mjOBJ_JOINT, name)
            .expect("checked on the plain model");
        qpos_drop.push(plain.jnt_qposadr()[j] as usize);
        qvel_drop.push(plain.jnt_dofadr()[j] as usize);
    }
    let ctrl_drop: Vec<usize> = motors.iter().map(|(i, _)| *i).collect();
    let keep = |v: &[f64], drop: &[usize], full: usize| -> Option<Vec<f64>> {
        (v.len() == full).then(|| {
            v.iter()
                .enumerate()
                .filter(|(i, _)| !drop.contains(i))
                .map(|(_, x)| *x)
                .collect()
        })
    };
    let (nq, nv, nu) = (
        plain.ffi().nq as usize,
        plain.ffi().nv as usize,
        plain.ffi().nu as usize,
    );
    for key in spec.key_iter_mut() {
        if let Some(q) = keep(key.qpos(), &qpos_drop, nq) {
            key.set_qpos(&q);
        }
        if let Some(v) = keep(key.qvel(), &qvel_drop, nv) {
            key.set_qvel(&v);
        }
        if !ctrl_drop.is_empty()
            && let Some(c) = keep(key.ctrl(), &ctrl_drop, nu)
        {
            key.set_ctrl(&c);
        }
    }
    let named_motor = |n: &str| !n.is_empty() && motors.iter().any(|(_, m)| m == n);
    // Delete one element per walk: no handle may outlive a deletion.
    while let Some(s) = spec.sensor_iter_mut().find(|s| {
        (s.objtype() == MjtObjBase::mjOBJ_JOINT && is_locked(s.objname()))
            || (s.objtype() == MjtObjBase::mjOBJ_ACTUATOR && named_motor(s.objname()))
    }) {
        // SAFETY: the handle is dropped at the end of this round; nothing else points at it.
        unsafe { s.delete() }.map_err(|e| format!("deleting a locked joint's sensor: {e}"))?;
    }
    while let Some(a) = spec
        .actuator_iter_mut()
        .find(|a| a.trntype() == mjtTrn::mjTRN_JOINT && is_locked(a.target()))
    {
        // SAFETY: as above.
        unsafe { a.delete() }.map_err(|e| format!("deleting a locked joint's motor: {e}"))?;
    }
    for name in locked {
        let j = spec
            .joint_mut(name)
            .ok_or_else(|| format!("locked joint `{name}` is not in the spec"))?;
        // SAFETY: as above.
        unsafe { j.delete() }.map_err(|e| format!("deleting locked joint `{name}`: {e}"))?;
    }
    Ok(())
}

/// Makes keyframe `key` the reset pose (`qpos0`) of every joint the robot file neither drives
/// nor locks, so that passive joints and loops start where the model's author closed them.
fn passive_from_keyframe(model: &mut MjModel, robot: &RobotConfig, key: &str) -> Result<()> {
    let nkey = model.ffi().nkey as usize;
    let keys = names(model, MjtObjBase::mjOBJ_KEY, nkey);
    let k = (0..nkey)
        .find(|&k| model.id_to_name(MjtObjBase::mjOBJ_KEY, k) == Some(key))
        .ok_or_else(|| {
            SimError::invalid(
                &robot.path,
                "passive_keyframe",
                format!(
                    "the model has no keyframe `{key}`{}",
                    if keys.is_empty() {
                        " (it has none)".to_string()
                    } else {
                        hint(&keys, key)
                    }
                ),
            )
        })?;
    let nq = model.ffi().nq as usize;
    let row = model.key_qpos()[k * nq..(k + 1) * nq].to_vec();
    let njnt = model.ffi().njnt as usize;
    let mut spans = Vec::new();
    for j in 0..njnt {
        let width = match model.jnt_type()[j] {
            mjtJoint::mjJNT_FREE => continue,
            mjtJoint::mjJNT_BALL => 4,
            _ => 1,
        };
        let name = model.id_to_name(MjtObjBase::mjOBJ_JOINT, j).unwrap_or("");
        if robot.joints.iter().any(|n| n == name) || robot.locked_joints.iter().any(|n| n == name) {
            continue;
        }
        spans.push((model.jnt_qposadr()[j] as usize, width));
    }
    let qpos0 = model.qpos0_mut();
    for (adr, width) in spans {
        qpos0[adr..adr + width].copy_from_slice(&row[adr..adr + width]);
    }
    Ok(())
}

/// The physics step a model file sets for itself (`<option timestep>`; MuJoCo's 0.002 s when it
/// sets none), read from the parsed file without compiling it.
pub fn own_timestep(model_path: &Path) -> Result<f64> {
    if !model_path.is_file() {
        return Err(model_error(model_path, "the model file does not exist"));
    }
    let spec = MjSpec::from_xml(model_path).map_err(|e| model_error(model_path, e))?;
    Ok(spec.option().timestep)
}

/// The actuator with a joint transmission on joint `j`, if any.
fn find_actuator(model: &MjModel, j: usize) -> Option<usize> {
    (0..model.ffi().nu as usize).find(|&a| {
        model.actuator_trntype()[a] == mjtTrn::mjTRN_JOINT
            && model.actuator_trnid()[a][0] as usize == j
    })
}

/// Turns off the parts of MuJoCo's step that the training env never uses and that cannot change a
/// trajectory, so training is bit for bit what it was with them on, only cheaper:
/// - sensors: the env reads MuJoCo's state (qpos, qvel, xpos, contacts), never `sensordata`, and
///   sensors never feed back into the dynamics (the accelerometer alone costs an extra
///   `mj_rnePostConstraint` pass);
/// - island discovery, when the model has one kinematic tree: every constraint of one tree lands
///   in one island, so the per-island solve is the whole-system solve with extra bookkeeping.
///
/// Together about 10 % of a point-foot physics step. The twin keeps its own model, sensors on;
/// `tests/skip_unused_physics.rs` holds the bit-for-bit claim against the full step.
pub fn skip_unused_physics(model: &mut MjModel) {
    let mut flags = MjtDisableBit::mjDSBL_SENSOR as i32;
    if model.ffi().ntree <= 1 {
        flags |= MjtDisableBit::mjDSBL_ISLAND as i32;
    }
    model.opt_mut().disableflags |= flags;
}
