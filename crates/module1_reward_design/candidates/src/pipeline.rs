//! A batch of K candidates through the whole path: validation, parallel compilation, smoke checks in
//! sandboxed workers. One candidate's failure is its feedback, never the batch's end; every
//! candidate's files stay in its own folder `<out>/<name>/`.
use crate::compile::{self, StateLib, Toolchain};
use crate::error::CandidateError;
use crate::smoke::SmokeSettings;
use crate::validate::validate;
use crate::worker::{Job, WorkerCommand, smoke_in_worker};
use anybipe_runfiles::round::Category;
use anybipe_runfiles::write_atomic;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

/// One candidate's text and name.
#[derive(Debug, Clone)]
pub struct CandidateInput {
    /// Name (becomes the folder name; sanitised).
    pub name: String,
    /// The reward source.
    pub source: String,
}

/// How a batch is checked.
#[derive(Debug, Clone)]
pub struct BatchOptions {
    /// Folder of the batch: one sub-folder per candidate, `state-lib/`, `batch.json`.
    pub out: PathBuf,
    /// Task whose env the smoke check runs.
    pub task: PathBuf,
    /// How to start a worker.
    pub worker: WorkerCommand,
    /// The smoke rollout.
    pub smoke: SmokeSettings,
    /// Compilations and workers run at once.
    pub parallel: usize,
    /// CPU-time limit of a smoke worker (s).
    pub cpu_seconds: u64,
    /// Wall-time limit of a smoke worker (s).
    pub wall_seconds: u64,
    /// Address-space limit of a smoke worker (bytes).
    pub address_space: u64,
    /// Test hook: send every candidate past the validator (its terms are its top-level `pub fn`s),
    /// so that tests can show the sandbox alone stops what the validator would have refused.
    /// Exists only with the `test-hooks` feature, which no shipped build enables.
    #[cfg(feature = "test-hooks")]
    pub skip_validation: bool,
}

impl BatchOptions {
    /// Defaults for a batch in `out` on `task`, workers started by `worker`.
    pub fn new(out: &Path, task: &Path, worker: WorkerCommand) -> Self {
        Self {
            out: out.to_path_buf(),
            task: task.to_path_buf(),
            worker,
            smoke: SmokeSettings::default(),
            parallel: std::thread::available_parallelism().map_or(1, |n| n.get()),
            cpu_seconds: 20,
            wall_seconds: 60,
            address_space: 2 << 30,
            #[cfg(feature = "test-hooks")]
            skip_validation: false,
        }
    }
}

use anybipe_runfiles::round::CandidateReport;

/// The batch's outcome with its timings.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct BatchReport {
    /// One report per input, in input order.
    pub candidates: Vec<CandidateReport>,
    /// Wall time of preparing the state library and compiling every candidate (s).
    pub compile_wall_seconds: f64,
    /// Wall time of the smoke checks (s).
    pub smoke_wall_seconds: f64,
}

/// Makes a name safe as a folder name.
pub fn sanitise(name: &str) -> String {
    let s: String = name
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '_' || c == '-' {
                c
            } else {
                '_'
            }
        })
        .take(64)
        .collect();
    if s.is_empty() { "candidate".into() } else { s }
}

/// Runs `f` on every item with `parallel` threads; results in input order.
pub fn parallel_map<T: Sync, R: Send>(
    items: &[T],
    parallel: usize,
    f: impl Fn(&T) -> R + Sync,
) -> Vec<R> {
    let next = AtomicUsize::new(0);
    let results: Mutex<Vec<Option<R>>> = Mutex::new((0..items.len()).map(|_| None).collect());
    std::thread::scope(|scope| {
        for _ in 0..parallel.clamp(1, items.len().max(1)) {
            scope.spawn(|| {
                loop {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    let Some(item) = items.get(i) else { break };
                    let r = f(item);
                    results.lock().expect("no panics hold the lock")[i] = Some(r);
                }
            });
        }
    });
    results
        .into_inner()
        .expect("no panics hold the lock")
        .into_iter()
        .map(|r| r.expect("every item was processed"))
        .collect()
}

/// The validator's verdict (or, under the test hook, only the terms).
fn checked(
    source: &str,
    #[allow(unused_variables)] opts: &BatchOptions,
) -> Result<crate::validate::Validated, crate::validate::Rejected> {
    #[cfg(feature = "test-hooks")]
    if opts.skip_validation {
        return crate::validate::terms_unchecked(source);
    }
    validate(source, &anybipe_rewards::monitor::is_reserved)
}

/// Checks a batch of candidates. Errors only for the operator's problems (no compiler, no sandbox,
/// unwritable folder); each candidate's own faults land in its report.
pub fn check_batch(
    inputs: &[CandidateInput],
    opts: &BatchOptions,
) -> Result<BatchReport, CandidateError> {
    std::fs::create_dir_all(&opts.out).map_err(|e| CandidateError::io(&opts.out, e))?;
    let task = std::path::absolute(&opts.task).map_err(|e| CandidateError::io(&opts.task, e))?;
    let mut names: Vec<String> = Vec::new();
    for input in inputs {
        let base = sanitise(&input.name);
        let mut name = base.clone();
        let mut k = 2;
        while names.contains(&name) || name == "state-lib" {
            name = format!("{base}-{k}");
            k += 1;
        }
        names.push(name);
    }
    let mut reports: Vec<CandidateReport> = inputs
        .iter()
        .zip(&names)
        .map(|(input, name)| {
            let dir = opts.out.join(name);
            let (category, terms, feedback) = match checked(&input.source, opts) {
                Ok(v) => (Category::Runnable, v.terms, String::new()),
                Err(r) => (r.category, Vec::new(), r.feedback()),
            };
            CandidateReport {
                name: name.clone(),
                dir,
                category,
                terms,
                feedback,
                compile_seconds: None,
                library: None,
                smoke: None,
                warnings: Vec::new(),
            }
        })
        .collect();
    for (r, input) in reports.iter().zip(inputs) {
        std::fs::create_dir_all(&r.dir).map_err(|e| CandidateError::io(&r.dir, e))?;
        let src = r.dir.join(anybipe_runfiles::round::SOURCE_FILE);
        write_atomic(&src, input.source.as_bytes()).map_err(|e| CandidateError::io(&src, e))?;
    }

    let start = Instant::now();
    let valid: Vec<usize> = (0..reports.len())
        .filter(|&i| reports[i].category.is_runnable())
        .collect();
    if !valid.is_empty() {
        let tc = Toolchain::find()?;
        let state = StateLib::prepare(&tc, &opts.out.join("state-lib"))?;
        let outcomes = parallel_map(&valid, opts.parallel, |&i| {
            compile::compile(
                &tc,
                &state,
                &reports[i].dir,
                &inputs[i].source,
                &reports[i].terms,
            )
        });
        for (&i, outcome) in valid.iter().zip(outcomes) {
            let outcome = outcome?;
            let r = &mut reports[i];
            r.compile_seconds = Some(outcome.seconds);
            r.library = outcome.library;
            if r.library.is_none() {
                r.category = Category::Compile;
                r.feedback = format!(
                    "rustc rejected the candidate ({} errors):\n{}",
                    outcome.summary.errors, outcome.summary.text
                );
            }
        }
    }
    let compile_wall_seconds = start.elapsed().as_secs_f64();

    let start = Instant::now();
    let compiled: Vec<usize> = (0..reports.len())
        .filter(|&i| reports[i].library.is_some())
        .collect();
    let outcomes = parallel_map(&compiled, opts.parallel, |&i| {
        let r = &reports[i];
        let job = Job {
            library: std::path::absolute(r.library.as_ref().expect("compiled")).unwrap_or_default(),
            task: task.clone(),
            dir: std::path::absolute(&r.dir).unwrap_or_else(|_| r.dir.clone()),
            smoke: opts.smoke,
            cpu_seconds: opts.cpu_seconds,
            address_space: opts.address_space,
        };
        smoke_in_worker(&opts.worker, &job, Duration::from_secs(opts.wall_seconds))
    });
    for (&i, outcome) in compiled.iter().zip(outcomes) {
        let outcome = outcome?;
        let r = &mut reports[i];
        r.category = outcome.category;
        r.feedback = match &outcome.report {
            Some(report) => report.feedback(),
            None => format!(
                "The smoke check (random actions) stopped the candidate: {}\n",
                outcome.problem.as_deref().unwrap_or("unknown")
            ),
        };
        if let Some(report) = &outcome.report {
            r.warnings = report.warnings.clone();
        }
        r.smoke = outcome.report;
    }
    let smoke_wall_seconds = start.elapsed().as_secs_f64();

    for r in &reports {
        let json = serde_json::to_vec_pretty(r).expect("report serialises");
        let path = r.dir.join("report.json");
        write_atomic(&path, &json).map_err(|e| CandidateError::io(&path, e))?;
        let path = r.dir.join("feedback.txt");
        write_atomic(&path, r.feedback.as_bytes()).map_err(|e| CandidateError::io(&path, e))?;
    }
    let batch = BatchReport {
        candidates: reports,
        compile_wall_seconds,
        smoke_wall_seconds,
    };
    let path = opts.out.join("batch.json");
    let json = serde_json::to_vec_pretty(&batch).expect("batch serialises");
    write_atomic(&path, &json).map_err(|e| CandidateError::io(&path, e))?;
    Ok(batch)
}

/// One candidate, validated and compiled into `dir` (the path of `anybipe train --reward file.rs`).
#[derive(Debug, Clone)]
pub enum Prepared {
    /// Compiled: load it (inside the sandbox) from `library`.
    Ready {
        /// The cdylib.
        library: PathBuf,
        /// Its terms.
        terms: Vec<String>,
    },
    /// Rejected by the validator or by rustc.
    Rejected {
        /// Why.
        category: Category,
        /// The feedback text.
        feedback: String,
    },
}

/// Validates and compiles one candidate into `dir` (its state library in `dir/state-lib`).
pub fn prepare(source: &str, dir: &Path) -> Result<Prepared, CandidateError> {
    let v = match validate(source, &anybipe_rewards::monitor::is_reserved) {
        Ok(v) => v,
        Err(r) => {
            return Ok(Prepared::Rejected {
                category: r.category,
                feedback: r.feedback(),
            });
        }
    };
    let tc = Toolchain::find()?;
    let state = StateLib::prepare(&tc, &dir.join("state-lib"))?;
    let out = compile::compile(&tc, &state, dir, source, &v.terms)?;
    Ok(match out.library {
        Some(library) => Prepared::Ready {
            library,
            terms: v.terms,
        },
        None => Prepared::Rejected {
            category: Category::Compile,
            feedback: format!(
                "rustc rejected the candidate ({} errors):\n{}",
                out.summary.errors, out.summary.text
            ),
        },
    })
}
