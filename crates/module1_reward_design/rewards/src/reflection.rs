//! Reward reflection (Eureka's feedback format): every reward term's and monitor term's episode
//! mean, sampled at about ten evenly spaced points of a training run, with max, mean and min.
//! The trainer fills it; the feedback prompt quotes [`Reflection::feedback`].
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// How many points of a run are sampled.
pub const SAMPLES: usize = 10;

/// One sampling point.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Sample {
    /// Training iteration (1-based: after that many updates).
    pub iteration: usize,
    /// Mean episode sum of each reward term divided by the episode length in seconds (the value
    /// legged_gym logs as `Episode/rew_<term>`).
    pub terms: Vec<f64>,
    /// The same for each monitor term (`gt_success` is E_train per episode).
    pub monitor: Vec<f64>,
    /// Mean terrain level of the envs.
    pub terrain_level: f64,
    /// Mean episode length (s) of recent episodes.
    pub episode_length_s: f64,
}

/// The samples of one run.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Reflection {
    /// Reward term names.
    pub term_names: Vec<String>,
    /// Monitor term names.
    pub monitor_names: Vec<String>,
    /// Samples in iteration order.
    pub samples: Vec<Sample>,
}

/// The iterations at which a run of `max_iterations` is sampled: `ceil(k * max / 10)`, k = 1..=10.
pub fn sample_iterations(max_iterations: usize) -> Vec<usize> {
    let mut its: Vec<usize> = (1..=SAMPLES)
        .map(|k| (k * max_iterations).div_ceil(SAMPLES))
        .filter(|&i| i > 0)
        .collect();
    its.dedup();
    its
}

fn series_line(name: &str, values: &[f64]) -> String {
    if values.is_empty() {
        return format!("{name}: no episode finished yet");
    }
    let shown: Vec<String> = values.iter().map(|v| format!("{v:.2}")).collect();
    let max = values.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let min = values.iter().copied().fold(f64::INFINITY, f64::min);
    let mean = values.iter().sum::<f64>() / values.len() as f64;
    format!(
        "{name}: [{}], Max: {max:.2}, Mean: {mean:.2}, Min: {min:.2}",
        shown.join(", ")
    )
}

impl Reflection {
    /// An empty reflection for these terms.
    pub fn new(term_names: Vec<String>, monitor_names: Vec<String>) -> Self {
        Self {
            term_names,
            monitor_names,
            samples: Vec::new(),
        }
    }

    /// The sampled values of a reward term, monitor term, `terrain_level` or `episode_length_s`.
    pub fn series(&self, name: &str) -> Option<Vec<f64>> {
        if let Some(i) = self.term_names.iter().position(|n| n == name) {
            return Some(self.samples.iter().map(|s| s.terms[i]).collect());
        }
        if let Some(i) = self.monitor_names.iter().position(|n| n == name) {
            return Some(self.samples.iter().map(|s| s.monitor[i]).collect());
        }
        match name {
            "terrain_level" => Some(self.samples.iter().map(|s| s.terrain_level).collect()),
            "episode_length_s" => Some(self.samples.iter().map(|s| s.episode_length_s).collect()),
            _ => None,
        }
    }

    /// Every metric's value at the last sample (the run's end): reward terms, monitor terms,
    /// `terrain_level`, `episode_length_s`. Empty before the first sample.
    pub fn final_metrics(&self) -> BTreeMap<String, f64> {
        let Some(last) = self.samples.last() else {
            return BTreeMap::new();
        };
        let mut m: BTreeMap<String, f64> = self
            .term_names
            .iter()
            .cloned()
            .zip(last.terms.iter().copied())
            .chain(
                self.monitor_names
                    .iter()
                    .cloned()
                    .zip(last.monitor.iter().copied()),
            )
            .collect();
        m.insert("terrain_level".into(), last.terrain_level);
        m.insert("episode_length_s".into(), last.episode_length_s);
        m
    }

    /// Eureka's reward reflection: one line per reward term, then the monitor terms.
    pub fn feedback(&self) -> String {
        let its: Vec<String> = self
            .samples
            .iter()
            .map(|s| s.iteration.to_string())
            .collect();
        let mut out = format!(
            "We trained a policy with this reward and sampled each term's episode mean (per second of episode) at iterations [{}]:\n",
            its.join(", ")
        );
        for name in &self.term_names {
            out.push_str(&series_line(name, &self.series(name).unwrap_or_default()));
            out.push('\n');
        }
        out.push_str("Ground-truth monitor terms (not part of the reward; gt_success is the environment estimator E_train):\n");
        for name in self
            .monitor_names
            .iter()
            .map(String::as_str)
            .chain(["terrain_level", "episode_length_s"])
        {
            out.push_str(&series_line(name, &self.series(name).unwrap_or_default()));
            out.push('\n');
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ten_even_points_ending_at_the_last_iteration() {
        assert_eq!(
            sample_iterations(100),
            vec![10, 20, 30, 40, 50, 60, 70, 80, 90, 100]
        );
        assert_eq!(sample_iterations(3), vec![1, 2, 3]);
        assert_eq!(
            sample_iterations(15),
            vec![2, 3, 5, 6, 8, 9, 11, 12, 14, 15]
        );
        assert!(sample_iterations(0).is_empty());
    }

    #[test]
    fn feedback_has_eureka_lines_and_metrics_the_last_values() {
        let mut r = Reflection::new(vec!["tracking".into()], vec!["gt_success".into()]);
        for (i, v) in [(5, 0.1), (10, 0.4), (15, 0.3)] {
            r.samples.push(Sample {
                iteration: i,
                terms: vec![v],
                monitor: vec![v / 2.0],
                terrain_level: 0.0,
                episode_length_s: 2.0 * v,
            });
        }
        let text = r.feedback();
        assert!(
            text.contains("tracking: [0.10, 0.40, 0.30], Max: 0.40, Mean: 0.27, Min: 0.10"),
            "{text}"
        );
        assert!(text.contains("gt_success: [0.05, 0.20, 0.15]"), "{text}");
        let m = r.final_metrics();
        assert_eq!(m["tracking"], 0.3);
        assert_eq!(m["gt_success"], 0.15);
        assert_eq!(m["episode_length_s"], 0.6);
    }
}
