//! `slurm_jobs.json` of a run folder: the Slurm job of every stage job the loop submitted and has
//! not collected yet. A loop that was killed (`kill -9`: nothing ran on its way out) leaves it
//! behind, and `anybipe run --resume` adopts those jobs instead of submitting them again.
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Name of the file in the run folder.
pub const SLURM_JOBS_FILE: &str = "slurm_jobs.json";

/// One submitted job.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Submitted {
    /// Slurm's job id.
    pub slurm_id: u64,
    /// The stage job's name and its log folder (together they name a stage job of the run).
    pub name: String,
    pub log_dir: PathBuf,
}

/// The run's submitted, uncollected jobs.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Ledger {
    pub jobs: Vec<Submitted>,
}

impl Ledger {
    /// The run folder's ledger; none yet (or unreadable) is empty: adopting is an optimisation,
    /// a job not adopted is submitted again.
    pub fn load(dir: &Path) -> Self {
        std::fs::read(dir.join(SLURM_JOBS_FILE))
            .ok()
            .and_then(|b| serde_json::from_slice(&b).ok())
            .unwrap_or_default()
    }

    /// Writes it atomically into `dir`.
    pub fn write(&self, dir: &Path) -> std::io::Result<()> {
        let json = serde_json::to_vec_pretty(self).expect("serialisable");
        anybipe_runfiles::write_atomic(&dir.join(SLURM_JOBS_FILE), &json)
    }

    /// The entry of the stage job `name` with logs in `log_dir`.
    pub fn find(&self, name: &str, log_dir: &Path) -> Option<&Submitted> {
        self.jobs
            .iter()
            .find(|j| j.name == name && j.log_dir == log_dir)
    }

    /// Forgets Slurm job `id`.
    pub fn remove(&mut self, id: u64) {
        self.jobs.retain(|j| j.slurm_id != id);
    }
}
