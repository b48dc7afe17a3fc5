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
    let eval: Evaluation = match anybipe_runfiles::read_json(&file) {
        Ok(e) => e,
        Err(e) => return failed(e.to_string()),
    };
    match eval.gait() {
        Some(gait) => WalkVerdict {
            walks: gait.walks(),
            summary: format!(
                "{}; SA {}",
                gait.describe(),
                eval.light().name().to_uppercase()
            ),
        },
        None => failed(format!("{} has no twin run", file.display())),
    }
}
