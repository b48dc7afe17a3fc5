//! Gathers what the report shows from a run folder.
use crate::config::RunConfig;
use crate::costs::{Costs, JobKind, StageCost};
use crate::manifest::{
    CONFIG_FILE, CandidateRecord, DESIGN_DIR, EVAL_DIR, MANIFEST_FILE, Manifest, REFERENCE_DIR,
    TRAIN_DIR, iteration_dir,
};
use anybipe_runfiles::evaluation::TABLE_FILE;
use anybipe_runfiles::ledger::LEDGER_FILE;
use anybipe_runfiles::round::{
    CANDIDATES_DIR, LLM_DIR, ROUND_FILE, RoundReport, SOURCE_FILE, SmoothnessAnswer, SteeringReport,
};
use anybipe_tensorboard::reader::{Scalars, read_scalars};
use std::path::{Path, PathBuf};

/// A run folder the report cannot read.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    #[error("{path}: {message}")]
    File { path: PathBuf, message: String },
}

/// One candidate of one iteration: its manifest record and its E_train curve.
#[derive(Debug, Clone, PartialEq)]
pub struct CandidateRow {
    pub record: CandidateRecord,
    /// E_train (`Train/mean_success`) per training iteration.
    pub curve: Vec<(i64, f32)>,
}

/// One iteration of Algorithm 1.
#[derive(Debug, Clone, PartialEq)]
pub struct IterationRow {
    pub index: usize,
    pub source: String,
    pub success_rate: (f64, f64),
    pub candidates: Vec<CandidateRow>,
    pub best: Option<String>,
    pub best_safe: Option<String>,
    /// LLM tokens paid (prompt, completion), replayed answers, USD; `None` for the offline designer.
    pub tokens: Option<(u64, u64, usize, f64)>,
    /// What the round's design read from the evaluation before it and changed in answer, and
    /// the smoothness it asked of its trainings (from its `round.json`).
    pub steering: Option<SteeringReport>,
    pub smoothness: Option<SmoothnessAnswer>,
}

impl IterationRow {
    /// E_train's batch max and batch mean over the candidates that have one (Table 5).
    pub fn e_train_max_mean(&self) -> Option<(f64, f64)> {
        let e: Vec<f64> = self
            .candidates
            .iter()
            .filter_map(|c| c.record.e_train)
            .collect();
        if e.is_empty() {
            return None;
        }
        let max = e.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        Some((max, e.iter().sum::<f64>() / e.len() as f64))
    }
}

/// One stage's cost.
#[derive(Debug, Clone, PartialEq)]
pub struct StageRow {
    /// `reference`, or `iteration <i>`.
    pub scope: String,
    pub stage: JobKind,
    pub jobs: usize,
    /// Elapsed (parallel jobs once) and summed job time (s).
    pub elapsed_s: f64,
    pub job_s: f64,
}

/// A rendered video of an evaluated policy's twin run.
#[derive(Debug, Clone, PartialEq)]
pub struct VideoRow {
    /// `iteration <i>: <candidate>` or `R_ref`.
    pub label: String,
    /// The iteration and candidate (None and `reference` for R_ref).
    pub iteration: Option<usize>,
    pub name: String,
    /// The video's path relative to the run folder (where the page is), with `/`.
    pub src: String,
    /// Its record.
    pub info: anybipe_runfiles::video::VideoInfo,
}

/// A second run of the same task to set beside this one (the supervisor's measured saving).
#[derive(Debug, Clone, PartialEq)]
pub struct Comparison {
    pub label: String,
    pub supervisor: String,
    pub training_elapsed_s: f64,
    pub training_iterations: usize,
    pub best_e_train: Option<f64>,
}

/// Everything the report shows.
#[derive(Debug, Clone, PartialEq)]
pub struct ReportData {
    pub dir: PathBuf,
    /// `config.toml` as written by `anybipe run` (shown verbatim).
    pub config: String,
    pub supervisor: String,
    /// The reward of the user's the loop started from (`[loop] template`), when it had one.
    pub template: Option<PathBuf>,
    pub finished: bool,
    pub iterations: Vec<IterationRow>,
    /// E_train of the human-engineered reward's training, when the run trained it.
    pub reference_e_train: Option<f64>,
    /// R_ref's record (its length, SA light and twin gait), when the run evaluated it.
    pub reference: Option<CandidateRecord>,
    pub reference_curve: Vec<(i64, f32)>,
    pub stages: Vec<StageRow>,
    /// Total elapsed (s) and training elapsed (s) of the run.
    pub total_elapsed_s: f64,
    pub training_elapsed_s: f64,
    /// Training iterations run, and what a fixed full length would have run for these candidates.
    pub training_iterations: usize,
    pub fixed_iterations: usize,
    /// The policy shown: the final best that passed SA, else the best by score that was evaluated.
    pub shown: Option<(usize, String, bool)>,
    /// How the shown policy moved in the twin (whether it walks), when it was measured.
    pub shown_gait: Option<anybipe_runfiles::evaluation::Gait>,
    pub table2: Option<String>,
    pub code: Option<String>,
    pub comparisons: Vec<Comparison>,
    /// Videos of the evaluated policies (R_ref first), and which one is the shown policy's.
    pub videos: Vec<VideoRow>,
    pub shown_video: Option<usize>,
}

fn file_err(path: &Path, e: impl std::fmt::Display) -> ReportError {
    ReportError::File {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

/// `Train/mean_success` of a training folder (empty without event files).
fn curve(dir: &Path) -> Vec<(i64, f32)> {
    read_scalars(dir)
        .ok()
        .and_then(|mut s: Scalars| s.remove("Train/mean_success"))
        .unwrap_or_default()
}

/// The video at `rel` (relative to the run folder `dir`, where the page is), if it was made.
fn video(
    dir: &Path,
    rel: &Path,
    label: String,
    iteration: Option<usize>,
    name: &str,
) -> Option<VideoRow> {
    use anybipe_runfiles::video::{VideoInfo, info_path};
    let file = dir.join(rel);
    let info: VideoInfo = anybipe_runfiles::read_json(&info_path(&file)).ok()?;
    if !file.is_file() {
        return None;
    }
    let src = rel
        .components()
        .map(|c| c.as_os_str().to_string_lossy().into_owned())
        .collect::<Vec<_>>()
        .join("/");
    Some(VideoRow {
        label,
        iteration,
        name: name.to_string(),
        src,
        info,
    })
}

/// The twin video of the evaluation folder `eval` (relative), then its real-robot logs' videos
/// (`eval/reality/*.webm`, by name).
fn videos_of(
    dir: &Path,
    eval: &Path,
    label: &str,
    iteration: Option<usize>,
    name: &str,
) -> Vec<VideoRow> {
    use anybipe_runfiles::video::TWIN_VIDEO_FILE;
    let mut out: Vec<VideoRow> = video(
        dir,
        &eval.join(TWIN_VIDEO_FILE),
        label.to_string(),
        iteration,
        name,
    )
    .into_iter()
    .collect();
    let reality = eval.join("reality");
    let mut files: Vec<String> = std::fs::read_dir(dir.join(&reality))
        .into_iter()
        .flatten()
        .filter_map(|e| e.ok()?.file_name().into_string().ok())
        .filter(|f| f.ends_with(".webm"))
        .collect();
    files.sort();
    for f in files {
        let stem = f.trim_end_matches(".webm");
        let label = format!("{label}, reality: {stem}");
        out.extend(video(dir, &reality.join(&f), label, iteration, name));
    }
    out
}

/// R_ref's last evaluation folder with a video (`reference/eval_<iteration>`), relative.
fn reference_video(dir: &Path) -> Option<VideoRow> {
    let mut evals: Vec<(usize, PathBuf)> = std::fs::read_dir(dir.join(REFERENCE_DIR))
        .ok()?
        .filter_map(|e| {
            let name = e.ok()?.file_name().to_string_lossy().into_owned();
            let n = name.strip_prefix("eval_")?.parse().ok()?;
            Some((n, Path::new(REFERENCE_DIR).join(name)))
        })
        .collect();
    evals.sort();
    evals.iter().rev().find_map(|(_, e)| {
        video(
            dir,
            &e.join(anybipe_runfiles::video::TWIN_VIDEO_FILE),
            "R_ref (human-engineered reward)".into(),
            None,
            "reference",
        )
    })
}

/// Tokens of an iteration's LLM ledger (`design/llm/ledger.json`).
fn tokens(dir: &Path) -> Option<(u64, u64, usize, f64)> {
    let l: anybipe_runfiles::ledger::Ledger = serde_json::from_slice(
        &std::fs::read(dir.join(DESIGN_DIR).join(LLM_DIR).join(LEDGER_FILE)).ok()?,
    )
    .ok()?;
    let u = l.paid_usage();
    let replayed = l.entries.iter().filter(|e| e.replayed).count();
    Some((
        u.prompt_tokens as u64,
        u.completion_tokens as u64,
        replayed,
        l.spent(),
    ))
}

impl ReportData {
    /// What R_ref's row says beside its E_train: how long it trained, SA, whether it walks.
    pub fn reference_summary(&self) -> String {
        match (&self.reference, self.reference_e_train) {
            (Some(r), _) => {
                let mut s = format!("trained first in this run, {} iterations", r.trained_to);
                if let Some(l) = r.light_text() {
                    s.push_str(&format!("; SA {l} in the twin"));
                }
                if let Some(g) = &r.gait {
                    s.push_str(&format!("; it {}", g.describe()));
                }
                s
            }
            (None, Some(_)) => "trained first in this run".into(),
            (None, None) => match &self.template {
                Some(t) => format!(
                    "not trained in this run: the loop started from {} (`[loop] template`)",
                    t.display()
                ),
                None => "not trained in this run (set reference_first = true in [loop])".into(),
            },
        }
    }

    /// What the first design round read: R_ref's evaluation when the run trained it, else none
    /// (it starts from the template of the user's, or the robot's reference reward).
    pub fn first_round_reads(&self) -> String {
        if self.reference.is_some() || self.reference_e_train.is_some() {
            return "R_ref's".into();
        }
        match self.template.as_ref().and_then(|t| t.file_name()) {
            Some(name) => format!("none (no R_ref; it mutates {})", name.to_string_lossy()),
            None => "none (no R_ref in this run)".into(),
        }
    }

    /// Reads a run folder (`manifest.json` must exist; everything else is optional).
    pub fn load(dir: &Path) -> Result<Self, ReportError> {
        let mpath = dir.join(MANIFEST_FILE);
        let bytes = std::fs::read(&mpath).map_err(|e| {
            file_err(
                &mpath,
                format!("{e} (is this a folder written by `anybipe run`?)"),
            )
        })?;
        let manifest: Manifest = serde_json::from_slice(&bytes).map_err(|e| file_err(&mpath, e))?;
        // The report still renders without the run's config (only what it says is then unknown).
        let config = std::fs::read_to_string(dir.join(CONFIG_FILE)).unwrap_or_default();
        let cfg: Option<RunConfig> = toml::from_str(&config).ok();
        let supervisor = cfg
            .as_ref()
            .map_or("unknown", |c| c.loop_cfg.supervisor.name())
            .to_string();
        let full = cfg.as_ref().map_or(0, |c| c.loop_cfg.train_iterations);
        let mut iterations = Vec::new();
        let mut training_iterations = 0;
        let mut fixed_iterations = 0;
        for it in &manifest.iterations {
            let idir = iteration_dir(dir, it.index);
            let round: Option<RoundReport> =
                anybipe_runfiles::read_json(&idir.join(DESIGN_DIR).join(ROUND_FILE)).ok();
            let candidates: Vec<CandidateRow> = it
                .candidates
                .iter()
                .map(|c| CandidateRow {
                    record: c.clone(),
                    curve: curve(&idir.join(TRAIN_DIR).join(&c.name)),
                })
                .collect();
            for c in &it.candidates {
                training_iterations += c.trained_to;
                if c.category == "runnable" {
                    fixed_iterations += full;
                }
            }
            iterations.push(IterationRow {
                index: it.index,
                source: it.source.clone(),
                success_rate: it.success_rate,
                candidates,
                best: it.best.clone(),
                best_safe: it.best_safe.clone(),
                tokens: tokens(&idir),
                steering: round.as_ref().and_then(|r| r.steering.clone()),
                smoothness: round.and_then(|r| r.smoothness),
            });
        }
        let reference = dir.join(REFERENCE_DIR);
        let reference_selection: Option<anybipe_runfiles::Selection> =
            anybipe_runfiles::read_json(&reference.join(anybipe_runfiles::SELECTION_FILE)).ok();
        let reference_e_train = reference_selection.as_ref().map(|v| v.e_train);
        if let Some(v) = &reference_selection {
            // R_ref trains its own length, with or without a supervisor.
            training_iterations += v.iteration;
            fixed_iterations += v.iteration;
        }
        let costs = Costs::load(dir);
        let stages = stage_rows(&costs);
        // The policy shown: the final best passing SA, else the best evaluated by score.
        let shown = match &manifest.best {
            Some(b) => Some((b.iteration, b.name.clone(), true)),
            None => iterations.iter().rev().find_map(|it| {
                let mut ev: Vec<&CandidateRecord> = it
                    .candidates
                    .iter()
                    .map(|c| &c.record)
                    .filter(|c| c.evaluated())
                    .collect();
                ev.sort_by(|a, b| {
                    b.score
                        .partial_cmp(&a.score)
                        .unwrap_or(std::cmp::Ordering::Equal)
                });
                ev.first().map(|c| (it.index, c.name.clone(), false))
            }),
        };
        let shown_gait = shown.as_ref().and_then(|(i, name, _)| {
            iterations
                .iter()
                .find(|it| it.index == *i)?
                .candidates
                .iter()
                .find(|c| c.record.name == *name)?
                .record
                .gait
        });
        let (table2, code) = match &shown {
            Some((i, name, _)) => {
                let idir = iteration_dir(dir, *i);
                (
                    std::fs::read_to_string(idir.join(EVAL_DIR).join(name).join(TABLE_FILE)).ok(),
                    std::fs::read_to_string(
                        idir.join(DESIGN_DIR)
                            .join(CANDIDATES_DIR)
                            .join(name)
                            .join(SOURCE_FILE),
                    )
                    .ok(),
                )
            }
            None => (None, None),
        };
        let mut videos: Vec<VideoRow> = reference_video(dir).into_iter().collect();
        for it in &iterations {
            let rel = iteration_dir(Path::new(""), it.index).join(EVAL_DIR);
            for c in it.candidates.iter().filter(|c| c.record.evaluated()) {
                let name = &c.record.name;
                let label = format!("iteration {}: {name}", it.index);
                videos.extend(videos_of(
                    dir,
                    &rel.join(name),
                    &label,
                    Some(it.index),
                    name,
                ));
            }
        }
        let shown_video = shown.as_ref().and_then(|(i, name, _)| {
            videos
                .iter()
                .position(|v| v.iteration == Some(*i) && v.name == *name)
        });
        let best_e = iterations
            .iter()
            .filter_map(|i| i.e_train_max_mean().map(|m| m.0))
            .fold(None, |a: Option<f64>, x| Some(a.map_or(x, |a| a.max(x))));
        let mut data = Self {
            dir: dir.to_path_buf(),
            config,
            supervisor: supervisor.clone(),
            template: cfg.as_ref().and_then(|c| c.loop_cfg.template.clone()),
            finished: manifest.finished,
            iterations,
            reference_e_train,
            reference: manifest.reference.clone(),
            reference_curve: curve(&reference),
            stages,
            total_elapsed_s: costs.elapsed(|_| true),
            training_elapsed_s: costs.elapsed(|j| j.stage == JobKind::Train),
            training_iterations,
            fixed_iterations,
            shown,
            shown_gait,
            table2,
            code,
            comparisons: vec![],
            videos,
            shown_video,
        };
        data.comparisons.push(Comparison {
            label: format!("this run ({})", dir.display()),
            supervisor,
            training_elapsed_s: data.training_elapsed_s,
            training_iterations,
            best_e_train: best_e,
        });
        Ok(data)
    }

    /// Adds another run of the same task beside this one (e.g. the same preset with the fixed
    /// training length, to measure what the supervisor saves).
    pub fn compare_with(&mut self, other: &Path) -> Result<(), ReportError> {
        let o = Self::load(other)?;
        let mut c = o.comparisons[0].clone();
        c.label = format!("compared run ({})", other.display());
        self.comparisons.push(c);
        Ok(())
    }

    /// The best E_train of the run (over all iterations and candidates).
    pub fn best_e_train(&self) -> Option<f64> {
        self.comparisons.first().and_then(|c| c.best_e_train)
    }
}

fn stage_rows(costs: &Costs) -> Vec<StageRow> {
    let mut scopes: Vec<Option<usize>> = costs.jobs.iter().map(|j| j.iteration).collect();
    scopes.sort();
    scopes.dedup();
    let mut rows = Vec::new();
    for scope in scopes {
        for stage in JobKind::ALL {
            // `None` is the reference's training, which belongs to no iteration.
            let keep = |j: &StageCost| j.iteration == scope && j.stage == stage;
            let jobs = costs.jobs.iter().filter(|j| keep(j)).count();
            if jobs == 0 {
                continue;
            }
            rows.push(StageRow {
                scope: scope.map_or("reference".into(), |i| format!("iteration {i}")),
                stage,
                jobs,
                elapsed_s: costs.elapsed(keep),
                job_s: costs.total(keep),
            });
        }
    }
    rows
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{LoopConfig, Preset};

    /// A run folder with an empty manifest and the config `anybipe run` writes.
    fn run_folder(name: &str, loop_cfg: LoopConfig) -> PathBuf {
        let dir =
            std::env::temp_dir().join(format!("anybipe-report-{name}-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(
            dir.join(MANIFEST_FILE),
            serde_json::to_vec(&Manifest::default()).unwrap(),
        )
        .unwrap();
        let cfg = RunConfig {
            task: "/tasks/t.toml".into(),
            llm: None,
            loop_cfg,
        };
        std::fs::write(dir.join(CONFIG_FILE), toml::to_string(&cfg).unwrap()).unwrap();
        dir
    }

    #[test]
    fn without_r_ref_the_report_names_the_template_the_loop_started_from() {
        let mut cfg = Preset::Quick.config();
        cfg.reference_first = false;
        let plain = run_folder("plain", cfg.clone());
        let d = ReportData::load(&plain).unwrap();
        assert_eq!(d.first_round_reads(), "none (no R_ref in this run)");
        assert!(
            d.reference_summary().contains("set reference_first = true"),
            "{}",
            d.reference_summary()
        );
        cfg.template = Some("/labs/mine.rs".into());
        let mine = run_folder("template", cfg);
        let d = ReportData::load(&mine).unwrap();
        assert_eq!(
            d.reference_summary(),
            "not trained in this run: the loop started from /labs/mine.rs (`[loop] template`)"
        );
        // The steering table's first row says what the first round read.
        assert_eq!(d.first_round_reads(), "none (no R_ref; it mutates mine.rs)");
        for dir in [plain, mine] {
            std::fs::remove_dir_all(dir).unwrap();
        }
    }
}
