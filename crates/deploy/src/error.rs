//! What stops a deployment before or outside the supervisor (a bad file, a robot that never
//! answered): the supervisor's own stops are faults in the log, not errors.
use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum DeployError {
    /// `[deploy]` of the task file is malformed.
    #[error("{path}: [deploy]: {message}")]
    Config { path: PathBuf, message: String },
    /// SA did not approve the policy (or nothing says it did); nothing was sent.
    #[error(
        "{policy}: not approved for a robot: {reason}. (`--unapproved` runs it anyway, for bench tests only)"
    )]
    NotApproved { policy: PathBuf, reason: String },
    /// The robot gave no state within the wait.
    #[error("no state from the robot within {waited_s:.1} s ({robot}); nothing was sent")]
    NoState { robot: String, waited_s: f64 },
    /// The robot backend failed.
    #[error("robot {robot}: {message}")]
    Robot { robot: String, message: String },
    #[error(transparent)]
    Eval(#[from] anybipe_eval::EvalError),
    #[error(transparent)]
    Log(#[from] anybipe_eval::LogError),
    #[error(transparent)]
    Policy(#[from] anybipe_policy::OnnxError),
    #[error(transparent)]
    Sim(#[from] anybipe_sim::SimError),
}
