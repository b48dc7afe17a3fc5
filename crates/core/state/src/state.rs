/// What a reward function sees of one environment after one policy step.
///
/// Every field is filled by the simulator before the reward terms run. Vectors indexed by joint
/// follow the robot file's policy order; vectors indexed by foot follow its `feet` list. Every
/// field documents meaning, then a line `unit: .. | frame: .. | shape: ..` that the variable
/// reference table is generated from.
#[derive(Debug, Clone, Default, PartialEq)]
#[repr(C)]
pub struct State {
    /// Policy step: the time between two calls of the reward (sim dt times decimation).
    /// unit: s | frame: - | shape: scalar
    pub dt: f32,
    /// Time since the episode started.
    /// unit: s | frame: - | shape: scalar
    pub episode_time: f32,
    /// Length after which an episode ends by time-out.
    /// unit: s | frame: - | shape: scalar
    pub max_episode_time: f32,
    /// Policy steps since the episode started.
    /// unit: steps | frame: - | shape: scalar
    pub episode_step: u32,
    /// Base position; z is the height above the world origin, not above the terrain.
    /// unit: m | frame: world | shape: [3]
    pub base_pos: [f32; 3],
    /// Base orientation quaternion, MuJoCo order (w, x, y, z).
    /// unit: - | frame: world | shape: [4]
    pub base_quat: [f32; 4],
    /// Base roll, pitch and yaw (ZYX Euler angles of base_quat).
    /// unit: rad | frame: world | shape: [3]
    pub base_euler: [f32; 3],
    /// Base linear velocity.
    /// unit: m/s | frame: base | shape: [3]
    pub base_lin_vel: [f32; 3],
    /// Base angular velocity.
    /// unit: rad/s | frame: base | shape: [3]
    pub base_ang_vel: [f32; 3],
    /// Base linear velocity one policy step earlier.
    /// unit: m/s | frame: base | shape: [3]
    pub last_base_lin_vel: [f32; 3],
    /// Unit gravity vector seen from the base: (0, 0, -1) when upright.
    /// unit: - | frame: base | shape: [3]
    pub projected_gravity: [f32; 3],
    /// Base height above the terrain directly below the base.
    /// unit: m | frame: world | shape: scalar
    pub base_height: f32,
    /// Nominal standing base height of the robot (the base-height target).
    /// unit: m | frame: world | shape: scalar
    pub base_height_target: f32,
    /// Joint positions in policy order.
    /// unit: rad | frame: joint | shape: [num_dof]
    pub dof_pos: Vec<f32>,
    /// Default (standing) joint positions, the centre of the action.
    /// unit: rad | frame: joint | shape: [num_dof]
    pub default_dof_pos: Vec<f32>,
    /// Joint velocities.
    /// unit: rad/s | frame: joint | shape: [num_dof]
    pub dof_vel: Vec<f32>,
    /// Joint velocities one policy step earlier.
    /// unit: rad/s | frame: joint | shape: [num_dof]
    pub last_dof_vel: Vec<f32>,
    /// Joint accelerations, (dof_vel - last_dof_vel) / dt.
    /// unit: rad/s^2 | frame: joint | shape: [num_dof]
    pub dof_acc: Vec<f32>,
    /// Joint torques applied during the last physics step (after clipping).
    /// unit: N m | frame: joint | shape: [num_dof]
    pub torques: Vec<f32>,
    /// Lower joint position limits.
    /// unit: rad | frame: joint | shape: [num_dof]
    pub dof_pos_limits_lower: Vec<f32>,
    /// Upper joint position limits.
    /// unit: rad | frame: joint | shape: [num_dof]
    pub dof_pos_limits_upper: Vec<f32>,
    /// Joint velocity limits (symmetric).
    /// unit: rad/s | frame: joint | shape: [num_dof]
    pub dof_vel_limits: Vec<f32>,
    /// Joint torque limits (symmetric).
    /// unit: N m | frame: joint | shape: [num_dof]
    pub torque_limits: Vec<f32>,
    /// Policy actions of this step (before scaling; target = default + action_scale * action).
    /// unit: - | frame: joint | shape: [num_dof]
    pub actions: Vec<f32>,
    /// Policy actions of the previous step.
    /// unit: - | frame: joint | shape: [num_dof]
    pub last_actions: Vec<f32>,
    /// Policy actions two steps back.
    /// unit: - | frame: joint | shape: [num_dof]
    pub last_last_actions: Vec<f32>,
    /// Commanded forward velocity, lateral velocity and yaw rate; the fourth entry is the heading target
    /// when the task uses heading commands (the yaw rate is then derived from it).
    /// unit: m/s, m/s, rad/s, rad | frame: base (velocities), world (heading) | shape: [4]
    pub commands: [f32; 4],
    /// Feet positions (body origins of the feet bodies).
    /// unit: m | frame: world | shape: [num_feet][3]
    pub feet_pos: Vec<[f32; 3]>,
    /// Feet linear velocities.
    /// unit: m/s | frame: world | shape: [num_feet][3]
    pub feet_vel: Vec<[f32; 3]>,
    /// Feet heights above the terrain directly below each foot.
    /// unit: m | frame: world | shape: [num_feet]
    pub feet_height: Vec<f32>,
    /// Whether each foot touches the ground (contact normal force above 1 N).
    /// unit: bool | frame: - | shape: [num_feet]
    pub feet_contact: Vec<bool>,
    /// Whether each foot touched down in this step after being in the air.
    /// unit: bool | frame: - | shape: [num_feet]
    pub feet_first_contact: Vec<bool>,
    /// Net contact force on each foot.
    /// unit: N | frame: world | shape: [num_feet][3]
    pub feet_contact_forces: Vec<[f32; 3]>,
    /// Time each foot has been in the air so far (0 while in contact).
    /// unit: s | frame: - | shape: [num_feet]
    pub feet_air_time: Vec<f32>,
    /// Duration of each foot's last completed swing (its air time when it last touched down).
    /// unit: s | frame: - | shape: [num_feet]
    pub feet_last_air_time: Vec<f32>,
    /// Peak height above the terrain of each foot's last completed swing.
    /// unit: m | frame: world | shape: [num_feet]
    pub feet_last_swing_height: Vec<f32>,
    /// Time each foot has been in contact so far (0 while in the air).
    /// unit: s | frame: - | shape: [num_feet]
    pub feet_contact_time: Vec<f32>,
    /// Whether each penalised (non-foot) body of the robot file touches anything.
    /// unit: bool | frame: - | shape: [num_penalised_bodies]
    pub body_contact: Vec<bool>,
    /// Norm of the net contact force on each penalised body.
    /// unit: N | frame: world | shape: [num_penalised_bodies]
    pub body_contact_forces: Vec<f32>,
    /// Gait clock phase in [0, 1) when the task enables the gait clock, else 0.
    /// unit: cycles | frame: - | shape: scalar
    pub gait_phase: f32,
    /// Gait clock period.
    /// unit: s | frame: - | shape: scalar
    pub gait_period: f32,
    /// Terrain difficulty level the env is on (0 on flat ground).
    /// unit: level | frame: - | shape: scalar
    pub terrain_level: f32,
    /// Total mass of the robot including randomised added mass.
    /// unit: kg | frame: - | shape: scalar
    pub total_mass: f32,
}

impl State {
    /// A state sized for `num_dof` joints, `num_feet` feet and `num_bodies` penalised bodies, all zero.
    pub fn sized(num_dof: usize, num_feet: usize, num_bodies: usize) -> Self {
        let dof = vec![0.0; num_dof];
        Self {
            base_quat: [1.0, 0.0, 0.0, 0.0],
            projected_gravity: [0.0, 0.0, -1.0],
            dof_pos: dof.clone(),
            default_dof_pos: dof.clone(),
            dof_vel: dof.clone(),
            last_dof_vel: dof.clone(),
            dof_acc: dof.clone(),
            torques: dof.clone(),
            dof_pos_limits_lower: dof.clone(),
            dof_pos_limits_upper: dof.clone(),
            dof_vel_limits: dof.clone(),
            torque_limits: dof.clone(),
            actions: dof.clone(),
            last_actions: dof.clone(),
            last_last_actions: dof,
            feet_pos: vec![[0.0; 3]; num_feet],
            feet_vel: vec![[0.0; 3]; num_feet],
            feet_height: vec![0.0; num_feet],
            feet_contact: vec![false; num_feet],
            feet_first_contact: vec![false; num_feet],
            feet_contact_forces: vec![[0.0; 3]; num_feet],
            feet_air_time: vec![0.0; num_feet],
            feet_last_air_time: vec![0.0; num_feet],
            feet_last_swing_height: vec![0.0; num_feet],
            feet_contact_time: vec![0.0; num_feet],
            body_contact: vec![false; num_bodies],
            body_contact_forces: vec![0.0; num_bodies],
            ..Self::default()
        }
    }

    /// Number of actuated joints.
    pub fn num_dof(&self) -> usize {
        self.dof_pos.len()
    }

    /// Number of feet.
    pub fn num_feet(&self) -> usize {
        self.feet_pos.len()
    }
}
