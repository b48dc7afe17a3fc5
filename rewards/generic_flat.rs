//! Generic reference reward for any flat-footed biped (`anybipe init` robots without a reward of
//! their own), legged_gym's walking terms with its scales, plus the two terms of unitree_rl_gym's
//! humanoid reward that need no joint indices: an alive bonus and feet that follow the task's gait
//! clock. With clipped rewards (init's humanoid recipe) the alive bonus is what makes standing
//! worth more than falling: without the two, Menagerie's H1 fell within 2 s in the twin for 1850
//! iterations; with them it stands the twin's 40 s from iteration 500 (docs/results/humanoids.md). Reward-candidate form: every `pub fn`
//! is one term with its scale inside; the trainer sums the terms times dt. Terms read only the
//! state catalog, so it fits any joint count; the base-height target is the robot file's
//! `nominal_base_height`.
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

/// Track the commanded planar velocity.
pub fn tracking_lin_vel(s: &State) -> f32 {
    let ex = s.commands[0] - s.base_lin_vel[0];
    let ey = s.commands[1] - s.base_lin_vel[1];
    1.0 * (-(ex * ex + ey * ey) / TRACKING_SIGMA).exp()
}

/// Track the commanded yaw rate.
pub fn tracking_ang_vel(s: &State) -> f32 {
    let e = s.commands[2] - s.base_ang_vel[2];
    0.5 * (-(e * e) / TRACKING_SIGMA).exp()
}

/// No vertical bouncing of the base.
pub fn lin_vel_z(s: &State) -> f32 {
    -2.0 * s.base_lin_vel[2] * s.base_lin_vel[2]
}

/// No rolling or pitching of the base.
pub fn ang_vel_xy(s: &State) -> f32 {
    -0.05 * (s.base_ang_vel[0] * s.base_ang_vel[0] + s.base_ang_vel[1] * s.base_ang_vel[1])
}

/// Keep the base level.
pub fn orientation(s: &State) -> f32 {
    let g = s.projected_gravity;
    -1.0 * (g[0] * g[0] + g[1] * g[1])
}

/// Keep the base at the robot's nominal standing height.
pub fn base_height(s: &State) -> f32 {
    let e = s.base_height - s.base_height_target;
    -10.0 * e * e
}

/// Small torques.
pub fn torques(s: &State) -> f32 {
    -1e-5 * s.torques.iter().map(|t| t * t).sum::<f32>()
}

/// Smooth joints.
pub fn dof_acc(s: &State) -> f32 {
    -2.5e-7 * s.dof_acc.iter().map(|a| a * a).sum::<f32>()
}

/// Smooth actions.
pub fn action_rate(s: &State) -> f32 {
    -0.01 * s.actions.iter().zip(&s.last_actions).map(|(a, b)| (a - b) * (a - b)).sum::<f32>()
}

/// Long steps, rewarded at touch-down while a motion is commanded.
pub fn feet_air_time(s: &State) -> f32 {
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

/// A foot on the ground does not slide.
pub fn feet_slip(s: &State) -> f32 {
    let mut r = 0.0;
    for i in 0..s.num_feet() {
        if s.feet_contact[i] {
            let v = s.feet_vel[i];
            r += v[0] * v[0] + v[1] * v[1];
        }
    }
    -0.25 * r
}

/// Hold the default pose when told to stand (flat feet can).
pub fn stand_still(s: &State) -> f32 {
    if moving(s) {
        return 0.0;
    }
    -0.5 * s.dof_pos.iter().zip(&s.default_dof_pos).map(|(q, q0)| (q - q0).abs()).sum::<f32>()
}

/// Stay inside the joints' soft position limits.
pub fn dof_pos_limits(s: &State) -> f32 {
    let mut r = 0.0;
    for i in 0..s.dof_pos.len() {
        let (lo, hi) = (s.dof_pos_limits_lower[i], s.dof_pos_limits_upper[i]);
        let (mid, half) = (0.5 * (lo + hi), 0.5 * (hi - lo) * SOFT_LIMIT);
        let q = s.dof_pos[i];
        r += (mid - half - q).max(0.0) + (q - mid - half).max(0.0);
    }
    -10.0 * r
}

/// Stay clear of the torque limits.
pub fn torque_limits(s: &State) -> f32 {
    -0.1 * s.torques.iter().zip(&s.torque_limits).map(|(t, l)| (t.abs() - SOFT_LIMIT * l).max(0.0)).sum::<f32>()
}

/// No contact on the legs' other links.
pub fn collision(s: &State) -> f32 {
    -1.0 * s.body_contact.iter().filter(|c| **c).count() as f32
}

/// Stay alive.
pub fn alive(_s: &State) -> f32 {
    0.15
}

/// Feet follow the task's gait clock, each half a cycle after the one before: in contact during
/// its stance phase, in the air otherwise. Nothing when the task has no gait clock.
pub fn contact(s: &State) -> f32 {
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

/// Exactly one foot on the ground while commanded to move: a walking gait, not a hop or a
/// two-footed stand (with it Menagerie's H1 walks; without it, it stood, docs/results/humanoids.md).
pub fn single_stance(s: &State) -> f32 {
    let moving = s.commands[0].abs() + s.commands[1].abs() + s.commands[2].abs() > 0.1;
    let down = s.feet_contact.iter().filter(|c| **c).count();
    if moving && down == 1 { 0.5 } else { 0.0 }
}
