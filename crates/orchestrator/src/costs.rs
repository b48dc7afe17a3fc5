//! `costs.json` of a run: the wall time of every stage job (design rounds, trainings per rung,
//! twin evaluations, deployments), appended as each ends. It survives a resume, so the report
//! sums the whole run's cost even when it was interrupted; a job killed with the run is not in it.
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Name of the file in the run folder.
pub const COSTS_FILE: &str = "costs.json";

/// What a job of the loop is: one of its stages, or a job's wait in a cluster's queue (a cost
/// row of its own before the job's). Spelt in lower case in `costs.json` and the report.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum JobKind {
    Design,
    Queue,
    Train,
    Eval,
    Render,
    Deploy,
}

impl JobKind {
    /// Every kind, in the order of the report's cost table.
    pub const ALL: [JobKind; 6] = [
        JobKind::Design,
        JobKind::Queue,
        JobKind::Train,
        JobKind::Eval,
        JobKind::Render,
        JobKind::Deploy,
    ];

    /// Its name, as `costs.json` spells it.
    pub fn name(self) -> &'static str {
        match self {
            JobKind::Design => "design",
            JobKind::Queue => "queue",
            JobKind::Train => "train",
            JobKind::Eval => "eval",
            JobKind::Render => "render",
            JobKind::Deploy => "deploy",
        }
    }
}

impl std::fmt::Display for JobKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// One stage job as it ended.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StageCost {
    /// Iteration of Algorithm 1; `None` for the reference reward's training.
    pub iteration: Option<usize>,
    pub stage: JobKind,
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

    fn job(iteration: usize, stage: JobKind, start: f64, wall: f64) -> StageCost {
        StageCost {
            iteration: Some(iteration),
            stage,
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
                job(0, JobKind::Train, 0.0, 10.0),
                job(0, JobKind::Train, 2.0, 10.0),
                job(0, JobKind::Train, 20.0, 5.0),
                job(0, JobKind::Eval, 30.0, 3.0),
                job(1, JobKind::Train, 100.0, 1.0),
            ],
        };
        let train0 = |j: &StageCost| j.iteration == Some(0) && j.stage == JobKind::Train;
        assert_eq!(c.total(train0), 25.0);
        assert_eq!(c.elapsed(train0), 17.0);
        assert_eq!(c.elapsed(|j| j.iteration == Some(0)), 20.0);
        assert_eq!(c.elapsed(|_| true), 21.0);
        assert_eq!(c.elapsed(|j| j.iteration == Some(2)), 0.0);
    }
}
