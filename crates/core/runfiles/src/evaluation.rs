//! `evaluation.json` of an evaluation folder: what `anybipe eval` found (F's re-measured terms and
//! figures, SA's verdict per world), as the evaluation writes it and the loop, the report and the
//! next design round read it. The computations live in Module 3 (`anybipe-eval`); these are
//! their results.
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::PathBuf;

/// File names in the evaluation folder.
pub const EVALUATION_FILE: &str = "evaluation.json";
pub const TABLE_FILE: &str = "table2.md";
pub const FEEDBACK_FILE: &str = "feedback.md";

/// Which level a check belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Level {
    Base,
    Warning,
}

impl Level {
    /// Lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            Level::Base => "base",
            Level::Warning => "warning",
        }
    }
}

/// A check's outcome.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Status {
    Passed,
    Failed,
    NotMeasurable,
}

/// The traffic light of the paper's Fig. 4.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Light {
    Green,
    Yellow,
    Red,
}

impl Light {
    /// Lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            Light::Green => "green",
            Light::Yellow => "yellow",
            Light::Red => "red",
        }
    }

    /// The light a [`Light::name`] names.
    pub fn from_name(name: &str) -> Option<Self> {
        [Light::Green, Light::Yellow, Light::Red]
            .into_iter()
            .find(|l| l.name() == name)
    }

    /// Passed SA's base level: the policy may go to a robot.
    pub fn deployable(self) -> bool {
        self != Light::Red
    }
}

/// One check, quantified.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Check {
    /// Short name (`fall`, `dof_limits`, ...).
    pub name: String,
    pub level: Level,
    pub status: Status,
    /// Steps that exceeded the threshold, and their share of all steps.
    pub steps: usize,
    pub share: f64,
    /// Worst value seen and the threshold it is compared with.
    pub worst: f64,
    pub threshold: f64,
    /// Time of the first exceeding step (s).
    pub first_t: Option<f64>,
    /// One line for people and for the LLM.
    pub detail: String,
}

/// SA's verdict on one log.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Verdict {
    pub light: Light,
    pub checks: Vec<Check>,
}

impl Verdict {
    /// The checks that failed.
    pub fn failed(&self) -> impl Iterator<Item = &Check> {
        self.checks.iter().filter(|c| c.status == Status::Failed)
    }
}

/// One term measured in one world.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Measured {
    /// Term name.
    pub name: String,
    /// `sum(term * dt) / planned duration` (legged_gym's `Episode/rew_<term>`), or `None` when
    /// the term is not measurable here.
    pub value: Option<f64>,
    /// Unavailable fields the term reads (why it is not measurable).
    pub missing: Vec<String>,
    /// Steps at which the term was NaN or infinite although every field it reads was available.
    pub non_finite_steps: usize,
}

/// A measured figure against its target.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Figure {
    /// What it is.
    pub name: String,
    /// Measured value.
    pub value: f64,
    /// Target (what the command or plan asked for).
    pub target: f64,
    /// Unit, e.g. `m/s`.
    pub unit: String,
}

/// F's result for one log.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WorldEstimate {
    /// Where the log came from (`twin:flat`, `reality`, ...).
    pub source: String,
    /// Planned duration (s) and how long the robot lasted (s).
    pub planned_s: f64,
    pub survival_s: f64,
    /// Whether it fell, whether an operator stopped it.
    pub fell: bool,
    pub operator_stop: bool,
    /// Reward terms and monitor terms.
    pub terms: Vec<Measured>,
    pub monitor: Vec<Measured>,
    /// The mapped physical figures (tracking, survival, standing still, feet distance).
    pub figures: Vec<Figure>,
    /// Steps evaluated.
    pub steps: usize,
}

impl WorldEstimate {
    /// A term's or monitor term's value by name.
    pub fn value(&self, name: &str) -> Option<f64> {
        self.terms
            .iter()
            .chain(&self.monitor)
            .find(|m| m.name == name)
            .and_then(|m| m.value)
    }
}

/// F and SA on one log.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WorldResult {
    /// The log evaluated.
    pub log: PathBuf,
    pub estimate: WorldEstimate,
    pub verdict: Verdict,
}

/// Everything the evaluation of one policy found.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Evaluation {
    /// Task and robot names.
    pub task: String,
    pub robot: String,
    /// The policy file (absent when only reality logs were evaluated).
    pub policy: Option<PathBuf>,
    /// The SHA-256 of that file as it was evaluated ([`crate::digest::sha256_file`]):
    /// `anybipe deploy` runs a policy under this verdict only if its file has this hash.
    /// Absent in evaluations written before it was recorded.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub policy_sha256: Option<String>,
    /// Training values of each term (legged_gym's `Episode/rew_<term>` at the end of training).
    pub training: BTreeMap<String, f64>,
    /// The term names of the reward, in order.
    pub terms: Vec<String>,
    /// Twin runs (one per terrain scenario) and reality logs.
    pub twin: Vec<WorldResult>,
    pub reality: Vec<WorldResult>,
}

/// Share of the commanded forward velocity a policy must track outside training to count as
/// walking ([`Gait::walks`], and the bar below which the offline designer strengthens
/// tracking): below it a policy that passes SA is one that stands in place.
pub const WALKING_TRACKING: f64 = 0.7;
/// Name of F's mapped figure of forward tracking.
pub const FORWARD_FIGURE: &str = "tracked forward velocity";

/// How a policy moved in the twin, from F's mapped figures: what the report's headline and the
/// loop's choice of the best policy read besides SA.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Gait {
    /// Tracked and commanded forward velocity (m/s), means over the twin's worlds.
    pub forward: f64,
    pub commanded: f64,
    /// The shortest survival and its world's planned duration (s).
    pub survived_s: f64,
    pub planned_s: f64,
    /// Whether it fell in any twin world.
    pub fell: bool,
}

impl Gait {
    /// Tracked over commanded forward velocity (NaN without a forward command).
    pub fn tracking(&self) -> f64 {
        if self.commanded.abs() > 1e-9 {
            self.forward / self.commanded
        } else {
            f64::NAN
        }
    }

    /// Survives every twin world and tracks at least [`WALKING_TRACKING`] of the command.
    pub fn walks(&self) -> bool {
        !self.fell && self.tracking() >= WALKING_TRACKING
    }

    /// One phrase: `walks: tracks 0.80 of the commanded 1.00 m/s ...` or `does not walk: ...`.
    pub fn describe(&self) -> String {
        format!(
            "{}: tracks {:.2} of the commanded {:.2} m/s forward ({:.0} %) and survives {:.0} of {:.0} s in the twin",
            if self.walks() {
                "walks"
            } else {
                "does not walk"
            },
            self.forward,
            self.commanded,
            100.0 * self.tracking(),
            self.survived_s,
            self.planned_s
        )
    }
}

impl Evaluation {
    /// The worst light over every world (green when nothing was evaluated).
    pub fn light(&self) -> Light {
        self.worlds()
            .map(|w| w.verdict.light)
            .max()
            .unwrap_or(Light::Green)
    }

    /// How the policy moved in the twin (`None` without a twin run that measured forward
    /// tracking, e.g. an evaluation of reality logs alone).
    pub fn gait(&self) -> Option<Gait> {
        let forward: Vec<(f64, f64)> = self
            .twin
            .iter()
            .filter_map(|w| {
                w.estimate
                    .figures
                    .iter()
                    .find(|f| f.name == FORWARD_FIGURE)
                    .map(|f| (f.value, f.target))
            })
            .collect();
        if forward.is_empty() {
            return None;
        }
        let n = forward.len() as f64;
        let shortest = self.shortest_twin_run()?;
        Some(Gait {
            forward: forward.iter().map(|f| f.0).sum::<f64>() / n,
            commanded: forward.iter().map(|f| f.1).sum::<f64>() / n,
            survived_s: shortest.survival_s,
            planned_s: shortest.planned_s,
            fell: self.twin.iter().any(|w| w.estimate.fell),
        })
    }

    /// The twin world the policy lasted least in (`None` without a twin run).
    pub fn shortest_twin_run(&self) -> Option<&WorldEstimate> {
        self.twin.iter().map(|w| &w.estimate).min_by(|a, b| {
            a.survival_s
                .partial_cmp(&b.survival_s)
                .unwrap_or(std::cmp::Ordering::Equal)
        })
    }

    /// Twin and reality results, twin first.
    pub fn worlds(&self) -> impl Iterator<Item = &WorldResult> {
        self.twin.iter().chain(&self.reality)
    }
}
