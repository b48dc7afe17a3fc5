//! Module 3 in the loop: the twin evaluation and SA of a selected candidate, and only for one
//! that passed SA in the twin, its real-robot logs (the deployment hook's and the user's).
use super::{Runner, Watched, iteration_dir, read_json, s};
use crate::costs::JobKind;
use crate::scheduler::Job;
use anybipe_runfiles::evaluation::{EVALUATION_FILE, Evaluation, Light};
use anybipe_runfiles::video::{TWIN_VIDEO_FILE, info_path};
use anybipe_stages::{EvalArgs, RenderArgs, RewardSpec, Stage};
use std::path::{Path, PathBuf};

/// What the evaluation stage found for one candidate.
#[derive(Debug, Default)]
pub(super) struct Evaluated {
    /// SA's light, when the evaluation ran.
    pub(super) light: Option<Light>,
    /// Why there is none although the evaluation was to run.
    pub(super) error: Option<String>,
    /// What happened in reality (logs evaluated, or why there are none).
    pub(super) reality: Option<String>,
}

impl Evaluated {
    pub(super) fn light(light: Light, reality: Option<String>) -> Self {
        Self {
            light: Some(light),
            error: None,
            reality,
        }
    }
}

impl Runner<'_> {
    /// The real-robot logs of a candidate that passed SA in the twin: the deployment hook's log
    /// (the hook runs once; its log is kept) and the logs in `<reality_logs>/iter_<i>/<name>/`,
    /// with why the hook gave none when it was configured and failed.
    pub(super) fn reality_logs(
        &mut self,
        i: usize,
        name: &str,
        policy: &Path,
        eval: &Path,
        logs: &Path,
    ) -> (Vec<PathBuf>, Option<String>) {
        let mut found = Vec::new();
        let mut problem = None;
        if let Some(hook) = self.cfg.deploy_hook.clone() {
            let log = eval.join("reality").join("deploy.mcap");
            if !log.exists() {
                (self.observer).event(&format!(
                    "iteration {i}: deployment hook for {name} (passed SA in the twin)"
                ));
                let mut job =
                    self.job_with_args(&format!("deploy_{name}"), vec!["-c".into(), hook], 1, logs);
                job.program = PathBuf::from("/bin/sh");
                // The user's own command: it gets the user's environment (ROS, robot set-up).
                job.inherit_env = true;
                job.env = vec![
                    ("ANYBIPE_POLICY".into(), s(policy)),
                    ("ANYBIPE_TASK".into(), s(&self.task)),
                    ("ANYBIPE_ITERATION".into(), i.to_string()),
                    ("ANYBIPE_CANDIDATE".into(), name.to_string()),
                    ("ANYBIPE_LOG".into(), s(&log)),
                    // The twin's verdict on this policy: `anybipe deploy --evaluation` checks it.
                    ("ANYBIPE_EVALUATION".into(), s(eval)),
                ];
                let _ = std::fs::create_dir_all(eval.join("reality"));
                let (outcome, stderr) =
                    self.run_one(job, Watched::stage(Some(i), JobKind::Deploy, Some(name)));
                if !outcome.is_success() {
                    problem = Some(format!(
                        "deployment hook {} (log: {})",
                        outcome.describe(),
                        stderr.display()
                    ));
                } else if !log.exists() {
                    problem = Some(format!(
                        "the deployment hook wrote no log at {}",
                        log.display()
                    ));
                }
            }
            if log.exists() {
                found.push(log);
            }
        }
        if let Some(reality) = &self.cfg.reality_logs {
            let dir = iteration_dir(reality, i).join(name);
            let mut in_dir: Vec<PathBuf> = std::fs::read_dir(&dir)
                .into_iter()
                .flatten()
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| p.extension().is_some_and(|x| x == "mcap"))
                .collect();
            in_dir.sort();
            found.extend(in_dir);
        }
        (found, problem)
    }

    /// `anybipe eval` of a candidate's policy into `out`, with real-robot logs when given.
    pub(super) fn eval_job(
        &self,
        job: &str,
        policy: &Path,
        reward: RewardSpec,
        out: &Path,
        logs: &[PathBuf],
        log_dir: &Path,
    ) -> Job {
        let mut a = EvalArgs::new(
            Some(policy.to_path_buf()),
            self.task.clone(),
            reward,
            out.to_path_buf(),
        );
        a.logs = logs.to_vec();
        a.overwrite = true;
        self.job(job, &Stage::Eval(a), 1, log_dir)
    }

    /// The video of an evaluated policy's flat-ground twin run (`<eval>/twin_flat.webm`) for the
    /// report (through `render_video`).
    pub(super) fn render_twin(&mut self, i: Option<usize>, name: &str, eval: &Path, logs: &Path) {
        let log = eval.join("twin_flat.mcap");
        let video = eval.join(TWIN_VIDEO_FILE);
        self.render_video(i, name, &format!("render_{name}"), &log, &video, logs);
    }

    /// The videos of a candidate's real-robot logs, `<eval>/reality/<log name>.webm`.
    fn render_reality(
        &mut self,
        i: usize,
        name: &str,
        found: &[PathBuf],
        eval: &Path,
        logs: &Path,
    ) {
        for log in found {
            let stem = log
                .file_stem()
                .map_or("log".into(), |s| s.to_string_lossy().into_owned());
            let video = eval.join("reality").join(format!("{stem}.webm"));
            let job = format!("render_{name}_reality_{stem}");
            self.render_video(Some(i), name, &job, log, &video, logs);
        }
    }

    /// Renders `log` to `video` in a job of its own (skipped when the video's record exists, the
    /// log does not, or with `videos = false`). A failure is told and costs the report that video
    /// only.
    fn render_video(
        &mut self,
        i: Option<usize>,
        name: &str,
        job: &str,
        log: &Path,
        video: &Path,
        logs: &Path,
    ) {
        if !self.cfg.videos || !log.is_file() || info_path(video).is_file() {
            return;
        }
        let args = RenderArgs::new(
            log.to_path_buf(),
            self.task.clone(),
            Some(video.to_path_buf()),
        );
        let job = self.job(job, &Stage::Render(args), 1, logs);
        let (outcome, stderr) = self.run_one(job, Watched::stage(i, JobKind::Render, Some(name)));
        if !outcome.is_success() {
            let why = std::fs::read_to_string(&stderr)
                .map(|t| root_cause(&t))
                .unwrap_or_default();
            (self.observer).event(&format!(
                "no video of {}: the render job {} {why} (log: {})",
                log.display(),
                outcome.describe(),
                stderr.display()
            ));
        }
    }

    /// Twin evaluation and SA of one selected candidate (skipped when its evaluation exists),
    /// then, if it passed SA's base level, its reality logs.
    pub(super) fn evaluate(
        &mut self,
        i: usize,
        name: &str,
        policy: &Path,
        reward: &Path,
        e: &Path,
        logs: &Path,
    ) -> Evaluated {
        let reward = RewardSpec::File(reward.to_path_buf());
        let file = e.join(EVALUATION_FILE);
        if !file.exists() && policy.exists() {
            (self.observer).event(&format!("iteration {i}: twin evaluation and SA of {name}"));
            let job = self.eval_job(
                &format!("eval_{name}"),
                policy,
                reward.clone(),
                e,
                &[],
                logs,
            );
            let (outcome, _) =
                self.run_one(job, Watched::stage(Some(i), JobKind::Eval, Some(name)));
            if !outcome.is_success() {
                return Evaluated {
                    error: Some(format!("evaluation failed: {}", outcome.describe())),
                    ..Evaluated::default()
                };
            }
        }
        let Ok(ev) = read_json::<Evaluation>(&file) else {
            return Evaluated::default();
        };
        let twin_light = ev.light();
        if !twin_light.deployable() {
            let why = "not deployed: failed SA in the twin".to_string();
            return Evaluated::light(twin_light, Some(why));
        }
        if !ev.reality.is_empty() {
            let n = ev.reality.len();
            let done = format!("{n} real-robot log(s) evaluated");
            return Evaluated::light(twin_light, Some(done));
        }
        // Only what passed SA in the twin may go to a robot.
        let (found, mut problem) = self.reality_logs(i, name, policy, e, logs);
        if !found.is_empty() {
            (self.observer).event(&format!(
                "iteration {i}: reality evaluation of {name} ({} logs)",
                found.len()
            ));
            let job = self.eval_job(&format!("reality_{name}"), policy, reward, e, &found, logs);
            let (outcome, log) =
                self.run_one(job, Watched::stage(Some(i), JobKind::Eval, Some(name)));
            if !outcome.is_success() {
                problem = Some(format!(
                    "reality evaluation {} (log: {})",
                    outcome.describe(),
                    log.display()
                ));
            }
            self.render_reality(i, name, &found, e, logs);
        }
        match read_json::<Evaluation>(&file) {
            Ok(ev) if !ev.reality.is_empty() => Evaluated::light(
                ev.light(),
                Some(format!("{} real-robot log(s) evaluated", ev.reality.len())),
            ),
            _ => Evaluated::light(twin_light, problem),
        }
    }
}

/// The root cause in a stage's stderr: the last line of the error before any backtrace (a
/// process run with `RUST_BACKTRACE` ends its stderr with one, whose last line says nothing).
fn root_cause(stderr: &str) -> String {
    let error = stderr.split("\nStack backtrace:").next().unwrap_or(stderr);
    error
        .lines()
        .rev()
        .map(str::trim)
        .find(|l| !l.is_empty())
        .unwrap_or_default()
        .to_string()
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_root_cause_is_the_errors_last_line_not_the_backtraces() {
        let stderr = "Error: rendering a.mcap\n\nCaused by:\n    `ffmpeg` was not found: install ffmpeg\n\nStack backtrace:\n   0: main\n  20: _start\n";
        assert_eq!(
            super::root_cause(stderr),
            "`ffmpeg` was not found: install ffmpeg"
        );
        assert_eq!(super::root_cause("Error: no model\n"), "Error: no model");
        assert_eq!(super::root_cause(""), "");
    }
}
