//! Written by anybipe's offline designer (no LLM was used): a mutation of the best reward so far.
//! Scales moved in log space; dropped collision.
use anybipe_state::State;
/// Temperature of the velocity-tracking exponentials (legged_gym `tracking_sigma`).
const TRACKING_SIGMA: f32 = 0.25;
/// Air time of a good step lies in this window (s).
const AIR_TIME_MIN: f32 = 0.25;
const AIR_TIME_MAX: f32 = 0.65;
/// Feet closer than this (m) are penalised.
const MIN_FEET_DISTANCE: f32 = 0.1;
/// Share of the torque limit above which torques are penalised.
const SOFT_TORQUE_LIMIT: f32 = 0.8;
/// Contact force above which feet forces are penalised (N).
const MAX_CONTACT_FORCE: f32 = 100.0;
fn moving(s: &State) -> bool {
    s.commands[0].hypot(s.commands[1]) > 0.1 || s.commands[2].abs() > 0.1
}
fn variance(v: &[f32]) -> f32 {
    let n = v.len().max(1) as f32;
    let mean = v.iter().sum::<f32>() / n;
    v.iter().map(|x| (x - mean) * (x - mean)).sum::<f32>() / n
}
const SCALE_TRACKING_LIN_VEL: f32 = 1.9238077e-1;
/// Track the commanded planar velocity.
fn tracking_lin_vel_unscaled(s: &State) -> f32 {
    let ex = s.commands[0] - s.base_lin_vel[0];
    let ey = s.commands[1] - s.base_lin_vel[1];
    10.0 * (-(ex * ex + ey * ey) / TRACKING_SIGMA).exp()
}
pub fn tracking_lin_vel(s: &State) -> f32 {
    SCALE_TRACKING_LIN_VEL * tracking_lin_vel_unscaled(s)
}
const SCALE_TRACKING_ANG_VEL: f32 = 1.0471102e0;
/// Track the commanded yaw rate.
fn tracking_ang_vel_unscaled(s: &State) -> f32 {
    let e = s.commands[2] - s.base_ang_vel[2];
    5.0 * (-(e * e) / TRACKING_SIGMA).exp()
}
pub fn tracking_ang_vel(s: &State) -> f32 {
    SCALE_TRACKING_ANG_VEL * tracking_ang_vel_unscaled(s)
}
const SCALE_SURVIVAL: f32 = 1.2731086e-2;
/// Stay alive.
fn survival_unscaled(_s: &State) -> f32 {
    100.0
}
pub fn survival(s: &State) -> f32 {
    SCALE_SURVIVAL * survival_unscaled(s)
}
const SCALE_FEET_AIR_TIME: f32 = 8.823855e-1;
/// Steps whose air time falls outside the good window are penalised at touch-down.
fn feet_air_time_unscaled(s: &State) -> f32 {
    if !moving(s) {
        return 0.0;
    }
    let mut r = 0.0;
    for i in 0..s.num_feet() {
        if s.feet_first_contact[i] {
            let t = s.feet_last_air_time[i];
            r += (t - AIR_TIME_MIN).min(0.0) + (AIR_TIME_MAX - t).min(0.0);
        }
    }
    60.0 * r
}
pub fn feet_air_time(s: &State) -> f32 {
    SCALE_FEET_AIR_TIME * feet_air_time_unscaled(s)
}
const SCALE_NO_FLY: f32 = 1.5720634e0;
/// Exactly one foot on the ground (a walking gait, not a hop or a shuffle).
fn no_fly_unscaled(s: &State) -> f32 {
    let down = s.feet_contact.iter().filter(|c| **c).count();
    if down == 1 { 1.0 } else { 0.0 }
}
pub fn no_fly(s: &State) -> f32 {
    SCALE_NO_FLY * no_fly_unscaled(s)
}
const SCALE_UNBALANCE_FEET_AIR_TIME: f32 = 1.0203221e0;
/// Both feet should swing for the same time.
fn unbalance_feet_air_time_unscaled(s: &State) -> f32 {
    -300.0 * variance(&s.feet_last_air_time)
}
pub fn unbalance_feet_air_time(s: &State) -> f32 {
    SCALE_UNBALANCE_FEET_AIR_TIME * unbalance_feet_air_time_unscaled(s)
}
const SCALE_UNBALANCE_FEET_HEIGHT: f32 = 1.5644277e0;
/// Both feet should lift to the same height.
fn unbalance_feet_height_unscaled(s: &State) -> f32 {
    -60.0 * variance(&s.feet_last_swing_height)
}
pub fn unbalance_feet_height(s: &State) -> f32 {
    SCALE_UNBALANCE_FEET_HEIGHT * unbalance_feet_height_unscaled(s)
}
const SCALE_FEET_DISTANCE: f32 = 7.6975327e0;
/// Keep the feet apart.
fn feet_distance_unscaled(s: &State) -> f32 {
    let (a, b) = (s.feet_pos[0], s.feet_pos[1]);
    let d = (a[0] - b[0]).hypot(a[1] - b[1]);
    -100.0 * (MIN_FEET_DISTANCE - d).clamp(0.0, 1.0)
}
pub fn feet_distance(s: &State) -> f32 {
    SCALE_FEET_DISTANCE * feet_distance_unscaled(s)
}
const SCALE_BASE_HEIGHT: f32 = 1.6611145e0;
/// Keep the base at its nominal height.
fn base_height_unscaled(s: &State) -> f32 {
    let e = s.base_height - s.base_height_target;
    -10.0 * e * e
}
pub fn base_height(s: &State) -> f32 {
    SCALE_BASE_HEIGHT * base_height_unscaled(s)
}
const SCALE_ORIENTATION: f32 = 7.960873e-1;
/// Keep the base level.
fn orientation_unscaled(s: &State) -> f32 {
    let g = s.projected_gravity;
    -5.0 * (g[0] * g[0] + g[1] * g[1])
}
pub fn orientation(s: &State) -> f32 {
    SCALE_ORIENTATION * orientation_unscaled(s)
}
const SCALE_STAND_STILL: f32 = 6.579373e-1;
/// Hold the default pose when told to stand.
fn stand_still_unscaled(s: &State) -> f32 {
    if moving(s) {
        return 0.0;
    }
    -1.0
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
const SCALE_TORQUE_LIMITS: f32 = 4.812272e0;
/// Stay clear of the torque limits.
fn torque_limits_unscaled(s: &State) -> f32 {
    -0.1
        * s
            .torques
            .iter()
            .zip(&s.torque_limits)
            .map(|(t, l)| (t.abs() - SOFT_TORQUE_LIMIT * l).max(0.0))
            .sum::<f32>()
}
pub fn torque_limits(s: &State) -> f32 {
    SCALE_TORQUE_LIMITS * torque_limits_unscaled(s)
}
const SCALE_TORQUES: f32 = 7.229988e-1;
/// Small torques.
fn torques_unscaled(s: &State) -> f32 {
    -2.5e-5 * s.torques.iter().map(|t| t * t).sum::<f32>()
}
pub fn torques(s: &State) -> f32 {
    SCALE_TORQUES * torques_unscaled(s)
}
const SCALE_DOF_ACC: f32 = 8.70041e0;
/// Smooth joints.
fn dof_acc_unscaled(s: &State) -> f32 {
    -2.5e-7 * s.dof_acc.iter().map(|a| a * a).sum::<f32>()
}
pub fn dof_acc(s: &State) -> f32 {
    SCALE_DOF_ACC * dof_acc_unscaled(s)
}
const SCALE_ACTION_RATE: f32 = 5.575332e-1;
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
const SCALE_LIN_VEL_Z: f32 = 1.0786588e0;
/// No vertical bouncing of the base.
fn lin_vel_z_unscaled(s: &State) -> f32 {
    -0.5 * s.base_lin_vel[2] * s.base_lin_vel[2]
}
pub fn lin_vel_z(s: &State) -> f32 {
    SCALE_LIN_VEL_Z * lin_vel_z_unscaled(s)
}
const SCALE_ANG_VEL_XY: f32 = 4.7613123e-1;
/// No rolling or pitching of the base.
fn ang_vel_xy_unscaled(s: &State) -> f32 {
    -0.05
        * (s.base_ang_vel[0] * s.base_ang_vel[0] + s.base_ang_vel[1] * s.base_ang_vel[1])
}
pub fn ang_vel_xy(s: &State) -> f32 {
    SCALE_ANG_VEL_XY * ang_vel_xy_unscaled(s)
}
const SCALE_FEET_CONTACT_FORCES: f32 = 7.499758e-1;
/// Soft landings.
fn feet_contact_forces_unscaled(s: &State) -> f32 {
    let excess: f32 = s
        .feet_contact_forces
        .iter()
        .map(|f| {
            ((f[0] * f[0] + f[1] * f[1] + f[2] * f[2]).sqrt() - MAX_CONTACT_FORCE)
                .max(0.0)
        })
        .sum();
    -0.01 * excess
}
pub fn feet_contact_forces(s: &State) -> f32 {
    SCALE_FEET_CONTACT_FORCES * feet_contact_forces_unscaled(s)
}
const SCALE_DOF_POS_LIMITS: f32 = 1.3235435e0;
/// Joints inside their soft limits (legged_gym's: 90 % of each range, around its middle).
fn dof_pos_limits_unscaled(s: &State) -> f32 {
    let mut out = 0.0;
    for i in 0..s.dof_pos.len() {
        let lo = s.dof_pos_limits_lower[i];
        let hi = s.dof_pos_limits_upper[i];
        let mid = 0.5 * (lo + hi);
        let half = 0.45 * (hi - lo);
        out
            += (mid - half - s.dof_pos[i]).max(0.0)
                + (s.dof_pos[i] - mid - half).max(0.0);
    }
    -10.0 * out
}
pub fn dof_pos_limits(s: &State) -> f32 {
    SCALE_DOF_POS_LIMITS * dof_pos_limits_unscaled(s)
}
const SCALE_TORQUES_L2: f32 = 8.836937e-1;
/// Small torques.
fn torques_l2_unscaled(s: &State) -> f32 {
    -1e-5 * s.torques.iter().map(|v| v * v).sum::<f32>()
}
pub fn torques_l2(s: &State) -> f32 {
    SCALE_TORQUES_L2 * torques_l2_unscaled(s)
}
