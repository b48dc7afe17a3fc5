//! The one error type of export and inference: every variant names the file.
use std::path::PathBuf;

/// Errors of ONNX export and inference; every variant names the file.
#[derive(Debug, thiserror::Error)]
pub enum OnnxError {
    #[error("ONNX file {path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("cannot export the actor to {path}: {reason}")]
    InvalidActor { path: PathBuf, reason: String },
    #[error("ONNX file {path}: cannot read the model: {reason}")]
    Parse { path: PathBuf, reason: String },
    #[error("ONNX file {path}: expected exactly one graph {which}, found {found}: [{names}]")]
    Count {
        path: PathBuf,
        which: &'static str,
        found: usize,
        names: String,
    },
    #[error(
        "ONNX file {path}: {which} `{name}` must be a float tensor of shape [batch, n], found {found}"
    )]
    Signature {
        path: PathBuf,
        which: &'static str,
        name: String,
        found: String,
    },
    #[error("ONNX file {path}: tract cannot prepare the model: {reason}")]
    Prepare { path: PathBuf, reason: String },
    #[error(
        "ONNX policy {path}: obs holds {got} values, expected batch {batch} x input size {input_size} = {expected}"
    )]
    ObsLength {
        path: PathBuf,
        got: usize,
        batch: usize,
        input_size: usize,
        expected: usize,
    },
    #[error("ONNX policy {path}: inference failed: {reason}")]
    Run { path: PathBuf, reason: String },
}
