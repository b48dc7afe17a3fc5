//! A design round's files: `round.json` (what `anybipe design` found for each candidate: its
//! category, terms, feedback, smoke check) and each candidate's `smoke.json` (what the sandboxed
//! worker measured). Written by Module 1's processes, read by the next stage and the loop.
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// `round.json` of a round folder (see [`RoundReport`]).
pub const ROUND_FILE: &str = "round.json";
/// A round folder's folder of candidates, one folder per candidate.
pub const CANDIDATES_DIR: &str = "candidates";
/// A candidate folder's reward source, as checked and compiled.
pub const SOURCE_FILE: &str = "source.rs";
/// A round folder's LLM folder: requests, answers (the replay cache) and the ledger.
pub const LLM_DIR: &str = "llm";

/// The outcome of a candidate's path from text to a smoke-checked reward. The first categories
/// stop the candidate; `Runnable` may still carry warnings.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Category {
    /// The model's answer held no code at all.
    NoCode,
    /// The text is not Rust (syn could not parse it).
    Syntax,
    /// A construct outside what a reward may use (unsafe, extern, macros, paths, attributes...).
    Forbidden,
    /// A `pub fn` that is not `pub fn <term>(s: &State) -> f32`.
    Signature,
    /// Term names: duplicates, monitor names, or not one function per term.
    Form,
    /// rustc rejected the code (unknown fields, wrong types...).
    Compile,
    /// A term panicked during the smoke check (integer overflow and index errors included).
    Panic,
    /// A term returned NaN or infinity.
    NonFinite,
    /// The worker used up its CPU time or wall time (an endless loop).
    Timeout,
    /// The worker ran out of stack (recursion without end).
    StackOverflow,
    /// The worker ran out of its address-space limit (a huge allocation).
    Memory,
    /// The worker died some other way.
    Crash,
    /// Compiled and smoke-checked; see the warnings.
    Runnable,
}

impl Category {
    /// Whether a candidate in this category can be trained.
    pub fn is_runnable(self) -> bool {
        self == Category::Runnable
    }

    /// Short lower-case label for tables and logs.
    pub fn label(self) -> &'static str {
        match self {
            Category::NoCode => "no_code",
            Category::Syntax => "syntax",
            Category::Forbidden => "forbidden",
            Category::Signature => "signature",
            Category::Form => "form",
            Category::Compile => "compile",
            Category::Panic => "panic",
            Category::NonFinite => "non_finite",
            Category::Timeout => "timeout",
            Category::StackOverflow => "stack_overflow",
            Category::Memory => "memory",
            Category::Crash => "crash",
            Category::Runnable => "runnable",
        }
    }
}

/// A warning about a runnable candidate's terms (from the smoke check).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Warning {
    /// The term concerned.
    pub term: String,
    /// `constant` or `dominant`.
    pub kind: String,
    /// What was measured, in words.
    pub message: String,
}

/// One term's values over the rollout.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TermStats {
    /// The term.
    pub name: String,
    /// Mean value per step (scale included, not times dt).
    pub mean: f64,
    /// Smallest value.
    pub min: f64,
    /// Largest value.
    pub max: f64,
    /// Mean magnitude.
    pub mean_abs: f64,
}

/// What the smoke check found.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct SmokeReport {
    /// `Runnable`, `Panic` or `NonFinite`.
    pub category: Category,
    /// The problem that stopped the candidate, in words.
    pub problem: Option<String>,
    /// Per-term statistics (of the steps evaluated).
    pub terms: Vec<TermStats>,
    /// Constant and dominant terms.
    pub warnings: Vec<Warning>,
    /// Evaluations done (steps x envs).
    pub evaluations: usize,
}

impl SmokeReport {
    /// The feedback text for the next prompt.
    pub fn feedback(&self) -> String {
        let mut text = match &self.problem {
            Some(p) => format!("The smoke check (random actions) stopped the candidate: {p}\n"),
            None => format!(
                "The smoke check passed ({} evaluations of random-action states).\n",
                self.evaluations
            ),
        };
        for w in &self.warnings {
            text.push_str(&format!("  warning ({}): {}\n", w.kind, w.message));
        }
        text
    }
}

/// Everything known about one candidate after the batch.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct CandidateReport {
    /// The candidate's (sanitised) name.
    pub name: String,
    /// Its folder.
    pub dir: PathBuf,
    /// The outcome.
    pub category: Category,
    /// Its terms (empty when it failed validation).
    pub terms: Vec<String>,
    /// The feedback text for the next prompt.
    pub feedback: String,
    /// rustc's wall time (s), when it was compiled.
    pub compile_seconds: Option<f64>,
    /// The compiled library, when there is one.
    pub library: Option<PathBuf>,
    /// The smoke check, when it ran to the end.
    pub smoke: Option<SmokeReport>,
    /// Warnings of a runnable candidate.
    pub warnings: Vec<Warning>,
}

impl CandidateReport {
    /// The line of the feedback that says most: the first problem (without the stage's preamble),
    /// or that the smoke check passed.
    pub fn headline(&self) -> &str {
        self.feedback
            .lines()
            .map(|l| {
                l.trim()
                    .trim_start_matches("The smoke check (random actions) stopped the candidate: ")
            })
            .find(|l| {
                !l.is_empty()
                    && !l.starts_with("The candidate was rejected")
                    && !l.starts_with("rustc rejected")
                    && !l.starts_with("The smoke check passed")
            })
            .unwrap_or(if self.category.is_runnable() {
                "smoke check passed"
            } else {
                ""
            })
    }
}

/// The round's outcome.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct RoundReport {
    /// `llm:<model>` or `offline designer (no LLM)`.
    pub source: String,
    /// Candidates asked for.
    pub k: usize,
    /// Final reports, one per candidate (after repair).
    pub candidates: Vec<CandidateReport>,
    /// Runnable candidates before repair.
    pub runnable_before: usize,
    /// Runnable candidates after repair.
    pub runnable_after: usize,
    /// Repair requests made.
    pub repairs: usize,
    /// The ledger's one-line summary, when an LLM was asked.
    pub ledger: Option<String>,
    /// Requests that failed for good.
    pub errors: Vec<String>,
    /// CAPS smoothness this round's trainings add, in answer to SA's action-rate check (none:
    /// the task's own `[train]`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub smoothness: Option<SmoothnessAnswer>,
    /// What the evaluation this round read asked for, and what the round changed in answer (none:
    /// no evaluation yet).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub steering: Option<SteeringReport>,
}

/// A design round's answer to the evaluation it read (the previous best's, or R_ref's): SA's
/// failed checks and the twin's tracking, and each change made for them, so a report shows the
/// loop acting on safety.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SteeringReport {
    /// SA checks that failed in that evaluation, in its order (`dof_limits`, `action_rate`, ...).
    pub failed_checks: Vec<String>,
    /// The twin's tracked share of the commanded forward velocity, when measured.
    pub forward_tracking: Option<f64>,
    /// Each change, in words (`SA's dof_limits check failed: dof_pos_limits scaled up x3`). For
    /// an LLM round, what its feedback prompt asked it to answer (its answer is its code).
    pub answers: Vec<String>,
}

/// A training option a design round asks of its candidates' trainings in answer to SA: CAPS
/// smoothness of at least `coef` (`anybipe train --smoothness`), and why.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SmoothnessAnswer {
    /// lambda_T and lambda_S at least this.
    pub coef: f32,
    /// Why, in words (the check and its figure, or the iteration it was kept from).
    pub reason: String,
}

impl RoundReport {
    /// The paper's SR before and after repair.
    pub fn success_rates(&self) -> (f64, f64) {
        let k = self.k.max(1) as f64;
        (
            self.runnable_before as f64 / k,
            self.runnable_after as f64 / k,
        )
    }
}
