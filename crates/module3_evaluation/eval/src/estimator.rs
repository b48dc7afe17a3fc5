//! What a deployment can compute from its sensors: forward kinematics from the joint encoders and
//! the IMU, and a leg-odometry estimate of the base velocity. The twin feeds the policy with it and
//! F re-derives the same quantities from a log, so both read the world the same way.
use anybipe_sim::RobotModel;
use anybipe_sim::math::{quat_rotate, quat_rotate_inverse};
use mujoco_rs::prelude::*;
use std::sync::Arc;

/// Standard gravity (m/s^2).
pub const GRAVITY: f64 = 9.81;

/// Feet closer than this (m) to the lowest foot count as on the ground when no contact sensor exists.
pub const CONTACT_BAND: f64 = 0.015;

/// Where a robot's pose goes in `qpos`: the free base (position, quaternion) and each actuated
/// joint in policy order. Everything that poses a kinematic copy of the robot writes through it.
#[derive(Debug, Clone)]
pub struct PoseSlots {
    base: usize,
    joints: Vec<usize>,
}

impl PoseSlots {
    /// The slots of a built robot model.
    pub fn of(robot: &RobotModel) -> Self {
        Self {
            base: robot.base_qpos_adr,
            joints: robot.joints.iter().map(|j| j.qpos_adr).collect(),
        }
    }

    /// Writes the base position `pos`, orientation `quat` (w, x, y, z) and joint angles `joints`
    /// (policy order) into `qpos`.
    pub fn write(&self, qpos: &mut [f64], pos: [f64; 3], quat: [f64; 4], joints: &[f64]) {
        let b = self.base;
        qpos[b..b + 3].copy_from_slice(&pos);
        qpos[b + 3..b + 7].copy_from_slice(&quat);
        for (adr, q) in self.joints.iter().zip(joints) {
            qpos[*adr] = *q;
        }
    }
}

/// Forward kinematics of the robot from encoder angles and the IMU orientation.
pub struct Kinematics {
    data: MjData<Arc<MjModel>>,
    slots: PoseSlots,
    feet: Vec<usize>,
    offsets: Vec<[f64; 3]>,
    /// Height of a foot's body above the ground when the robot stands in its default pose.
    pub foot_stand_height: f64,
}

impl Kinematics {
    /// Kinematics of a built robot model (joint vectors in policy order).
    pub fn new(robot: &RobotModel) -> Self {
        let mut k = Self {
            data: MjData::new(robot.model.clone()),
            slots: PoseSlots::of(robot),
            feet: robot.feet.clone(),
            offsets: vec![[0.0; 3]; robot.feet.len()],
            foot_stand_height: 0.0,
        };
        let defaults: Vec<f64> = robot.joints.iter().map(|j| j.default).collect();
        let lowest = k
            .feet_offsets([1.0, 0.0, 0.0, 0.0], &defaults)
            .iter()
            .map(|o| o[2])
            .fold(f64::INFINITY, f64::min);
        k.foot_stand_height = robot.robot.nominal_base_height + lowest;
        k
    }

    /// Feet positions relative to the base origin in a world-aligned frame (m).
    pub fn feet_offsets(&mut self, quat: [f64; 4], joint_pos: &[f64]) -> &[[f64; 3]] {
        self.slots
            .write(self.data.qpos_mut(), [0.0; 3], quat, joint_pos);
        self.data.kinematics();
        let xpos = self.data.xpos();
        for (o, &body) in self.offsets.iter_mut().zip(&self.feet) {
            *o = xpos[body];
        }
        &self.offsets
    }

    /// The kinematics of the last [`Kinematics::feet_offsets`]: every body with the base at the
    /// origin, world-aligned (a rigid shift by the base position away from the world's).
    pub fn data(&self) -> &MjData<Arc<MjModel>> {
        &self.data
    }
}

/// What the estimator gives at one control step.
#[derive(Debug, Clone, PartialEq)]
pub struct Estimated {
    /// Base linear velocity (m/s, base frame).
    pub base_lin_vel: [f64; 3],
    /// Base position (m, world frame): x, y integrated from the velocity, z the base height.
    pub base_pos: [f64; 3],
    /// Base height above the ground under the lowest foot (m).
    pub base_height: f64,
    /// Feet positions (m, world frame) and velocities (m/s, world frame).
    pub feet_pos: Vec<[f64; 3]>,
    pub feet_vel: Vec<[f64; 3]>,
    /// Height of each foot's body above the estimated ground (m).
    pub feet_height: Vec<f64>,
    /// Which feet are on the ground (from the sensors when given, else from the kinematics).
    pub contacts: Vec<bool>,
}

/// Leg odometry fused with the accelerometer: a stance foot does not move, so the base moves
/// opposite to the foot's motion relative to it. Where the IMU gives acceleration, the estimate is
/// predicted with it every step and pulled towards the odometry while a foot stands; without one
/// it is the low-pass filtered odometry, held while no foot is on the ground. A foot counts as
/// standing from its third step on the ground (touchdown impacts and slips spoil the first ones).
pub struct VelocityEstimator {
    alpha: f64,
    dt: f64,
    foot_stand_height: f64,
    prev: Option<Vec<[f64; 3]>>,
    stance_steps: Vec<u32>,
    v_world: [f64; 3],
    xy: [f64; 2],
    prev_feet: Option<Vec<[f64; 3]>>,
}

impl VelocityEstimator {
    /// An estimator at control period `dt` with filter weight `alpha` on the newest odometry.
    pub fn new(alpha: f64, dt: f64, foot_stand_height: f64) -> Self {
        Self {
            alpha,
            dt,
            foot_stand_height,
            prev: None,
            stance_steps: Vec::new(),
            v_world: [0.0; 3],
            xy: [0.0; 2],
            prev_feet: None,
        }
    }

    /// One control step: IMU orientation and acceleration (specific force, base frame) if it has
    /// one, feet offsets from [`Kinematics::feet_offsets`] and the contact sensors if any.
    pub fn update(
        &mut self,
        quat: [f64; 4],
        acc: Option<[f64; 3]>,
        offsets: &[[f64; 3]],
        sensed: Option<&[bool]>,
    ) -> Estimated {
        let lowest = offsets.iter().map(|o| o[2]).fold(f64::INFINITY, f64::min);
        let contacts: Vec<bool> = match sensed {
            Some(c) => c.to_vec(),
            None => offsets
                .iter()
                .map(|o| o[2] - lowest < CONTACT_BAND)
                .collect(),
        };
        self.stance_steps.resize(offsets.len(), 0);
        for (n, c) in self.stance_steps.iter_mut().zip(&contacts) {
            *n = if *c { n.saturating_add(1) } else { 0 };
        }
        if let Some(a) = acc {
            let aw = quat_rotate(quat, a);
            self.v_world[0] += aw[0] * self.dt;
            self.v_world[1] += aw[1] * self.dt;
            self.v_world[2] += (aw[2] - GRAVITY) * self.dt;
        }
        if let Some(prev) = &self.prev {
            let mut sum = [0.0; 3];
            let mut n = 0.0;
            for (i, off) in offsets.iter().enumerate() {
                if self.stance_steps[i] >= 3 {
                    for (s, (o, p)) in sum.iter_mut().zip(off.iter().zip(&prev[i])) {
                        *s -= (o - p) / self.dt;
                    }
                    n += 1.0;
                }
            }
            if n > 0.0 {
                for (v, s) in self.v_world.iter_mut().zip(sum) {
                    *v += self.alpha * (s / n - *v);
                }
            }
        }
        self.prev = Some(offsets.to_vec());
        self.xy[0] += self.v_world[0] * self.dt;
        self.xy[1] += self.v_world[1] * self.dt;
        let stance_low = offsets
            .iter()
            .zip(&contacts)
            .filter(|(_, c)| **c)
            .map(|(o, _)| o[2])
            .fold(f64::INFINITY, f64::min);
        let low = if stance_low.is_finite() {
            stance_low
        } else {
            lowest
        };
        let base_height = self.foot_stand_height - low;
        let base_pos = [self.xy[0], self.xy[1], base_height];
        let feet_pos: Vec<[f64; 3]> = offsets
            .iter()
            .map(|o| [base_pos[0] + o[0], base_pos[1] + o[1], base_pos[2] + o[2]])
            .collect();
        let feet_vel = match &self.prev_feet {
            Some(p) => feet_pos
                .iter()
                .zip(p)
                .map(|(a, b)| {
                    [
                        (a[0] - b[0]) / self.dt,
                        (a[1] - b[1]) / self.dt,
                        (a[2] - b[2]) / self.dt,
                    ]
                })
                .collect(),
            None => vec![[0.0; 3]; feet_pos.len()],
        };
        self.prev_feet = Some(feet_pos.clone());
        Estimated {
            base_lin_vel: quat_rotate_inverse(quat, self.v_world),
            base_pos,
            base_height,
            feet_height: feet_pos.iter().map(|p| p[2]).collect(),
            feet_pos,
            feet_vel,
            contacts,
        }
    }
}

/// Projected gravity (base frame) of an orientation.
pub fn projected_gravity(quat: [f64; 4]) -> [f64; 3] {
    quat_rotate_inverse(quat, [0.0, 0.0, -1.0])
}

/// Tilt of the base (rad): the angle between its z axis and the vertical.
pub fn tilt(quat: [f64; 4]) -> f64 {
    (-projected_gravity(quat)[2]).clamp(-1.0, 1.0).acos()
}
