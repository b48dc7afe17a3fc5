//! The end of Module 3: the policy that passed SA runs on a robot. [`runtime::deploy`] runs the
//! exported ONNX policy at the task's policy rate with the twin's own observation code
//! (`anybipe_eval::observe`), behind the [`robot::Robot`] trait (the twin in-process, [`sim`]; a
//! real robot's protocol next to it), under the safety [`supervisor`]: wait for state, damping,
//! a bounded ramp to the default pose, the policy, and back to damping on any fault. Every
//! transition and fault is an event of the state-tracker log, which `anybipe eval --log` reads.
//! Before all of it, [`approval`] refuses a policy SA did not approve.
pub mod approval;
pub mod commands;
pub mod config;
pub mod error;
pub mod robot;
pub mod runtime;
pub mod sim;
pub mod supervisor;
pub mod unitree;

pub use approval::Approval;
pub use commands::Commands;
pub use config::{DeployConfig, GamepadConfig};
pub use error::DeployError;
pub use robot::{MotorCommand, Robot, RobotState};
pub use runtime::{DeployOptions, DeployReport, deploy};
pub use supervisor::{Fault, Mode, Press, Supervisor};
