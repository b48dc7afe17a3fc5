//! Module 2: RL training. Hand-written MLPs over `gemm` ([`nn`]), PPO with rsl_rl's defaults and the
//! paper's teacher term ([`ppo`]), reference policies ([`reference`]), the run itself with
//! checkpoints, TensorBoard logs and ONNX export ([`trainer`]).
pub mod checkpoint;
pub mod config;
pub mod error;
pub mod nn;
pub mod normalizer;
pub mod ppo;
pub mod progress;
pub mod reference;
pub mod stop;
pub mod trainer;
pub mod walk;

pub use config::TrainConfig;
pub use error::TrainError;
pub use trainer::{EarlyStop, IterationLog, Summary, TrainOptions, Trainer};
