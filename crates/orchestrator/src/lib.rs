//! The orchestrator (paper Algorithm 1). So far: the scheduling of candidate trainings as worker
//! processes ([`scheduler`]): a trait the loop talks to, and the local backend (child processes,
//! CPU thread shares, one GPU each where there are GPUs, time limits, causes of failure), and the
//! training supervisor ([`supervisor`]: successive halving on E_train, early stops for diverged
//! runs, or the paper's fixed length). The loop, its resume and its report follow (issue 7).
pub mod config;
pub mod run;
pub mod scheduler;
pub mod supervisor;

pub use config::{LoopConfig, Preset};
pub use run::{Manifest, RunError, Runner};
pub use scheduler::{Done, Job, JobId, LocalProcesses, Outcome, Scheduler, detect_gpus};
