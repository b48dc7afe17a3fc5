//! Simulation and robots: robot and task files, MuJoCo model building (MJCF or URDF), terrains, and
//! the parallel locomotion environment that Module 2 trains in and Module 3 evaluates in.
pub mod codec;
pub mod config;
pub mod contact;
pub mod env;
pub mod error;
pub mod math;
pub mod model;
pub mod terrain;

pub use config::{RobotConfig, TaskConfig};
pub use env::{EpisodeStats, LocomotionEnv, ObsLayout, StepOutput, Termination};
pub use error::{Result, SimError};
pub use model::RobotModel;
pub use terrain::Terrain;
