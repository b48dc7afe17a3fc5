//! Written by anybipe's offline designer (no LLM was used): a mutation of the best reward so far.
//! Scales moved in log space; SA's action_rate check failed: action_rate scaled up x3; dropped tracking_lin_vel; added torque_limits from the library.
use anybipe_state::State;
/// Temperature of the velocity-tracking exponentials (legged_gym `tracking_sigma`).
const TRACKING_SIGMA: f32 = 0.25;
/// Share of each joint's range inside which positions go unpenalised (`soft_dof_pos_limit`).
const SOFT_DOF_POS_LIMIT: f32 = 0.9;
/// Hip roll and hip yaw joints, penalised away from zero. Joint order of
/// `robots/humanoid12/robot.toml`: left hip pitch 0, hip roll 1, hip yaw 2, knee 3, ankle pitch 4,
/// ankle roll 5; right hip pitch 6, hip roll 7, hip yaw 8, ...
const HIP_ROLL_YAW: [usize; 4] = [1, 2, 7, 8];
/// Target height of a swinging foot's body origin (the ankle axes) above the terrain (m).
const SWING_HEIGHT_TARGET: f32 = 0.08;
/// A leg whose gait phase is below this share of the cycle should be in stance.
const STANCE_SHARE: f32 = 0.55;
/// Phase offset of the right leg from the left (cycles): an alternating gait.
const RIGHT_LEG_OFFSET: f32 = 0.5;
/// Gait phase of each leg, left then right (cycles, in [0, 1)).
fn leg_phases(s: &State) -> [f32; 2] {
    [s.gait_phase, (s.gait_phase + RIGHT_LEG_OFFSET).fract()]
}
fn sum_sq(v: &[f32]) -> f32 {
    v.iter().map(|x| x * x).sum()
}
const SCALE_TRACKING_ANG_VEL: f32 = 7.207351e-1;
/// Track the commanded yaw rate.
fn tracking_ang_vel_unscaled(s: &State) -> f32 {
    let e = s.commands[2] - s.base_ang_vel[2];
    0.5 * (-(e * e) / TRACKING_SIGMA).exp()
}
pub fn tracking_ang_vel(s: &State) -> f32 {
    SCALE_TRACKING_ANG_VEL * tracking_ang_vel_unscaled(s)
}
const SCALE_LIN_VEL_Z: f32 = 9.299707e-1;
/// No vertical bouncing of the base.
fn lin_vel_z_unscaled(s: &State) -> f32 {
    -2.0 * s.base_lin_vel[2] * s.base_lin_vel[2]
}
pub fn lin_vel_z(s: &State) -> f32 {
    SCALE_LIN_VEL_Z * lin_vel_z_unscaled(s)
}
const SCALE_ANG_VEL_XY: f32 = 4.1017267e-1;
/// No rolling or pitching of the base.
fn ang_vel_xy_unscaled(s: &State) -> f32 {
    -0.05
        * (s.base_ang_vel[0] * s.base_ang_vel[0] + s.base_ang_vel[1] * s.base_ang_vel[1])
}
pub fn ang_vel_xy(s: &State) -> f32 {
    SCALE_ANG_VEL_XY * ang_vel_xy_unscaled(s)
}
const SCALE_ORIENTATION: f32 = 7.466552e-1;
/// Keep the base level.
fn orientation_unscaled(s: &State) -> f32 {
    let g = s.projected_gravity;
    -1.0 * (g[0] * g[0] + g[1] * g[1])
}
pub fn orientation(s: &State) -> f32 {
    SCALE_ORIENTATION * orientation_unscaled(s)
}
const SCALE_BASE_HEIGHT: f32 = 4.213209e-1;
/// Keep the base at its nominal height.
fn base_height_unscaled(s: &State) -> f32 {
    let e = s.base_height - s.base_height_target;
    -10.0 * e * e
}
pub fn base_height(s: &State) -> f32 {
    SCALE_BASE_HEIGHT * base_height_unscaled(s)
}
const SCALE_DOF_ACC: f32 = 8.2085174e-1;
/// Smooth joints.
fn dof_acc_unscaled(s: &State) -> f32 {
    -2.5e-7 * sum_sq(&s.dof_acc)
}
pub fn dof_acc(s: &State) -> f32 {
    SCALE_DOF_ACC * dof_acc_unscaled(s)
}
const SCALE_DOF_VEL: f32 = 4.926617e0;
/// Slow joints.
fn dof_vel_unscaled(s: &State) -> f32 {
    -1e-3 * sum_sq(&s.dof_vel)
}
pub fn dof_vel(s: &State) -> f32 {
    SCALE_DOF_VEL * dof_vel_unscaled(s)
}
const SCALE_ACTION_RATE: f32 = 8.1e1;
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
const SCALE_DOF_POS_LIMITS: f32 = 1.6148372e0;
/// Stay inside the soft joint limits (the middle 90 % of each range).
fn dof_pos_limits_unscaled(s: &State) -> f32 {
    let mut out = 0.0;
    for i in 0..s.num_dof() {
        let (lo, hi) = (s.dof_pos_limits_lower[i], s.dof_pos_limits_upper[i]);
        let mid = 0.5 * (lo + hi);
        let half = 0.5 * (hi - lo) * SOFT_DOF_POS_LIMIT;
        let q = s.dof_pos[i];
        out += (mid - half - q).max(0.0) + (q - mid - half).max(0.0);
    }
    -5.0 * out
}
pub fn dof_pos_limits(s: &State) -> f32 {
    SCALE_DOF_POS_LIMITS * dof_pos_limits_unscaled(s)
}
const SCALE_ALIVE: f32 = 6.31588e-1;
/// Stay alive.
fn alive_unscaled(_s: &State) -> f32 {
    0.15
}
pub fn alive(s: &State) -> f32 {
    SCALE_ALIVE * alive_unscaled(s)
}
const SCALE_HIP_POS: f32 = 1.2845526e0;
/// Keep the hips from rolling and yawing (legs straight under the body).
fn hip_pos_unscaled(s: &State) -> f32 {
    -1.0 * HIP_ROLL_YAW.iter().map(|&i| s.dof_pos[i] * s.dof_pos[i]).sum::<f32>()
}
pub fn hip_pos(s: &State) -> f32 {
    SCALE_HIP_POS * hip_pos_unscaled(s)
}
const SCALE_CONTACT_NO_VEL: f32 = 1.5447385e0;
/// Feet on the ground do not slide.
fn contact_no_vel_unscaled(s: &State) -> f32 {
    let mut r = 0.0;
    for i in 0..s.num_feet() {
        if s.feet_contact[i] {
            r += sum_sq(&s.feet_vel[i]);
        }
    }
    -0.2 * r
}
pub fn contact_no_vel(s: &State) -> f32 {
    SCALE_CONTACT_NO_VEL * contact_no_vel_unscaled(s)
}
const SCALE_FEET_SWING_HEIGHT: f32 = 5.350094e-1;
/// Swinging feet lift to the target height.
fn feet_swing_height_unscaled(s: &State) -> f32 {
    let mut r = 0.0;
    for i in 0..s.num_feet() {
        if !s.feet_contact[i] {
            let e = s.feet_height[i] - SWING_HEIGHT_TARGET;
            r += e * e;
        }
    }
    -20.0 * r
}
pub fn feet_swing_height(s: &State) -> f32 {
    SCALE_FEET_SWING_HEIGHT * feet_swing_height_unscaled(s)
}
const SCALE_COLLISION: f32 = 1.5629455e0;
/// No contact on the legs' links.
fn collision_unscaled(s: &State) -> f32 {
    -1.0 * s.body_contact.iter().filter(|c| **c).count() as f32
}
pub fn collision(s: &State) -> f32 {
    SCALE_COLLISION * collision_unscaled(s)
}
const SCALE_SINGLE_STANCE: f32 = 4.7939688e-1;
/// Exactly one foot on the ground while commanded to move: a walking gait, not a hop. Without it
/// this robot learnt to hop forward on both feet (docs/results/humanoids.md).
fn single_stance_unscaled(s: &State) -> f32 {
    let moving = s.commands[0].abs() + s.commands[1].abs() + s.commands[2].abs() > 0.1;
    let down = s.feet_contact.iter().filter(|c| **c).count();
    if moving && down == 1 { 0.5 } else { 0.0 }
}
pub fn single_stance(s: &State) -> f32 {
    SCALE_SINGLE_STANCE * single_stance_unscaled(s)
}
const SCALE_TORQUE_LIMITS: f32 = 1e0;
/// Motor torques past 90 % of their limits (legged_gym's `torque_limits`).
fn torque_limits_unscaled(s: &State) -> f32 {
    let over: f32 = s
        .torques
        .iter()
        .zip(&s.torque_limits)
        .map(|(t, l)| (t.abs() - 0.9 * l).max(0.0))
        .sum();
    -0.1 * over
}
pub fn torque_limits(s: &State) -> f32 {
    SCALE_TORQUE_LIMITS * torque_limits_unscaled(s)
}
