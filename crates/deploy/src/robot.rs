//! The seam between the runtime and a robot: state in, motor commands out, in the policy's joint
//! order (a backend maps joints to its motors by name).
use crate::error::DeployError;

/// What the robot measured, in the policy's joint order.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotState {
    /// A counter the robot advances with every new state (its tick or sequence number): the
    /// watchdog sees a robot that stopped publishing by this number standing still.
    pub sequence: u64,
    /// IMU orientation (w, x, y, z), angular velocity (rad/s) and specific force (m/s^2), base frame.
    pub quat: [f64; 4],
    pub gyro: [f64; 3],
    pub acc: Option<[f64; 3]>,
    /// Joint positions (rad), velocities (rad/s) and estimated torques (Nm).
    pub joint_pos: Vec<f64>,
    pub joint_vel: Vec<f64>,
    pub joint_torque: Vec<f64>,
    /// Foot contact sensors, where the robot has them.
    pub foot_contacts: Option<Vec<bool>>,
}

/// One control step's motor commands, per joint: the motor's own PD,
/// `tau = kp (q - q_measured) + kd (dq - dq_measured) + tau_ff`.
#[derive(Debug, Clone, PartialEq)]
pub struct MotorCommand {
    pub q: Vec<f64>,
    pub dq: Vec<f64>,
    pub kp: Vec<f64>,
    pub kd: Vec<f64>,
    pub tau: Vec<f64>,
}

impl MotorCommand {
    /// Damping mode: no stiffness, damping `kd` per joint, no torque, targets at `q`.
    pub fn damping(q: &[f64], kd: &[f64]) -> Self {
        let n = q.len();
        Self {
            q: q.to_vec(),
            dq: vec![0.0; n],
            kp: vec![0.0; n],
            kd: kd.to_vec(),
            tau: vec![0.0; n],
        }
    }

    /// Position targets `q` with gains `kp`, `kd` and no feed-forward torque.
    pub fn position(q: Vec<f64>, kp: &[f64], kd: &[f64]) -> Self {
        let n = q.len();
        Self {
            q,
            dq: vec![0.0; n],
            kp: kp.to_vec(),
            kd: kd.to_vec(),
            tau: vec![0.0; n],
        }
    }
}

/// A robot the runtime drives.
pub trait Robot {
    /// A name for logs and errors (`sim`, `unitree:lo`, ...).
    fn name(&self) -> String;
    /// The newest state, if any has arrived yet (never blocks).
    fn latest(&mut self) -> Result<Option<RobotState>, DeployError>;
    /// Sends one control step's commands.
    fn send(&mut self, cmd: &MotorCommand) -> Result<(), DeployError>;
    /// The policy takes over now (a simulated robot lets go of its harness; a real robot's
    /// operator has lowered the gantry before).
    fn policy_started(&mut self) {}
    /// Whether the states so far come from one robot: `Err` says why not (two writers of the
    /// state topic on one DDS domain, a tick that went back). Checked before the first command
    /// (a refusal) and at every step (damping at once).
    fn one_source(&self) -> Result<(), String> {
        Ok(())
    }
    /// How long to keep listening after the first state before anything is sent, so that a
    /// second source is found first (DDS discovery); zero for a robot that cannot have one.
    fn source_settle(&self) -> std::time::Duration {
        std::time::Duration::ZERO
    }
}
