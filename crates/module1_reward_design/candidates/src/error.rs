//! Errors of the candidate path that are the operator's problem (a missing compiler, an unwritable
//! folder, a library that does not match); a candidate's own faults are feedback, not errors.
use std::path::{Path, PathBuf};

/// An error that stops the candidate path itself.
#[derive(Debug, thiserror::Error)]
pub enum CandidateError {
    /// A file or folder could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The path at fault.
        path: PathBuf,
        /// What the OS said.
        source: std::io::Error,
    },
    /// The compiler is missing or is not the one that built anybipe.
    #[error("{0}")]
    Toolchain(String),
    /// A compiled library does not fit this binary (ABI, layout, symbols).
    #[error("{path}: {message}")]
    Load {
        /// The library.
        path: PathBuf,
        /// What does not fit.
        message: String,
    },
    /// The sandbox could not be entered; nothing untrusted was loaded.
    #[error("sandbox: {0}")]
    Sandbox(String),
    /// A worker job file is malformed.
    #[error("{path}: {message}")]
    Job {
        /// The job file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// The environment for the smoke check could not be built (boxed: it is large).
    #[error(transparent)]
    Sim(Box<anybipe_sim::SimError>),
}

impl From<anybipe_sim::SimError> for CandidateError {
    fn from(e: anybipe_sim::SimError) -> Self {
        Self::Sim(Box::new(e))
    }
}

impl CandidateError {
    /// An I/O error on `path`.
    pub fn io(path: &Path, source: std::io::Error) -> Self {
        Self::Io {
            path: path.to_path_buf(),
            source,
        }
    }
}
