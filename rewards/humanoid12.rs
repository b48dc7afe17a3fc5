//! Human-engineered reward of the 12-joint humanoid (ankle roll included), the paper's R_ref, in the
//! style of unitree_rl_gym's 12-DoF G1 walking reward (its `g1_config` scales; `collision` from its
//! `h1_config`). Reward-candidate form: every `pub fn` is one term with its scale inside; the
//! trainer sums the terms times dt. Terms read only the state catalog.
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

/// Keep the base at its nominal height.
pub fn base_height(s: &State) -> f32 {
    let e = s.base_height - s.base_height_target;
    -10.0 * e * e
}

/// Smooth joints.
pub fn dof_acc(s: &State) -> f32 {
    -2.5e-7 * sum_sq(&s.dof_acc)
}

/// Slow joints.
pub fn dof_vel(s: &State) -> f32 {
    -1e-3 * sum_sq(&s.dof_vel)
}

/// Smooth actions.
pub fn action_rate(s: &State) -> f32 {
    -0.01
        * s.actions
            .iter()
            .zip(&s.last_actions)
            .map(|(a, b)| (a - b) * (a - b))
            .sum::<f32>()
}

/// Stay inside the soft joint limits (the middle 90 % of each range).
pub fn dof_pos_limits(s: &State) -> f32 {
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

/// Stay alive.
pub fn alive(_s: &State) -> f32 {
    0.15
}

/// Keep the hips from rolling and yawing (legs straight under the body).
pub fn hip_pos(s: &State) -> f32 {
    -1.0 * HIP_ROLL_YAW
        .iter()
        .map(|&i| s.dof_pos[i] * s.dof_pos[i])
        .sum::<f32>()
}

/// Feet on the ground do not slide.
pub fn contact_no_vel(s: &State) -> f32 {
    let mut r = 0.0;
    for i in 0..s.num_feet() {
        if s.feet_contact[i] {
            r += sum_sq(&s.feet_vel[i]);
        }
    }
    -0.2 * r
}

/// Swinging feet lift to the target height.
pub fn feet_swing_height(s: &State) -> f32 {
    let mut r = 0.0;
    for i in 0..s.num_feet() {
        if !s.feet_contact[i] {
            let e = s.feet_height[i] - SWING_HEIGHT_TARGET;
            r += e * e;
        }
    }
    -20.0 * r
}

/// Feet follow the gait clock: in contact during a leg's stance phase, in the air otherwise.
pub fn contact(s: &State) -> f32 {
    let phases = leg_phases(s);
    let mut r = 0.0;
    for (i, phase) in phases.iter().enumerate().take(s.num_feet()) {
        let stance = *phase < STANCE_SHARE;
        if s.feet_contact[i] == stance {
            r += 1.0;
        }
    }
    0.18 * r
}

/// No contact on the legs' links.
pub fn collision(s: &State) -> f32 {
    -1.0 * s.body_contact.iter().filter(|c| **c).count() as f32
}

/// Exactly one foot on the ground while commanded to move: a walking gait, not a hop. Without it
/// this robot learnt to hop forward on both feet (docs/results/humanoids.md).
pub fn single_stance(s: &State) -> f32 {
    let moving = s.commands[0].abs() + s.commands[1].abs() + s.commands[2].abs() > 0.1;
    let down = s.feet_contact.iter().filter(|c| **c).count();
    if moving && down == 1 { 0.5 } else { 0.0 }
}
