//! The standing height, measured: the written robot file built as the env builds it (motors, locked
//! joints, ground, the model's own step), the legs held at the default pose by the env's PD law,
//! first on a vertical rail (base upright, free only in height: the legs take the weight even when
//! the robot cannot balance, like a point-foot biped), then released to see whether it stands.
use super::{Guess, OnboardError};
use anybipe_sim::RobotModel;
use anybipe_sim::TaskConfig;
use anybipe_sim::Terrain;
use mujoco_rs::prelude::*;
use std::path::Path;
use std::sync::Arc;

/// Seconds on the rail, then seconds released.
const RAIL_S: f64 = 1.5;
const FREE_S: f64 = 2.0;
/// A base tilted past this (rad) has fallen.
const FALLEN_TILT: f64 = 0.5;

/// What the settling run measured.
#[derive(Debug, Clone)]
pub struct Settled {
    /// Base height on the rail at the end (m): the robot file's `nominal_base_height`.
    pub height: f64,
    /// Whether the robot stayed upright for the whole release under PD alone.
    pub stands: bool,
    /// Seconds it stayed upright after the release.
    pub upright_s: f64,
    /// The physics step it ran at (s).
    pub sim_dt: f64,
}

/// Builds the robot file at `robot_file` on flat ground and settles it (see the module doc), at
/// the physics step `sim_dt` (`None`: the model's own).
pub fn settle(
    robot_file: &Path,
    guess: &Guess,
    sim_dt: Option<f64>,
) -> Result<Settled, OnboardError> {
    let mut text =
        "name = \"settle\"\nrobot = \"robot.toml\"\n[env]\nnum_envs = 1\nthreads = 1\n".to_string();
    if let Some(dt) = sim_dt {
        text.push_str(&format!("sim_dt = {dt:?}\n"));
    }
    let task_path = robot_file.with_file_name("settle.toml");
    let (task, robot) = TaskConfig::from_str(&task_path, &text)?;
    let built = RobotModel::build(&task, &robot, &Terrain::new(&task.terrain))?;
    let model = built.model.clone();
    let mut data = MjData::new(model.clone());
    let b = built.base_qpos_adr;
    let v = built.base_dof_adr;
    let dt = model.opt().timestep;
    {
        let q = data.qpos_mut();
        q[b..b + 7].copy_from_slice(&[0.0, 0.0, guess.geometric_height + 0.02, 1.0, 0.0, 0.0, 0.0]);
        for j in &built.joints {
            q[j.qpos_adr] = j.default;
        }
    }
    data.forward();
    let rail_steps = (RAIL_S / dt).round() as usize;
    let free_steps = (FREE_S / dt).round() as usize;
    let mut height = f64::NAN;
    let mut upright_s = 0.0;
    for step in 0..rail_steps + free_steps {
        pd(&built, &mut data);
        data.step();
        if !data.qpos().iter().all(|x| x.is_finite()) {
            return Err(OnboardError::Load(anybipe_sim::SimError::Model {
                path: built.robot.model_path(),
                message: format!(
                    "the simulation went non-finite {:.2} s into settling at {dt} s steps",
                    step as f64 * dt
                ),
            }));
        }
        if step < rail_steps {
            let q = data.qpos_mut();
            q[b] = 0.0;
            q[b + 1] = 0.0;
            q[b + 3..b + 7].copy_from_slice(&[1.0, 0.0, 0.0, 0.0]);
            let qd = data.qvel_mut();
            qd[v] = 0.0;
            qd[v + 1] = 0.0;
            qd[v + 3..v + 6].copy_from_slice(&[0.0; 3]);
            height = data.qpos()[b + 2];
        } else {
            let q = &data.qpos()[b + 3..b + 7];
            // Tilt of the base's z axis from the vertical: cos = 1 - 2 (x^2 + y^2).
            let cos = 1.0 - 2.0 * (q[1] * q[1] + q[2] * q[2]);
            if cos.clamp(-1.0, 1.0).acos() > FALLEN_TILT {
                break;
            }
            upright_s = (step + 1 - rail_steps) as f64 * dt;
        }
    }
    Ok(Settled {
        height,
        stands: upright_s >= FREE_S - 2.0 * dt,
        upright_s,
        sim_dt: dt,
    })
}

/// The env's PD law at zero action: hold each joint at its default, clipped to its torque limit.
fn pd(built: &RobotModel, data: &mut MjData<Arc<MjModel>>) {
    let taus: Vec<(usize, f64)> = built
        .joints
        .iter()
        .map(|j| {
            let q = data.qpos()[j.qpos_adr];
            let qd = data.qvel()[j.dof_adr];
            let tau = (j.kp * (j.default - q) - j.kd * qd).clamp(-j.torque_limit, j.torque_limit);
            (j.actuator, tau / j.gear)
        })
        .collect();
    let ctrl = data.ctrl_mut();
    for (a, c) in taus {
        ctrl[a] = c;
    }
}
