//! `--robot sim`: the twin's world in-process as a robot, through the same runtime code as a
//! real one (a dry run before touching hardware). Each command is applied by motor-driver PD at
//! the twin's physics rate for one control period, torques clamped to the robot file's limits;
//! the state is what the sensors would read.
use crate::error::DeployError;
use crate::robot::{MotorCommand, Robot, RobotState};
use anybipe_eval::TwinConfig;
use anybipe_sim::{RobotConfig, RobotModel, TaskConfig};
use mujoco_rs::prelude::*;
use std::sync::Arc;

/// How the simulated robot starts.
#[derive(Debug, Clone, PartialEq, Default)]
pub enum StartPose {
    /// Standing in the default pose.
    #[default]
    Default,
    /// Joints at these positions (policy order), e.g. far from the default pose.
    Joints(Vec<f64>),
}

impl StartPose {
    /// Every joint `offset` (rad) from its default pose, towards the middle of its range.
    pub fn offset(robot: &RobotModel, offset: f64) -> Self {
        StartPose::Joints(
            robot
                .joints
                .iter()
                .map(|j| {
                    let mid = 0.5 * (j.range[0] + j.range[1]);
                    j.default + offset.copysign(mid - j.default)
                })
                .collect(),
        )
    }
}

/// The twin's world as a robot.
pub struct SimRobot {
    robot: RobotModel,
    data: MjData<Arc<MjModel>>,
    substeps: usize,
    sequence: u64,
    /// Stop publishing after this many states (the watchdog's test: a robot that went silent).
    silent_after: Option<u64>,
    last: Option<RobotState>,
    /// The harness: until the policy takes over, the base is held where it was spawned (a biped
    /// in damping would fall, as on a real robot off its gantry).
    held: Option<Vec<f64>>,
}

impl SimRobot {
    /// The robot of `task` standing on flat ground in the twin's world of `twin`.
    pub fn new(
        task: &TaskConfig,
        robot_cfg: &RobotConfig,
        twin: &TwinConfig,
        start: &StartPose,
    ) -> Result<Self, DeployError> {
        let (robot, model, spawn) = anybipe_eval::twin::world(task, robot_cfg, twin, "flat")?;
        let substeps = ((task.policy_dt() / twin.sim_dt).round() as usize).max(1);
        let mut data = MjData::new(model);
        let joints: Vec<f64> = robot
            .joints
            .iter()
            .enumerate()
            .map(|(i, j)| match start {
                StartPose::Default => j.default,
                StartPose::Joints(q) => q.get(i).copied().unwrap_or(j.default),
            })
            .collect();
        anybipe_eval::twin::place(&mut data, &robot, task, spawn, &joints);
        let b = robot.base_qpos_adr;
        let held = Some(data.qpos()[b..b + 7].to_vec());
        Ok(Self {
            held,
            robot,
            data,
            substeps,
            sequence: 0,
            silent_after: None,
            last: None,
        })
    }

    /// From now on, stop publishing after `states` more states (the robot's state stays old).
    pub fn go_silent_after(&mut self, states: u64) {
        self.silent_after = Some(self.sequence + states);
    }

    /// The robot's model (joint names, limits, gains).
    pub fn model(&self) -> &RobotModel {
        &self.robot
    }

    /// True base height above the world origin (m): for tests, never for the runtime.
    pub fn base_height(&self) -> f64 {
        self.data.qpos()[self.robot.base_qpos_adr + 2]
    }

    fn measure(&mut self) -> RobotState {
        self.sequence += 1;
        let (qpos, qvel) = (self.data.qpos(), self.data.qvel());
        let (b, v) = (self.robot.base_qpos_adr, self.robot.base_dof_adr);
        let joints = &self.robot.joints;
        RobotState {
            sequence: self.sequence,
            quat: [qpos[b + 3], qpos[b + 4], qpos[b + 5], qpos[b + 6]],
            gyro: [qvel[v + 3], qvel[v + 4], qvel[v + 5]],
            acc: None,
            joint_pos: joints.iter().map(|j| qpos[j.qpos_adr]).collect(),
            joint_vel: joints.iter().map(|j| qvel[j.dof_adr]).collect(),
            joint_torque: joints
                .iter()
                .map(|j| self.data.ctrl()[j.actuator] * j.gear)
                .collect(),
            foot_contacts: None,
        }
    }
}

impl Robot for SimRobot {
    fn name(&self) -> String {
        format!("sim ({})", self.robot.robot.name)
    }

    fn latest(&mut self) -> Result<Option<RobotState>, DeployError> {
        let silent = self.silent_after.is_some_and(|s| self.sequence >= s);
        if self.last.is_none() || !silent {
            self.last = Some(self.measure());
        }
        Ok(self.last.clone())
    }

    fn send(&mut self, cmd: &MotorCommand) -> Result<(), DeployError> {
        let n = self.robot.joints.len();
        if [&cmd.q, &cmd.dq, &cmd.kp, &cmd.kd, &cmd.tau]
            .iter()
            .any(|v| v.len() != n)
        {
            return Err(DeployError::Robot {
                robot: self.name(),
                message: format!("a command for {n} joints must give {n} values of each field"),
            });
        }
        for _ in 0..self.substeps {
            let torques: Vec<f64> = {
                let (qpos, qvel) = (self.data.qpos(), self.data.qvel());
                self.robot
                    .joints
                    .iter()
                    .enumerate()
                    .map(|(i, j)| {
                        let tau = cmd.kp[i] * (cmd.q[i] - qpos[j.qpos_adr])
                            + cmd.kd[i] * (cmd.dq[i] - qvel[j.dof_adr])
                            + cmd.tau[i];
                        tau.clamp(-j.torque_limit, j.torque_limit)
                    })
                    .collect()
            };
            let ctrl = self.data.ctrl_mut();
            for (j, tau) in self.robot.joints.iter().zip(&torques) {
                ctrl[j.actuator] = tau / j.gear;
            }
            self.data.step();
            if let Some(pose) = &self.held {
                let (b, v) = (self.robot.base_qpos_adr, self.robot.base_dof_adr);
                self.data.qpos_mut()[b..b + 7].copy_from_slice(pose);
                self.data.qvel_mut()[v..v + 6].fill(0.0);
            }
        }
        if self.held.is_some() {
            self.data.forward();
        }
        Ok(())
    }

    fn policy_started(&mut self) {
        self.held = None;
    }
}
