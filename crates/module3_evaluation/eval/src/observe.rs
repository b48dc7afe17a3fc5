//! The policy's observation from what a robot measures (IMU, encoders, optional contact sensors
//! and accelerometer), the same code for the twin and for a robot (`anybipe deploy`): what SA
//! approved in the twin is what runs. The observation names of the training layout are resolved to
//! measurable inputs once; a name a robot cannot measure is refused.
use crate::error::EvalError;
use crate::estimator::{Estimated, Kinematics, VelocityEstimator, projected_gravity};
use anybipe_policy::OnnxPolicy;
use anybipe_sim::{RobotModel, TaskConfig};

/// Where one policy input comes from on a robot.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Input {
    LinVel(usize),
    AngVel(usize),
    Gravity(usize),
    Command(usize),
    DofPos(usize),
    DofVel(usize),
    Action(usize),
    GaitSin,
    GaitCos,
}

/// Resolves an observation name of the training layout to a measurable input.
fn input_of(name: &str, joints: &[String]) -> Option<Input> {
    let axis = |s: &str| ["x", "y", "z"].iter().position(|a| *a == s);
    let joint = |s: &str| joints.iter().position(|j| j == s);
    if let Some(a) = name.strip_prefix("base_lin_vel_") {
        return axis(a).map(Input::LinVel);
    }
    if let Some(a) = name.strip_prefix("base_ang_vel_") {
        return axis(a).map(Input::AngVel);
    }
    if let Some(a) = name.strip_prefix("projected_gravity_") {
        return axis(a).map(Input::Gravity);
    }
    match name {
        "command_lin_vel_x" => return Some(Input::Command(0)),
        "command_lin_vel_y" => return Some(Input::Command(1)),
        "command_ang_vel_yaw" => return Some(Input::Command(2)),
        "gait_sin" => return Some(Input::GaitSin),
        "gait_cos" => return Some(Input::GaitCos),
        _ => {}
    }
    if let Some(j) = name.strip_prefix("dof_pos_") {
        return joint(j).map(Input::DofPos);
    }
    if let Some(j) = name.strip_prefix("dof_vel_") {
        return joint(j).map(Input::DofVel);
    }
    name.strip_prefix("action_")
        .and_then(joint)
        .map(Input::Action)
}

/// The policy's inputs, checked against the robot: names from the file's `obs_names`, or the
/// task's layout when the file has none (then the sizes must agree).
fn policy_inputs(
    policy: &OnnxPolicy,
    layout: &[String],
    joints: &[String],
    num_dof: usize,
) -> Result<Vec<Input>, EvalError> {
    let err = |message: String| EvalError::Policy {
        path: policy.path().to_path_buf(),
        message,
    };
    if policy.output_size() != num_dof {
        return Err(err(format!(
            "the policy outputs {} actions, but the robot has {num_dof} actuated joints",
            policy.output_size()
        )));
    }
    let names = match policy.obs_names() {
        Some(n) => n,
        None if policy.input_size() == layout.len() => layout.to_vec(),
        None => {
            return Err(err(format!(
                "the policy reads {} inputs, but the task's observation has {} (and the file names none)",
                policy.input_size(),
                layout.len()
            )));
        }
    };
    names
        .iter()
        .map(|n| {
            input_of(n, joints).ok_or_else(|| {
                err(format!(
                    "the policy reads `{n}`, which a deployment cannot measure (a robot gives IMU, \
                     encoders, the velocity estimate, the command and the last action)"
                ))
            })
        })
        .collect()
}

/// One control step's measurements, in the policy's joint order.
#[derive(Debug, Clone, Copy)]
pub struct Measurement<'a> {
    /// IMU orientation (w, x, y, z) and angular velocity (rad/s, base frame).
    pub quat: [f64; 4],
    pub gyro: [f64; 3],
    /// Specific force (m/s^2, base frame), when the robot has an accelerometer the estimator uses.
    pub acc: Option<[f64; 3]>,
    /// Encoder positions (rad) and velocities (rad/s).
    pub joint_pos: &'a [f64],
    pub joint_vel: &'a [f64],
    /// Foot contact sensors, when the robot has them.
    pub foot_contacts: Option<&'a [bool]>,
}

/// Builds the policy's input vector step by step: it keeps the velocity estimator's state and the
/// last action between steps.
pub struct ObservationBuilder {
    inputs: Vec<Input>,
    defaults: Vec<f64>,
    scales: [f64; 4],
    clip_obs: f32,
    gait_period: f64,
    kin: Kinematics,
    est: VelocityEstimator,
    last_action: Vec<f32>,
}

impl ObservationBuilder {
    /// The builder for `policy` on `robot` at control period `control_dt`, the estimator's filter
    /// weight `estimator_alpha` (`[twin] estimator_alpha`).
    pub fn new(
        task: &TaskConfig,
        robot: &RobotModel,
        policy: &OnnxPolicy,
        control_dt: f64,
        estimator_alpha: f64,
    ) -> Result<Self, EvalError> {
        let joint_names: Vec<String> = robot.joints.iter().map(|j| j.name.clone()).collect();
        let n = joint_names.len();
        let layout = anybipe_sim::ObsLayout::new(task, robot);
        let inputs = policy_inputs(policy, &layout.policy, &joint_names, n)?;
        let kin = Kinematics::new(robot);
        let est = VelocityEstimator::new(estimator_alpha, control_dt, kin.foot_stand_height);
        let s = &task.observations.scales;
        Ok(Self {
            inputs,
            defaults: robot.joints.iter().map(|j| j.default).collect(),
            scales: [s.lin_vel, s.ang_vel, s.dof_pos, s.dof_vel],
            clip_obs: task.env.clip_observations as f32,
            gait_period: task.observations.gait_period,
            kin,
            est,
            last_action: vec![0.0; n],
        })
    }

    /// Length of the observation vector.
    pub fn len(&self) -> usize {
        self.inputs.len()
    }

    /// Whether the policy reads nothing at all.
    pub fn is_empty(&self) -> bool {
        self.inputs.is_empty()
    }

    /// Writes the observation of measurement `m` under command `cmd` at time `t` (s since the
    /// policy started: the gait clock's phase) into `obs`, and returns the velocity estimate.
    pub fn build(&mut self, m: &Measurement, cmd: [f64; 3], t: f64, obs: &mut [f32]) -> Estimated {
        let offsets = self.kin.feet_offsets(m.quat, m.joint_pos).to_vec();
        let e = self.est.update(m.quat, m.acc, &offsets, m.foot_contacts);
        let grav = projected_gravity(m.quat);
        let phase = if self.gait_period > 0.0 {
            (t / self.gait_period).fract() * std::f64::consts::TAU
        } else {
            0.0
        };
        let [lin, ang, dof_pos, dof_vel] = self.scales;
        for (o, inp) in obs.iter_mut().zip(&self.inputs) {
            let x = match *inp {
                Input::LinVel(a) => e.base_lin_vel[a] * lin,
                Input::AngVel(a) => m.gyro[a] * ang,
                Input::Gravity(a) => grav[a],
                Input::Command(a) => cmd[a] * if a == 2 { ang } else { lin },
                Input::DofPos(j) => (m.joint_pos[j] - self.defaults[j]) * dof_pos,
                Input::DofVel(j) => m.joint_vel[j] * dof_vel,
                Input::Action(j) => self.last_action[j] as f64,
                Input::GaitSin => phase.sin(),
                Input::GaitCos => phase.cos(),
            } as f32;
            *o = x.clamp(-self.clip_obs, self.clip_obs);
        }
        e
    }

    /// The action the policy chose this step (its next observation reads it).
    pub fn set_last_action(&mut self, action: &[f32]) {
        self.last_action.copy_from_slice(action);
    }
}
