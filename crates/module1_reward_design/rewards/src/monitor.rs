//! Monitor ("ground truth") terms: the paper's Table 1 figures, measured on every policy alike and
//! never added to the optimised reward (the env sums them apart: `LocomotionEnv::set_monitor`).
use crate::FnTerms;
use anybipe_state::State;

/// Temperature of the tracking exponentials: exp(-err^2 / sigma^2) with sigma^2 = 0.25.
pub const TRACKING_SIGMA_SQ: f32 = 0.25;

/// Names of the monitor terms, in order. The `gt_` ("ground truth") prefix is reserved, so a
/// candidate may still call its own terms `survival` or `tracking_lin_vel` as legged_gym does.
pub const NAMES: [&str; 4] = [
    "gt_survival",
    "gt_tracking_lin_vel",
    "gt_tracking_ang_vel",
    "gt_success",
];

/// Index of the success term (the environment estimator E_train's per-step value).
pub const SUCCESS: usize = 3;

fn survival(_s: &State) -> f32 {
    1.0
}

fn tracking_lin(s: &State) -> f32 {
    let ex = s.base_lin_vel[0] - s.commands[0];
    let ey = s.base_lin_vel[1] - s.commands[1];
    (-(ex * ex + ey * ey) / TRACKING_SIGMA_SQ).exp()
}

fn tracking_ang(s: &State) -> f32 {
    let e = s.base_ang_vel[2] - s.commands[2];
    (-(e * e) / TRACKING_SIGMA_SQ).exp()
}

fn success(s: &State) -> f32 {
    survival(s) * tracking_lin(s) * tracking_ang(s)
}

/// The monitor terms. Summed times dt over an episode, `gt_survival` is the survival time (s) and
/// `gt_success` is E_train in seconds; divided by the episode length both have upper bound 1.
pub fn terms() -> FnTerms {
    FnTerms::new(&[
        (NAMES[0], survival),
        (NAMES[1], tracking_lin),
        (NAMES[2], tracking_ang),
        (NAMES[3], success),
    ])
}

/// Names a reward term must not take: the monitor's, and anything else under its `gt_` prefix.
pub fn is_reserved(name: &str) -> bool {
    name.starts_with("gt_")
}
