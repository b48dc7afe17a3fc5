//! A training run's TensorBoard log read back by PyPI's `tensorboard` (in the venv of
//! `crates/dev/python_env.rs`): rsl_rl's tags, one value per iteration.
#[path = "../../../dev/python_env.rs"]
mod python_env;
use python_env::run_python;

mod common;

#[test]
fn tensorboard_reads_a_training_run_with_rsl_rl_tags() {
    let dir = common::out_dir("tb_run");
    let (_, s) = common::train(
        &dir,
        anybipe_train::TrainOptions {
            stop_after: Some(3),
            ..Default::default()
        },
        Some("sine"),
        "[reference]\nbeta = 0.5\n",
    );
    assert_eq!(s.iterations, 3);
    let script = r#"
import sys, glob
from tensorboard.backend.event_processing import event_accumulator as ea
files = glob.glob(sys.argv[1] + "/events.out.tfevents.*")
acc = ea.EventAccumulator(files[0]); acc.Reload()
tags = set(acc.Tags()["scalars"])
for t in sorted(tags):
    ev = acc.Scalars(t)
    print(t, len(ev), ev[-1].step, ev[-1].value)
"#;
    let out = run_python(script, &[&dir]);
    for tag in [
        "Train/mean_reward",
        "Train/mean_episode_length",
        "Loss/surrogate",
        "Loss/value_function",
        "Loss/learning_rate",
        "Loss/teacher",
        "Policy/mean_noise_std",
        "Perf/total_fps",
        "Perf/collection time",
        "Perf/learning_time",
        "Episode/terrain_level",
    ] {
        let line = out
            .lines()
            .find(|l| l.starts_with(&format!("{tag} ")))
            .unwrap_or_else(|| panic!("{tag} missing from:\n{out}"));
        let parts: Vec<&str> = line[tag.len()..].split_whitespace().collect();
        assert_eq!(parts[0], "3", "{tag}: one value per iteration");
        assert_eq!(parts[1], "3", "{tag}: last step is the last iteration");
        let v: f64 = parts[2].parse().unwrap();
        assert!(v.is_finite(), "{tag} = {v}");
    }
    let teacher: f64 = out
        .lines()
        .find(|l| l.starts_with("Loss/teacher "))
        .unwrap()
        .split_whitespace()
        .last()
        .unwrap()
        .parse()
        .unwrap();
    assert!(teacher > 0.0, "the teacher term is logged: {teacher}");
}
