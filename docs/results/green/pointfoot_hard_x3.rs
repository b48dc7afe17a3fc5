//! Human-engineered reward of the point-foot biped (LimX P1 style scales), the paper's R_ref.
//! Reward-candidate form: every `pub fn` is one term with its scale inside; the trainer sums
//! the terms times dt. Terms read only the state catalog.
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

/// Track the commanded planar velocity.
pub fn tracking_lin_vel(s: &State) -> f32 {
    let ex = s.commands[0] - s.base_lin_vel[0];
    let ey = s.commands[1] - s.base_lin_vel[1];
    10.0 * (-(ex * ex + ey * ey) / TRACKING_SIGMA).exp()
}

/// Track the commanded yaw rate.
pub fn tracking_ang_vel(s: &State) -> f32 {
    let e = s.commands[2] - s.base_ang_vel[2];
    5.0 * (-(e * e) / TRACKING_SIGMA).exp()
}

/// Stay alive.
pub fn survival(_s: &State) -> f32 {
    100.0
}

/// Steps whose air time falls outside the good window are penalised at touch-down.
pub fn feet_air_time(s: &State) -> f32 {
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

/// Exactly one foot on the ground (a walking gait, not a hop or a shuffle).
pub fn no_fly(s: &State) -> f32 {
    let down = s.feet_contact.iter().filter(|c| **c).count();
    if down == 1 { 1.0 } else { 0.0 }
}

/// Both feet should swing for the same time.
pub fn unbalance_feet_air_time(s: &State) -> f32 {
    -300.0 * variance(&s.feet_last_air_time)
}

/// Both feet should lift to the same height.
pub fn unbalance_feet_height(s: &State) -> f32 {
    -60.0 * variance(&s.feet_last_swing_height)
}

/// Keep the feet apart.
pub fn feet_distance(s: &State) -> f32 {
    let (a, b) = (s.feet_pos[0], s.feet_pos[1]);
    let d = (a[0] - b[0]).hypot(a[1] - b[1]);
    -100.0 * (MIN_FEET_DISTANCE - d).clamp(0.0, 1.0)
}

/// No contact on the legs' links.
pub fn collision(s: &State) -> f32 {
    -50.0 * s.body_contact.iter().filter(|c| **c).count() as f32
}

/// Keep the base at its nominal height.
pub fn base_height(s: &State) -> f32 {
    let e = s.base_height - s.base_height_target;
    -10.0 * e * e
}

/// Keep the base level.
pub fn orientation(s: &State) -> f32 {
    let g = s.projected_gravity;
    -5.0 * (g[0] * g[0] + g[1] * g[1])
}

/// Hold the default pose when told to stand.
pub fn stand_still(s: &State) -> f32 {
    if moving(s) {
        return 0.0;
    }
    -1.0 * s.dof_pos.iter().zip(&s.default_dof_pos).map(|(q, q0)| (q - q0).abs()).sum::<f32>()
}

/// Stay clear of the torque limits.
pub fn torque_limits(s: &State) -> f32 {
    -0.1 * s.torques.iter().zip(&s.torque_limits).map(|(t, l)| (t.abs() - SOFT_TORQUE_LIMIT * l).max(0.0)).sum::<f32>()
}

/// Stay inside the joint limits: a joint held against its stop passes it under load, and SA
/// turns red beyond 0.05 rad. Charged only past the hard limit, so exploration inside the range
/// is free. Here at three times the hard-limit form's -100: the offline designer's answer to SA's
/// failed `dof_limits` check (the term scaled x3), applied without its random log-space steps.
pub fn dof_pos_limits(s: &State) -> f32 {
    let mut out = 0.0;
    for i in 0..s.num_dof() {
        let (lo, hi) = (s.dof_pos_limits_lower[i], s.dof_pos_limits_upper[i]);
        let q = s.dof_pos[i];
        out += (lo - q).max(0.0) + (q - hi).max(0.0);
    }
    -300.0 * out
}

/// Small torques.
pub fn torques(s: &State) -> f32 {
    -2.5e-5 * s.torques.iter().map(|t| t * t).sum::<f32>()
}

/// Smooth joints.
pub fn dof_acc(s: &State) -> f32 {
    -2.5e-7 * s.dof_acc.iter().map(|a| a * a).sum::<f32>()
}

/// Smooth actions.
pub fn action_rate(s: &State) -> f32 {
    -0.01 * s.actions.iter().zip(&s.last_actions).map(|(a, b)| (a - b) * (a - b)).sum::<f32>()
}

/// No vertical bouncing of the base.
pub fn lin_vel_z(s: &State) -> f32 {
    -0.5 * s.base_lin_vel[2] * s.base_lin_vel[2]
}

/// No rolling or pitching of the base.
pub fn ang_vel_xy(s: &State) -> f32 {
    -0.05 * (s.base_ang_vel[0] * s.base_ang_vel[0] + s.base_ang_vel[1] * s.base_ang_vel[1])
}

/// Soft landings.
pub fn feet_contact_forces(s: &State) -> f32 {
    let excess: f32 = s
        .feet_contact_forces
        .iter()
        .map(|f| ((f[0] * f[0] + f[1] * f[1] + f[2] * f[2]).sqrt() - MAX_CONTACT_FORCE).max(0.0))
        .sum();
    -0.01 * excess
}
