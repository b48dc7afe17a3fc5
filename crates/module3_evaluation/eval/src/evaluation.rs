//! One policy's evaluation: the twin on every terrain scenario and any reality logs, each through
//! F and SA, assembled into the paper's Table 2 and written to the evaluation folder
//! (`evaluation.json`, `table2.md`, `feedback.md`, the twin's MCAP logs).
use crate::config::{SafetyConfig, TwinConfig};
use crate::error::EvalError;
use crate::homomorphic::{Context, TermReads, WorldEstimate, estimate};
use crate::mapping::Mapping;
use crate::safety::{Light, Verdict, assess};
use crate::tracker::Log;
use crate::twin::{Twin, scenarios};
use anybipe_rewards::reflection::Reflection;
use anybipe_sim::{RewardFn, RobotConfig, RobotModel, TaskConfig, Terrain};
use anybipe_train::onnx::OnnxPolicy;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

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
    /// Training values of each term (legged_gym's `Episode/rew_<term>` at the end of training).
    pub training: BTreeMap<String, f64>,
    /// The term names of the reward, in order.
    pub terms: Vec<String>,
    /// Twin runs (one per terrain scenario) and reality logs.
    pub twin: Vec<WorldResult>,
    pub reality: Vec<WorldResult>,
}

pub use anybipe_rewards::monitor::WALKING_TRACKING;
/// Name of F's mapped figure of forward tracking.
const FORWARD_FIGURE: &str = "tracked forward velocity";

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

/// What to evaluate.
pub struct Request<'a> {
    pub task: &'a TaskConfig,
    pub robot: &'a RobotConfig,
    /// The policy to run in the twin (none: reality logs only).
    pub policy: Option<&'a OnnxPolicy>,
    /// The reward whose terms F re-measures (the candidate's compiled code or the reference).
    pub reward: &'a dyn RewardFn,
    /// Fields each reward term reads.
    pub reads: &'a TermReads,
    /// The training run's reward reflection, for the training column.
    pub training: Option<&'a Reflection>,
    /// Reality logs.
    pub logs: &'a [PathBuf],
    /// Folder for the twin's logs and the results.
    pub out: &'a Path,
}

/// File names in the evaluation folder.
pub const EVALUATION_FILE: &str = "evaluation.json";
pub const TABLE_FILE: &str = "table2.md";
pub const FEEDBACK_FILE: &str = "feedback.md";

/// F and SA set up for one task: the robot model, the mapping table and the thresholds.
pub struct Assessor<'a> {
    pub task: &'a TaskConfig,
    pub twin: TwinConfig,
    pub safety: SafetyConfig,
    pub mapping: Mapping,
    pub robot: RobotModel,
}

impl<'a> Assessor<'a> {
    /// Reads the task's `[twin]`, `[safety]` and `[mapping]` and builds its robot.
    pub fn new(task: &'a TaskConfig, robot: &RobotConfig) -> Result<Self, EvalError> {
        Ok(Self {
            task,
            twin: TwinConfig::from_task(&task.path, task.twin.as_ref())?,
            safety: SafetyConfig::from_task(&task.path, task.safety.as_ref())?,
            mapping: Mapping::from_task(&task.path, task.mapping.as_ref())?,
            robot: RobotModel::build(task, robot, &Terrain::new(&task.terrain))?,
        })
    }

    /// F and SA on one log (`planned`: the run's planned duration, if known).
    pub fn world(
        &self,
        path: &Path,
        planned: Option<f64>,
        reward: &dyn RewardFn,
        reads: &TermReads,
    ) -> Result<WorldResult, EvalError> {
        let ctx = Context {
            task: self.task,
            robot: &self.robot,
            mapping: &self.mapping,
            estimator_alpha: self.twin.estimator_alpha,
            feet_distance_target: self.twin.feet_distance_target,
        };
        let log = Log::read(path)?;
        let estimate = estimate(&log, path, &ctx, reward, reads, planned)?;
        let verdict = assess(&log, path, &self.robot, &self.safety, estimate.planned_s)?;
        Ok(WorldResult {
            log: path.to_path_buf(),
            estimate,
            verdict,
        })
    }
}

/// Runs the twin (if a policy is given) and F and SA on every log; writes the results to `out`.
pub fn evaluate(req: &Request) -> Result<Evaluation, EvalError> {
    let task = req.task;
    let a = Assessor::new(task, req.robot)?;
    let twin_cfg = &a.twin;
    let world = |path: &Path, planned: Option<f64>| a.world(path, planned, req.reward, req.reads);
    let mut twin = Vec::new();
    if let Some(policy) = req.policy {
        let t = Twin {
            task,
            robot: req.robot,
            config: twin_cfg,
            policy,
        };
        for scenario in scenarios(twin_cfg, task)? {
            let run = t.run(&scenario, req.out)?;
            twin.push(world(&run.log, Some(run.planned_s))?);
        }
    }
    let mut reality = Vec::new();
    for path in req.logs {
        let mut w = world(path, None)?;
        // Several logs of one robot all say `reality`: the file name tells them apart.
        if let Some(stem) = path.file_stem().and_then(|s| s.to_str()) {
            w.estimate.source = format!("{}:{stem}", w.estimate.source);
        }
        reality.push(w);
    }
    let training = req
        .training
        .map(|r| r.final_metrics().into_iter().collect())
        .unwrap_or_default();
    let eval = Evaluation {
        task: task.name.clone(),
        robot: req.robot.name.clone(),
        policy: req.policy.map(|p| p.path().to_path_buf()),
        training,
        terms: req.reward.term_names(),
        twin,
        reality,
    };
    eval.write(req.out)?;
    Ok(eval)
}

fn fmt_value(v: Option<f64>) -> String {
    match v {
        Some(x) => format!("{x:.4}"),
        None => "n/m".into(),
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
        let shortest = self.twin.iter().min_by(|a, b| {
            a.estimate
                .survival_s
                .partial_cmp(&b.estimate.survival_s)
                .unwrap_or(std::cmp::Ordering::Equal)
        })?;
        Some(Gait {
            forward: forward.iter().map(|f| f.0).sum::<f64>() / n,
            commanded: forward.iter().map(|f| f.1).sum::<f64>() / n,
            survived_s: shortest.estimate.survival_s,
            planned_s: shortest.estimate.planned_s,
            fell: self.twin.iter().any(|w| w.estimate.fell),
        })
    }

    /// Twin and reality results, twin first.
    pub fn worlds(&self) -> impl Iterator<Item = &WorldResult> {
        self.twin.iter().chain(&self.reality)
    }

    /// Every term row name: reward terms then monitor terms.
    fn row_names(&self) -> Vec<String> {
        let mut rows = self.terms.clone();
        rows.extend(
            anybipe_rewards::monitor::NAMES
                .iter()
                .map(|s| s.to_string()),
        );
        rows
    }

    /// The paper's Table 2 as Markdown: term, training, each twin scenario, each reality log; then
    /// the mapped physical figures (measured (target)). `n/m`: not measurable in that world.
    pub fn table2(&self) -> String {
        let worlds: Vec<&WorldResult> = self.worlds().collect();
        let mut s = String::from("| term | training |");
        for w in &worlds {
            s.push_str(&format!(" {} |", w.estimate.source));
        }
        s.push_str("\n|---|---:|");
        s.push_str(&"---:|".repeat(worlds.len()));
        s.push('\n');
        for name in self.row_names() {
            s.push_str(&format!(
                "| {name} | {} |",
                self.training
                    .get(&name)
                    .map_or("-".into(), |v| format!("{v:.4}"))
            ));
            for w in &worlds {
                s.push_str(&format!(" {} |", fmt_value(w.estimate.value(&name))));
            }
            s.push('\n');
        }
        s.push_str("\n| mapped figure |");
        for w in &worlds {
            s.push_str(&format!(" {} |", w.estimate.source));
        }
        s.push_str("\n|---|");
        s.push_str(&"---:|".repeat(worlds.len()));
        s.push('\n');
        let mut figures: Vec<(String, String)> = Vec::new();
        for w in &worlds {
            for f in &w.estimate.figures {
                if !figures.iter().any(|(n, _)| *n == f.name) {
                    figures.push((f.name.clone(), f.unit.clone()));
                }
            }
        }
        for (name, unit) in figures {
            s.push_str(&format!("| {name} ({unit}) |"));
            for w in &worlds {
                match w.estimate.figures.iter().find(|f| f.name == name) {
                    Some(f) => s.push_str(&format!(" {:.2} ({:.2}) |", f.value, f.target)),
                    None => s.push_str(" n/m |"),
                }
            }
            s.push('\n');
        }
        s.push_str("\n| SA |");
        for w in &worlds {
            s.push_str(&format!(" {} |", w.verdict.light.name()));
        }
        s.push('\n');
        s
    }

    /// Writes `evaluation.json`, `table2.md` and `feedback.md` atomically into `dir`.
    pub fn write(&self, dir: &Path) -> Result<(), EvalError> {
        let io = |path: PathBuf| move |source| EvalError::Io { path, source };
        std::fs::create_dir_all(dir).map_err(io(dir.to_path_buf()))?;
        let json = serde_json::to_vec_pretty(self).expect("evaluation serialises");
        for (name, bytes) in [
            (EVALUATION_FILE, json),
            (TABLE_FILE, self.table2().into_bytes()),
            (FEEDBACK_FILE, crate::feedback::feedback(self).into_bytes()),
        ] {
            let path = dir.join(name);
            anybipe_sim::codec::write_atomic(&path, &bytes).map_err(io(path.clone()))?;
        }
        Ok(())
    }

    /// Reads an `evaluation.json`.
    pub fn read(path: &Path) -> Result<Self, EvalError> {
        let bytes = std::fs::read(path).map_err(|source| EvalError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        serde_json::from_slice(&bytes).map_err(|e| EvalError::Mismatch {
            path: path.to_path_buf(),
            message: format!("not an evaluation file: {e}"),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn gait(forward: f64, fell: bool) -> Gait {
        Gait {
            forward,
            commanded: 1.0,
            survived_s: if fell { 12.0 } else { 40.0 },
            planned_s: 40.0,
            fell,
        }
    }

    #[test]
    fn a_policy_walks_when_it_tracks_the_bar_and_never_falls() {
        assert!(gait(0.8, false).walks());
        assert!(gait(WALKING_TRACKING, false).walks());
        assert!(!gait(0.69, false).walks(), "below the bar");
        assert!(!gait(-0.02, false).walks(), "stands in place");
        assert!(!gait(0.9, true).walks(), "falls");
        let text = gait(-0.02, false).describe();
        assert!(
            text.starts_with("does not walk: tracks -0.02 of the commanded 1.00 m/s"),
            "{text}"
        );
        let zero = Gait {
            commanded: 0.0,
            ..gait(0.0, false)
        };
        assert!(zero.tracking().is_nan() && !zero.walks());
    }
}
