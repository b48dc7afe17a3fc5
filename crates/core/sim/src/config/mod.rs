//! Robot and task files (TOML). Every struct rejects unknown keys; every default is legged_gym's.
mod robot;
mod task;

pub use robot::{FootShape, PerJoint, RobotConfig};
pub use task::*;

use crate::error::{Result, SimError};
use std::path::Path;

/// Reads `path` and parses it as `T`, turning serde's message into one that names the file.
pub(crate) fn read_toml<T: serde::de::DeserializeOwned>(path: &Path) -> Result<T> {
    let text = std::fs::read_to_string(path).map_err(|source| SimError::Read {
        path: path.to_path_buf(),
        source,
    })?;
    parse_toml(path, &text)
}

/// Parses TOML text that came from `path` (used for messages only).
pub(crate) fn parse_toml<T: serde::de::DeserializeOwned>(path: &Path, text: &str) -> Result<T> {
    toml::from_str(text).map_err(|e| SimError::Toml {
        path: path.to_path_buf(),
        message: e.to_string().trim_end().to_string(),
    })
}

/// Parses a raw section of a task file (kept as a table by [`TaskConfig`] for the module that owns
/// it) into `T`; an absent section is `T::default()`. The error is toml's message, which names the
/// unknown or malformed key; the caller adds the file and section.
pub fn parse_section<T: serde::de::DeserializeOwned + Default>(
    table: Option<&toml::Table>,
) -> std::result::Result<T, String> {
    match table {
        None => Ok(T::default()),
        Some(t) => toml::Value::Table(t.clone())
            .try_into()
            .map_err(|e: toml::de::Error| e.message().to_string()),
    }
}
