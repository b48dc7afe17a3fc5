//! `costs.json` of a run: the wall time of every stage job (design rounds, trainings per rung,
//! twin evaluations, deployments), appended as each ends. It survives a resume, so the report
//! sums the whole run's cost even when it was interrupted; a job killed with the run is not in it.
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Name of the file in the run folder.
pub const COSTS_FILE: &str = "costs.json";

/// The stage name of a job's wait in a cluster's queue (a cost row of its own before the job's).
pub const QUEUE_STAGE: &str = "queue";

/// One stage job as it ended.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StageCost {
    /// Iteration of Algorithm 1; `None` for the reference reward's training.
    pub iteration: Option<usize>,
    /// `design`, `train`, `eval`, `deploy`, or `queue` (a cluster's queue wait before one).
    pub stage: String,
    /// The candidate, for trainings, evaluations and deployments.
    pub candidate: Option<String>,
    /// For trainings: the iteration it trained to (the supervisor's rung).
    pub target: Option<usize>,
    /// When it started (Unix seconds) and its wall time (s).
    pub start_unix: f64,
    pub wall_s: f64,
    /// How it ended (`finished`, or the cause).
    pub outcome: String,
}

/// Every stage job of a run.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Costs {
    pub jobs: Vec<StageCost>,
}

impl Costs {
    /// The run folder's ledger, empty when there is none yet (or it cannot be parsed: it is a
    /// record, never an input a run depends on).
    pub fn load(dir: &Path) -> Self {
        std::fs::read(dir.join(COSTS_FILE))
            .ok()
            .and_then(|b| serde_json::from_slice(&b).ok())
            .unwrap_or_default()
    }

    /// Writes the ledger atomically into `dir`.
    pub fn write(&self, dir: &Path) -> std::io::Result<()> {
        let json = serde_json::to_vec_pretty(self).expect("serialisable");
        anybipe_runfiles::write_atomic(&dir.join(COSTS_FILE), &json)
    }

    /// Elapsed time (s) the jobs that `keep` accepts took together: the union of their
    /// intervals, so parallel jobs count once and a pause between a crash and its resume not at all.
    pub fn elapsed(&self, keep: impl Fn(&StageCost) -> bool) -> f64 {
        let mut spans: Vec<(f64, f64)> = self
            .jobs
            .iter()
            .filter(|j| keep(j))
            .map(|j| (j.start_unix, j.start_unix + j.wall_s))
            .collect();
        spans.sort_by(|a, b| a.0.total_cmp(&b.0));
        let mut total = 0.0;
        let mut current: Option<(f64, f64)> = None;
        for (a, b) in spans {
            match &mut current {
                Some((_, end)) if a <= *end => *end = end.max(b),
                _ => {
                    if let Some((s, e)) = current {
                        total += e - s;
                    }
                    current = Some((a, b));
                }
            }
        }
        total + current.map_or(0.0, |(s, e)| e - s)
    }

    /// Summed wall time (s) of the jobs that `keep` accepts.
    pub fn total(&self, keep: impl Fn(&StageCost) -> bool) -> f64 {
        self.jobs.iter().filter(|j| keep(j)).map(|j| j.wall_s).sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn job(iteration: usize, stage: &str, start: f64, wall: f64) -> StageCost {
        StageCost {
            iteration: Some(iteration),
            stage: stage.into(),
            candidate: None,
            target: None,
            start_unix: start,
            wall_s: wall,
            outcome: "finished".into(),
        }
    }

    #[test]
    fn parallel_jobs_count_once_in_elapsed_and_fully_in_total() {
        let c = Costs {
            jobs: vec![
                job(0, "train", 0.0, 10.0),
                job(0, "train", 2.0, 10.0),
                job(0, "train", 20.0, 5.0),
                job(0, "eval", 30.0, 3.0),
                job(1, "train", 100.0, 1.0),
            ],
        };
        let train0 = |j: &StageCost| j.iteration == Some(0) && j.stage == "train";
        assert_eq!(c.total(train0), 25.0);
        assert_eq!(c.elapsed(train0), 17.0);
        assert_eq!(c.elapsed(|j| j.iteration == Some(0)), 20.0);
        assert_eq!(c.elapsed(|_| true), 21.0);
        assert_eq!(c.elapsed(|j| j.iteration == Some(2)), 0.0);
    }
}
