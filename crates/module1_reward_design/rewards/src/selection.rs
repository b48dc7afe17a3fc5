//! The selection score of a trained candidate: `c_e * E_train + sum(c_obs * obs)` (paper, Sec.
//! III-B), with the human-factor observations obs_c named in the task file's `[selection]`:
//!
//! ```toml
//! [selection]
//! c_e = 1.0
//! [selection.obs]          # metric name = weight
//! terrain_level = 0.1
//! feet_air_time = 0.05     # any reward term, monitor term, terrain_level or episode_length_s
//! ```
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// A `[selection]` section that cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum SelectionError {
    /// The TOML does not fit the section's form.
    #[error("{path}: [selection]: {message}")]
    Invalid {
        /// The task file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// A weight names a metric the run does not measure.
    #[error("{path}: `selection.obs.{key}` is not a measured metric (known: {known})")]
    UnknownMetric {
        /// The task file.
        path: PathBuf,
        /// The metric at fault.
        key: String,
        /// The metrics that exist.
        known: String,
    },
}

/// Weights of the selection score.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SelectionConfig {
    /// Weight of the environment estimator E_train.
    pub c_e: f64,
    /// Weight of each human-factor metric.
    pub obs: BTreeMap<String, f64>,
    /// Where it was read from (for messages).
    #[serde(skip)]
    pub path: PathBuf,
}

impl Default for SelectionConfig {
    fn default() -> Self {
        Self {
            c_e: 1.0,
            obs: BTreeMap::new(),
            path: PathBuf::new(),
        }
    }
}

impl SelectionConfig {
    /// Parses the `[selection]` table of the task file at `path` (absent: E_train alone).
    pub fn from_task(path: &Path, table: Option<&toml::Table>) -> Result<Self, SelectionError> {
        let invalid = |message: String| SelectionError::Invalid {
            path: path.to_path_buf(),
            message,
        };
        let mut cfg: SelectionConfig = match table {
            None => SelectionConfig::default(),
            Some(t) => toml::Value::Table(t.clone())
                .try_into()
                .map_err(|e: toml::de::Error| invalid(e.message().to_string()))?,
        };
        cfg.path = path.to_path_buf();
        Ok(cfg)
    }

    /// Checks every weighted metric against the metrics a run measures.
    pub fn check(&self, known: &[String]) -> Result<(), SelectionError> {
        match self.obs.keys().find(|k| !known.contains(k)) {
            None => Ok(()),
            Some(key) => Err(SelectionError::UnknownMetric {
                path: self.path.clone(),
                key: key.clone(),
                known: known.join(", "),
            }),
        }
    }

    /// `c_e * e_train + sum(c_obs * obs)`, with every weighted metric looked up in `metrics`.
    pub fn score(
        &self,
        e_train: f64,
        metrics: &BTreeMap<String, f64>,
    ) -> Result<f64, SelectionError> {
        let known: Vec<String> = metrics.keys().cloned().collect();
        self.check(&known)?;
        Ok(self.c_e * e_train + self.obs.iter().map(|(k, w)| w * metrics[k]).sum::<f64>())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn table(text: &str) -> toml::Table {
        text.parse().unwrap()
    }

    #[test]
    fn score_weights_e_train_and_named_metrics() {
        let t = table("c_e = 2.0\n[obs]\nterrain_level = 0.5\nfeet_air_time = -1.0\n");
        let cfg = SelectionConfig::from_task(Path::new("t.toml"), Some(&t)).unwrap();
        let metrics = BTreeMap::from([
            ("terrain_level".to_string(), 2.0),
            ("feet_air_time".to_string(), 0.25),
            ("other".to_string(), 9.0),
        ]);
        assert_eq!(
            cfg.score(0.5, &metrics).unwrap(),
            2.0 * 0.5 + 0.5 * 2.0 - 0.25
        );
        assert_eq!(
            SelectionConfig::default().score(0.7, &metrics).unwrap(),
            0.7
        );
    }

    #[test]
    fn unknown_keys_and_metrics_are_named() {
        let t = table("c_x = 1.0\n");
        let e = SelectionConfig::from_task(Path::new("t.toml"), Some(&t))
            .unwrap_err()
            .to_string();
        assert!(e.contains("t.toml") && e.contains("c_x"), "{e}");
        let t = table("[obs]\nfeet_height = 1.0\n");
        let cfg = SelectionConfig::from_task(Path::new("t.toml"), Some(&t)).unwrap();
        let e = cfg
            .check(&["terrain_level".into()])
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("selection.obs.feet_height") && e.contains("terrain_level"),
            "{e}"
        );
    }
}
