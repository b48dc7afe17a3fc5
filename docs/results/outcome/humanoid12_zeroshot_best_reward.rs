//! Written by anybipe's offline designer (no LLM was used): a mutation of the best reward so far.
//! Scales moved in log space; added action_rate_l2 from the library.
use anybipe_state::State;
/// Temperature of the velocity-tracking exponentials (legged_gym `tracking_sigma`).
const TRACKING_SIGMA: f32 = 0.25;
/// Air time a step is rewarded beyond (s), legged_gym's `feet_air_time` offset.
const AIR_TIME_OFFSET: f32 = 0.5;
/// Share of each joint's range and torque limit inside which nothing is penalised.
const SOFT_LIMIT: f32 = 0.9;
/// A leg whose gait phase is below this share of the cycle should be in stance (unitree_rl_gym).
const STANCE_SHARE: f32 = 0.55;
fn moving(s: &State) -> bool {
    s.commands[0].hypot(s.commands[1]) > 0.1 || s.commands[2].abs() > 0.1
}
const SCALE_TRACKING_LIN_VEL: f32 = 1.2785544e0;
/// Track the commanded planar velocity.
fn tracking_lin_vel_unscaled(s: &State) -> f32 {
    let ex = s.commands[0] - s.base_lin_vel[0];
    let ey = s.commands[1] - s.base_lin_vel[1];
    1.0 * (-(ex * ex + ey * ey) / TRACKING_SIGMA).exp()
}
pub fn tracking_lin_vel(s: &State) -> f32 {
    SCALE_TRACKING_LIN_VEL * tracking_lin_vel_unscaled(s)
}
const SCALE_TRACKING_ANG_VEL: f32 = 1.2750045e0;
/// Track the commanded yaw rate.
fn tracking_ang_vel_unscaled(s: &State) -> f32 {
    let e = s.commands[2] - s.base_ang_vel[2];
    0.5 * (-(e * e) / TRACKING_SIGMA).exp()
}
pub fn tracking_ang_vel(s: &State) -> f32 {
    SCALE_TRACKING_ANG_VEL * tracking_ang_vel_unscaled(s)
}
const SCALE_LIN_VEL_Z: f32 = 7.553052e-1;
/// No vertical bouncing of the base.
fn lin_vel_z_unscaled(s: &State) -> f32 {
    -2.0 * s.base_lin_vel[2] * s.base_lin_vel[2]
}
pub fn lin_vel_z(s: &State) -> f32 {
    SCALE_LIN_VEL_Z * lin_vel_z_unscaled(s)
}
const SCALE_ANG_VEL_XY: f32 = 1.4571911e0;
/// No rolling or pitching of the base.
fn ang_vel_xy_unscaled(s: &State) -> f32 {
    -0.05
        * (s.base_ang_vel[0] * s.base_ang_vel[0] + s.base_ang_vel[1] * s.base_ang_vel[1])
}
pub fn ang_vel_xy(s: &State) -> f32 {
    SCALE_ANG_VEL_XY * ang_vel_xy_unscaled(s)
}
const SCALE_ORIENTATION: f32 = 1.2596289e0;
/// Keep the base level.
fn orientation_unscaled(s: &State) -> f32 {
    let g = s.projected_gravity;
    -1.0 * (g[0] * g[0] + g[1] * g[1])
}
pub fn orientation(s: &State) -> f32 {
    SCALE_ORIENTATION * orientation_unscaled(s)
}
const SCALE_BASE_HEIGHT: f32 = 7.1764386e-1;
/// Keep the base at the robot's nominal standing height.
fn base_height_unscaled(s: &State) -> f32 {
    let e = s.base_height - s.base_height_target;
    -10.0 * e * e
}
pub fn base_height(s: &State) -> f32 {
    SCALE_BASE_HEIGHT * base_height_unscaled(s)
}
const SCALE_TORQUES: f32 = 6.977406e-1;
/// Small torques.
fn torques_unscaled(s: &State) -> f32 {
    -1e-5 * s.torques.iter().map(|t| t * t).sum::<f32>()
}
pub fn torques(s: &State) -> f32 {
    SCALE_TORQUES * torques_unscaled(s)
}
const SCALE_DOF_ACC: f32 = 8.4236383e-1;
/// Smooth joints.
fn dof_acc_unscaled(s: &State) -> f32 {
    -2.5e-7 * s.dof_acc.iter().map(|a| a * a).sum::<f32>()
}
pub fn dof_acc(s: &State) -> f32 {
    SCALE_DOF_ACC * dof_acc_unscaled(s)
}
const SCALE_ACTION_RATE: f32 = 1.4261009e0;
/// Smooth actions.
fn action_rate_unscaled(s: &State) -> f32 {
    -0.01
        * s
            .actions
            .iter()
            .zip(&s.last_actions)
            .map(|(a, b)| (a - b) * (a - b))
            .sum::<f32>()
}
pub fn action_rate(s: &State) -> f32 {
    SCALE_ACTION_RATE * action_rate_unscaled(s)
}
const SCALE_FEET_AIR_TIME: f32 = 1.6092647e0;
/// Long steps, rewarded at touch-down while a motion is commanded.
fn feet_air_time_unscaled(s: &State) -> f32 {
    if !moving(s) {
        return 0.0;
    }
    let mut r = 0.0;
    for i in 0..s.num_feet() {
        if s.feet_first_contact[i] {
            r += s.feet_last_air_time[i] - AIR_TIME_OFFSET;
        }
    }
    1.0 * r
}
pub fn feet_air_time(s: &State) -> f32 {
    SCALE_FEET_AIR_TIME * feet_air_time_unscaled(s)
}
const SCALE_FEET_SLIP: f32 = 4.289171e-1;
/// A foot on the ground does not slide.
fn feet_slip_unscaled(s: &State) -> f32 {
    let mut r = 0.0;
    for i in 0..s.num_feet() {
        if s.feet_contact[i] {
            let v = s.feet_vel[i];
            r += v[0] * v[0] + v[1] * v[1];
        }
    }
    -0.25 * r
}
pub fn feet_slip(s: &State) -> f32 {
    SCALE_FEET_SLIP * feet_slip_unscaled(s)
}
const SCALE_STAND_STILL: f32 = 4.1308418e-1;
/// Hold the default pose when told to stand (flat feet can).
fn stand_still_unscaled(s: &State) -> f32 {
    if moving(s) {
        return 0.0;
    }
    -0.5
        * s
            .dof_pos
            .iter()
            .zip(&s.default_dof_pos)
            .map(|(q, q0)| (q - q0).abs())
            .sum::<f32>()
}
pub fn stand_still(s: &State) -> f32 {
    SCALE_STAND_STILL * stand_still_unscaled(s)
}
const SCALE_DOF_POS_LIMITS: f32 = 7.589589e-1;
/// Stay inside the joints' soft position limits.
fn dof_pos_limits_unscaled(s: &State) -> f32 {
    let mut r = 0.0;
    for i in 0..s.dof_pos.len() {
        let (lo, hi) = (s.dof_pos_limits_lower[i], s.dof_pos_limits_upper[i]);
        let (mid, half) = (0.5 * (lo + hi), 0.5 * (hi - lo) * SOFT_LIMIT);
        let q = s.dof_pos[i];
        r += (mid - half - q).max(0.0) + (q - mid - half).max(0.0);
    }
    -10.0 * r
}
pub fn dof_pos_limits(s: &State) -> f32 {
    SCALE_DOF_POS_LIMITS * dof_pos_limits_unscaled(s)
}
const SCALE_TORQUE_LIMITS: f32 = 5.0122076e-1;
/// Stay clear of the torque limits.
fn torque_limits_unscaled(s: &State) -> f32 {
    -0.1
        * s
            .torques
            .iter()
            .zip(&s.torque_limits)
            .map(|(t, l)| (t.abs() - SOFT_LIMIT * l).max(0.0))
            .sum::<f32>()
}
pub fn torque_limits(s: &State) -> f32 {
    SCALE_TORQUE_LIMITS * torque_limits_unscaled(s)
}
const SCALE_COLLISION: f32 = 1.1287191e0;
/// No contact on the legs' other links.
fn collision_unscaled(s: &State) -> f32 {
    -1.0 * s.body_contact.iter().filter(|c| **c).count() as f32
}
pub fn collision(s: &State) -> f32 {
    SCALE_COLLISION * collision_unscaled(s)
}
const SCALE_ALIVE: f32 = 1.2229694e0;
/// Stay alive.
fn alive_unscaled(_s: &State) -> f32 {
    0.15
}
pub fn alive(s: &State) -> f32 {
    SCALE_ALIVE * alive_unscaled(s)
}
const SCALE_CONTACT: f32 = 8.483255e-1;
/// Feet follow the task's gait clock, each half a cycle after the one before: in contact during
/// its stance phase, in the air otherwise. Nothing when the task has no gait clock.
fn contact_unscaled(s: &State) -> f32 {
    if s.gait_period <= 0.0 {
        return 0.0;
    }
    let mut r = 0.0;
    for i in 0..s.num_feet() {
        let phase = (s.gait_phase + 0.5 * i as f32).fract();
        if s.feet_contact[i] == (phase < STANCE_SHARE) {
            r += 1.0;
        }
    }
    0.18 * r
}
pub fn contact(s: &State) -> f32 {
    SCALE_CONTACT * contact_unscaled(s)
}
const SCALE_SINGLE_STANCE: f32 = 1.2345561e0;
/// Exactly one foot on the ground while commanded to move: a walking gait, not a hop or a
/// two-footed stand (with it Menagerie's H1 walks; without it, it stood, docs/results/humanoids.md).
fn single_stance_unscaled(s: &State) -> f32 {
    let moving = s.commands[0].abs() + s.commands[1].abs() + s.commands[2].abs() > 0.1;
    let down = s.feet_contact.iter().filter(|c| **c).count();
    if moving && down == 1 { 0.5 } else { 0.0 }
}
pub fn single_stance(s: &State) -> f32 {
    SCALE_SINGLE_STANCE * single_stance_unscaled(s)
}
const SCALE_ACTION_RATE_L2: f32 = 1e0;
/// Smooth actions.
fn action_rate_l2_unscaled(s: &State) -> f32 {
    -0.01
        * s
            .actions
            .iter()
            .zip(&s.last_actions)
            .map(|(a, b)| (a - b) * (a - b))
            .sum::<f32>()
}
pub fn action_rate_l2(s: &State) -> f32 {
    SCALE_ACTION_RATE_L2 * action_rate_l2_unscaled(s)
}
