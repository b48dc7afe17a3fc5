//! Typed errors of the evaluation module; each names the file, field or name at fault.
use std::path::PathBuf;

/// Everything the evaluation can refuse.
#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    /// A task-file section of the evaluation is malformed.
    #[error(transparent)]
    Config(#[from] crate::config::ConfigError),
    /// The `[mapping]` table is wrong.
    #[error(transparent)]
    Mapping(#[from] crate::mapping::MappingError),
    /// A state-tracker log is unusable.
    #[error(transparent)]
    Log(#[from] crate::tracker::LogError),
    /// The robot or task could not be built.
    #[error(transparent)]
    Sim(#[from] anybipe_sim::SimError),
    /// The policy file could not be loaded or run.
    #[error(transparent)]
    Onnx(#[from] anybipe_policy::OnnxError),
    /// The policy does not fit the robot.
    #[error("{path}: {message}")]
    Policy {
        /// The policy file.
        path: PathBuf,
        /// What does not fit.
        message: String,
    },
    /// A log does not fit the robot or the mapping.
    #[error("{path}: {message}")]
    Mismatch {
        /// The log file.
        path: PathBuf,
        /// What does not fit.
        message: String,
    },
    /// A run file could not be read or written.
    #[error(transparent)]
    RunFile(#[from] anybipe_runfiles::RunFileError),
    /// A file could not be written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// What the OS said.
        source: std::io::Error,
    },
}
