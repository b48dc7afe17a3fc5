//! `anybipe train --until-walks`: each check runs `anybipe eval` on the checkpoint's policy in a
//! child process (the default twin, the robot's reference reward for the re-measured terms) and
//! reads its `evaluation.json`. A child keeps the twin's MuJoCo world and its failures out of
//! the training process.
use anybipe_runfiles::evaluation::{EVALUATION_FILE, Evaluation};
use anybipe_stages::{EvalArgs, Stage};
use anybipe_train::walk::{WalkCheck, WalkVerdict, eval_dir};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

/// The check of a run of `task` into `out`; prints one line per check.
pub fn twin_check(task: PathBuf, out: PathBuf) -> Box<WalkCheck> {
    Box::new(move |iteration: usize, onnx: &Path| {
        let verdict = check(&task, &out, iteration, onnx);
        println!("walk check at iteration {iteration}: {}", verdict.summary);
        verdict
    })
}

fn check(task: &Path, out: &Path, iteration: usize, onnx: &Path) -> WalkVerdict {
    let dir = eval_dir(out, iteration);
    let failed = |why: String| WalkVerdict {
        walks: false,
        summary: format!("check failed ({why}); training goes on"),
    };
    if let Err(e) = std::fs::create_dir_all(&dir) {
        return failed(format!("creating {}: {e}", dir.display()));
    }
    let mut args = EvalArgs::new(
        Some(onnx.to_path_buf()),
        task.to_path_buf(),
        anybipe_stages::RewardSpec::Reference,
        dir.clone(),
    );
    args.overwrite = true;
    let log_path = dir.join("eval.log");
    let log = match std::fs::File::create(&log_path) {
        Ok(f) => f,
        Err(e) => return failed(format!("creating {}: {e}", log_path.display())),
    };
    let exe = match std::env::current_exe() {
        Ok(p) => p,
        Err(e) => return failed(format!("finding this program: {e}")),
    };
    let status = log.try_clone().and_then(|err| {
        Command::new(exe)
            .args(Stage::Eval(args).to_args())
            .stdin(Stdio::null())
            .stdout(log)
            .stderr(err)
            .status()
    });
    match status {
        Ok(s) if s.success() => {}
        Ok(s) => return failed(format!("the evaluation {s}; see {}", log_path.display())),
        Err(e) => return failed(format!("starting the evaluation: {e}")),
    }
    let file = dir.join(EVALUATION_FILE);
    match anybipe_runfiles::read_json::<Evaluation>(&file) {
        Ok(eval) => verdict(&eval, &file),
        Err(e) => failed(e.to_string()),
    }
}

/// What an evaluation says of walking. A policy that falls before the twin measures forward
/// tracking has no gait, and does not walk: that is a verdict, not a failed check.
fn verdict(eval: &Evaluation, file: &Path) -> WalkVerdict {
    let light = eval.light().name().to_uppercase();
    if let Some(gait) = eval.gait() {
        return WalkVerdict {
            walks: gait.walks(),
            summary: format!("{}; SA {light}", gait.describe()),
        };
    }
    match eval.shortest_twin_run() {
        Some(e) if e.fell => WalkVerdict {
            walks: false,
            summary: format!(
                "does not walk: falls at {:.2} of {:.0} s in the twin, before its forward tracking is measured; SA {light}",
                e.survival_s, e.planned_s
            ),
        },
        _ => WalkVerdict {
            walks: false,
            summary: format!(
                "check failed ({} has no twin run that measured forward tracking); training goes on",
                file.display()
            ),
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_policy_that_falls_before_tracking_is_measured_does_not_walk_and_the_check_says_so() {
        // A real walk check's evaluation (point-foot, iteration 250, no CAPS, seed 3): the
        // robot fell at 0.98 s.
        let mut eval: Evaluation =
            serde_json::from_str(include_str!("fixtures/fell_before_tracking.json")).unwrap();
        assert!(eval.gait().is_none());
        let v = verdict(&eval, Path::new("e.json"));
        assert!(!v.walks);
        assert_eq!(
            v.summary,
            "does not walk: falls at 0.98 of 40 s in the twin, before its forward tracking is measured; SA RED"
        );
        // No twin world at all (reality logs alone) is still a failed check.
        eval.twin.clear();
        let v = verdict(&eval, Path::new("e.json"));
        assert!(
            !v.walks
                && v.summary
                    .starts_with("check failed (e.json has no twin run")
        );
    }
}
