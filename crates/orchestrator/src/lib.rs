//! The orchestrator (paper Algorithm 1): the loop over worker processes ([`run`]) with its
//! manifest and resume, the scheduling of jobs ([`scheduler`]: a trait the loop talks to, and the
//! local backend: child processes, CPU thread shares, one GPU each where there are GPUs, time
//! limits, causes of failure), the training supervisor ([`training_supervisor`]: successive halving on
//! E_train, early stops for diverged runs, or the paper's fixed length), the stage costs
//! ([`costs`]), what the terminal is told while it runs ([`live`]) and the run report ([`report`]).
pub mod config;
pub mod costs;
pub mod live;
pub mod manifest;
pub mod report;
pub mod run;
pub mod scheduler;
pub mod slurm;
pub mod training_supervisor;

pub use config::{LoopConfig, Preset};
pub use live::{JobView, LiveView, Observer};
pub use manifest::Manifest;
pub use run::{RunError, Runner};
pub use scheduler::{Done, Job, JobId, LocalProcesses, Outcome, Scheduler, Wait, detect_gpus};
pub use slurm::{SlurmError, SlurmScheduler};
