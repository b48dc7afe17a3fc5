//! One policy's evaluation: the twin on every terrain scenario and any reality logs, each through
//! F and SA, assembled into the paper's Table 2 and written to the evaluation folder
//! (`evaluation.json`, `table2.md`, `feedback.md`, the twin's MCAP logs).
use crate::config::{SafetyConfig, TwinConfig};
use crate::error::EvalError;
use crate::homomorphic::{Context, TermReads, estimate};
use crate::mapping::Mapping;
use crate::safety::assess;
use crate::tracker::Log;
use crate::twin::{Twin, scenarios};
use anybipe_policy::OnnxPolicy;
use anybipe_rewards::reflection::Reflection;
use anybipe_sim::{RobotConfig, RobotModel, TaskConfig, Terrain};
use anybipe_state::RewardFn;
use std::path::{Path, PathBuf};

use anybipe_runfiles::evaluation::{
    EVALUATION_FILE, Evaluation, FEEDBACK_FILE, TABLE_FILE, WorldResult,
};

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
    // The hash of the file as it is evaluated, before the twin runs it.
    let policy_sha256 = match req.policy {
        Some(p) => Some(anybipe_runfiles::digest::sha256_file(p.path())?),
        None => None,
    };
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
        policy_sha256,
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

/// What Module 3 adds to an [`Evaluation`] (the data type lives in the run folder's contract):
/// its Table 2 and its files.
pub trait EvaluationFiles: Sized {
    /// The paper's Table 2 as Markdown: term, training, each twin scenario, each reality log; then
    /// the mapped physical figures (measured (target)). `n/m`: not measurable in that world.
    fn table2(&self) -> String;
    /// Writes `evaluation.json`, `table2.md` and `feedback.md` atomically into `dir`.
    fn write(&self, dir: &Path) -> Result<(), EvalError>;
    /// Reads an `evaluation.json`.
    fn read(path: &Path) -> Result<Self, EvalError>;
}

/// Every term row name: reward terms then monitor terms.
fn row_names(ev: &Evaluation) -> Vec<String> {
    let mut rows = ev.terms.clone();
    rows.extend(
        anybipe_rewards::monitor::NAMES
            .iter()
            .map(|s| s.to_string()),
    );
    rows
}

impl EvaluationFiles for Evaluation {
    fn table2(&self) -> String {
        let worlds: Vec<&WorldResult> = self.worlds().collect();
        let mut s = String::from("| term | training |");
        for w in &worlds {
            s.push_str(&format!(" {} |", w.estimate.source));
        }
        s.push_str("\n|---|---:|");
        s.push_str(&"---:|".repeat(worlds.len()));
        s.push('\n');
        for name in row_names(self) {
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

    fn write(&self, dir: &Path) -> Result<(), EvalError> {
        let io = |path: PathBuf| move |source| EvalError::Io { path, source };
        std::fs::create_dir_all(dir).map_err(io(dir.to_path_buf()))?;
        let json = serde_json::to_vec_pretty(self).expect("evaluation serialises");
        for (name, bytes) in [
            (EVALUATION_FILE, json),
            (TABLE_FILE, self.table2().into_bytes()),
            (FEEDBACK_FILE, crate::feedback::feedback(self).into_bytes()),
        ] {
            let path = dir.join(name);
            anybipe_runfiles::write_atomic(&path, &bytes).map_err(io(path.clone()))?;
        }
        Ok(())
    }

    fn read(path: &Path) -> Result<Self, EvalError> {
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
    use anybipe_runfiles::evaluation::{Gait, WALKING_TRACKING};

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
