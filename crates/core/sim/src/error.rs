//! Typed errors of the simulation crate. Each names the file and the key or name at fault.
use std::path::PathBuf;

/// Everything that can go wrong while loading robots and tasks or building the environment.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// A file could not be read.
    #[error("cannot read {path}: {source}")]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
    /// A TOML file is malformed, has an unknown key or a value of the wrong type.
    #[error("{path}: {message}")]
    Toml { path: PathBuf, message: String },
    /// A value is present but invalid.
    #[error("{path}: `{key}`: {message}")]
    Invalid {
        path: PathBuf,
        key: String,
        message: String,
    },
    /// A per-joint list has the wrong length.
    #[error(
        "{path}: `{key}` has {got} values, expected {expected} (one per joint in `joints`) or a single number"
    )]
    WrongLength {
        path: PathBuf,
        key: String,
        got: usize,
        expected: usize,
    },
    /// The robot model (MJCF or URDF) could not be loaded or compiled by MuJoCo.
    #[error("{path}: MuJoCo could not load the model: {message}")]
    Model { path: PathBuf, message: String },
    /// A joint, body or other element named in a robot file does not exist in the model.
    #[error("{path}: `{key}` names {kind} `{name}`, which the model {model} does not have{hint}")]
    UnknownName {
        path: PathBuf,
        key: String,
        kind: &'static str,
        name: String,
        model: PathBuf,
        hint: String,
    },
}

impl SimError {
    /// Builds an [`SimError::Invalid`].
    pub fn invalid(
        path: impl Into<PathBuf>,
        key: impl Into<String>,
        message: impl Into<String>,
    ) -> Self {
        Self::Invalid {
            path: path.into(),
            key: key.into(),
            message: message.into(),
        }
    }
}

/// Result alias of this crate.
pub type Result<T, E = SimError> = std::result::Result<T, E>;
