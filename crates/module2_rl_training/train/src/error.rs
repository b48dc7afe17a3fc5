//! Typed errors of the training module.
use std::path::PathBuf;

/// What can go wrong while training, checkpointing or loading a reference policy.
#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    #[error(transparent)]
    Sim(#[from] anybipe_sim::SimError),
    #[error("{path}: {message}")]
    Config { path: PathBuf, message: String },
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("checkpoint {path}: {message}")]
    Checkpoint { path: PathBuf, message: String },
    #[error("reference policy {spec}: {message}")]
    Reference { spec: String, message: String },
    #[error(transparent)]
    Onnx(#[from] anybipe_policy::OnnxError),
    #[error(transparent)]
    Tensorboard(#[from] anybipe_tensorboard::writer::TbError),
    #[error(transparent)]
    RunFile(#[from] anybipe_runfiles::RunFileError),
    #[error("training diverged at iteration {iteration}: {what}")]
    Diverged { iteration: usize, what: String },
    #[error("the reward failed at iteration {iteration}: {what}")]
    Reward { iteration: usize, what: String },
}

impl TrainError {
    pub(crate) fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Self::Io {
            path: path.into(),
            source,
        }
    }
}
