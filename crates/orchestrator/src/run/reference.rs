//! R_ref first: the robot's human-engineered reward trained alone until its policy walks in the
//! twin, evaluated there as the first iteration's teacher and the report's baseline.
use super::{RunError, Runner, Watched, read_json, selection, trained_to};
use crate::costs::JobKind;
use crate::manifest::{CandidateRecord, LOGS_DIR, REFERENCE_DIR, Training};
use anybipe_runfiles::evaluation::{EVALUATION_FILE, Evaluation};
use anybipe_runfiles::{POLICY_FILE, WALKED_FILE};
use anybipe_stages::{ReferenceSpec, RewardSpec, Stage};
use std::path::{Path, PathBuf};
use std::time::Duration;

impl Runner<'_> {
    /// R_ref first: the robot's human-engineered reward (pulled by the user's reference `pi_ref`,
    /// if any) trained alone on all the run's threads, its policy evaluated in the twin with SA
    /// (twin only: R_ref is the baseline, not a candidate for a robot). With
    /// `reference_until_walks` it trains with `anybipe train --until-walks`: a checkpoint every
    /// sixth of R_ref's length runs in the twin and the training stops at the first that walks,
    /// up to half as long again: the first iteration's teacher must walk, and need not train on
    /// once it does. Returns its record and its evaluation's folder (`reference/eval_<iteration>`).
    pub(super) fn reference_stage(
        &mut self,
        pi_ref: Option<&ReferenceSpec>,
    ) -> Result<(CandidateRecord, PathBuf), RunError> {
        let dir = self.out.join(REFERENCE_DIR);
        let length = self.cfg.reference_target();
        let (most, check_every) = if self.cfg.reference_until_walks {
            (length + length / 2, Some((length / 6).max(1)))
        } else {
            (length, None)
        };
        self.train_reference(&dir, most, pi_ref, check_every)?;
        let target = trained_to(&dir);
        let eval = dir.join(format!("eval_{target}"));
        let file = eval.join(EVALUATION_FILE);
        let mut error = None;
        if !file.exists() {
            (self.observer).event(&format!(
                "reference reward: twin evaluation and SA of its policy at iteration {target}"
            ));
            let job = self.eval_job(
                &format!("eval_reference_{target}"),
                &dir.join(POLICY_FILE),
                RewardSpec::Reference,
                &eval,
                &[],
                &self.out.join(LOGS_DIR),
            );
            let what = Watched::stage(None, JobKind::Eval, Some("reference"));
            let (outcome, _) = self.run_one(job, what);
            if !outcome.is_success() {
                error = Some(format!("evaluation failed: {}", outcome.describe()));
            }
        }
        let ev = read_json::<Evaluation>(&file).ok();
        let gait = ev.as_ref().and_then(|e| e.gait());
        let moved = gait.map_or("was not measured in the twin".into(), |g| g.describe());
        let sel = selection(&dir)?;
        let record = CandidateRecord {
            name: "reference".into(),
            category: "reference".into(),
            trained_to: sel.iteration,
            e_train: Some(sel.e_train),
            score: Some(sel.score),
            training: Training::Complete,
            light: ev
                .as_ref()
                .map(Evaluation::light)
                .filter(|_| error.is_none()),
            evaluation_error: error,
            reality: None,
            gait,
        };
        (self.observer).event(&format!(
            "reference reward: iteration {target}, SA {}, it {moved}",
            record.light_text().as_deref().unwrap_or("not evaluated"),
        ));
        // The video of the evaluation the report shows.
        self.render_twin(None, "reference", &eval, &self.out.join(LOGS_DIR));
        Ok((record, eval))
    }

    /// Trains R_ref to `target`, or with `check_every` until its policy walks (nothing when it
    /// is there, or walked: `walked.json`).
    pub(super) fn train_reference(
        &mut self,
        dir: &Path,
        target: usize,
        pi_ref: Option<&ReferenceSpec>,
        check_every: Option<usize>,
    ) -> Result<(), RunError> {
        let from = trained_to(dir);
        if from >= target || dir.join(WALKED_FILE).exists() {
            return Ok(());
        }
        (self.observer).event(&match check_every {
            Some(n) => format!(
                "reference reward: training until its policy walks in the twin (checked every {n} iterations), at most to iteration {target}"
            ),
            None => format!("reference reward: training to iteration {target}"),
        });
        // It trains alone; training is deterministic at any thread count.
        let threads = match self.cfg.reference_threads {
            0 => self.scheduler.capacity().max(1),
            n => n,
        };
        let mut stage = self.train_stage(RewardSpec::Reference, dir, target, pi_ref, threads);
        if let (Stage::Train(a), Some(n)) = (&mut stage, check_every) {
            a.until_walks = true;
            a.walk_check_every = Some(n);
        }
        let what = Watched {
            dir: Some(dir.to_path_buf()),
            from,
            target: Some(target),
            ..Watched::stage(None, JobKind::Train, Some("reference"))
        };
        // One log per stretch: `train_reference`, then `train_reference_to_<target>`.
        let name = match from {
            0 => "train_reference".to_string(),
            _ => format!("train_reference_to_{target}"),
        };
        let mut job = self.job(&name, &stage, threads, &self.out.join(LOGS_DIR));
        job.gpu = true;
        // Its time limit grows with its length against a candidate's.
        let scale = target as f64 / self.cfg.train_iterations as f64;
        job.time_limit = Some(Duration::from_secs_f64(
            self.cfg.time_limit_s as f64 * scale.max(1.0),
        ));
        let (outcome, log) = self.run_one(job, what);
        if !outcome.is_success() {
            return Err(RunError::Stage {
                iteration: 0,
                stage: "the reference reward's training",
                cause: outcome.describe(),
                log,
            });
        }
        Ok(())
    }
}
