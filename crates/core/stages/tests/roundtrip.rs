//! Every stage's arguments survive the trip through the command line: what the loop builds is
//! what the stage parses (property tests over the value space, and the loop's own shapes).
use anybipe_stages::{
    DesignArgs, EvalArgs, ReferenceSpec, RenderArgs, RewardSpec, Stage, TrainArgs,
};
use clap::Parser;
use proptest::prelude::*;
use std::path::PathBuf;

/// The command line as the `anybipe` binary sees it (its other subcommands aside).
#[derive(Parser, Debug)]
struct Cli {
    #[command(subcommand)]
    stage: Stage,
}

fn parse(stage: &Stage) -> Stage {
    let mut line = vec!["anybipe".to_string()];
    line.extend(stage.to_args());
    match Cli::try_parse_from(&line) {
        Ok(cli) => cli.stage,
        Err(e) => panic!("{line:?} does not parse: {e}"),
    }
}

fn path() -> impl Strategy<Value = PathBuf> {
    "(/|-)?[a-zA-Z0-9_. -]{1,12}(/[a-zA-Z0-9_.=-]{1,8}){0,3}".prop_map(PathBuf::from)
}

fn text() -> impl Strategy<Value = String> {
    "[a-zA-Z0-9_:./= -]{0,16}"
}

fn reward() -> impl Strategy<Value = RewardSpec> {
    prop_oneof![
        Just(RewardSpec::Reference),
        "(/|-)?([a-zA-Z0-9_ -]{1,8}/){0,3}[a-zA-Z0-9_ -]{1,8}[.]rs"
            .prop_map(|p| RewardSpec::File(PathBuf::from(p))),
    ]
}

fn reference() -> impl Strategy<Value = ReferenceSpec> {
    prop_oneof![
        Just(ReferenceSpec::Sine),
        Just(ReferenceSpec::Pd),
        path().prop_map(ReferenceSpec::Onnx),
        path().prop_map(ReferenceSpec::Checkpoint),
    ]
}

fn train() -> impl Strategy<Value = TrainArgs> {
    (
        (
            path(),
            reward(),
            proptest::option::of(reference()),
            path(),
            any::<bool>(),
        ),
        (
            proptest::option::of(any::<usize>()),
            proptest::option::of(any::<usize>()),
            proptest::option::of(any::<usize>()),
            proptest::option::of(any::<u64>()),
        ),
        (
            proptest::option::of(-1e6f32..1e6),
            proptest::option::of(any::<u64>()),
            any::<u64>(),
            any::<bool>(),
            proptest::option::of(any::<usize>()),
            proptest::option::of(0.0f32..10.0),
        ),
    )
        .prop_map(
            |(
                (task, reward, reference, out, resume),
                (it, envs, threads, seed),
                (u, cpu, mem, walks, every, smooth),
            )| {
                TrainArgs {
                    task,
                    reward,
                    reference,
                    out,
                    resume,
                    iterations: it,
                    envs,
                    threads,
                    seed,
                    until_success: u,
                    until_walks: walks,
                    walk_check_every: every,
                    smoothness: smooth,
                    cpu_limit: cpu,
                    memory_limit_gib: mem,
                }
            },
        )
}

/// The design arguments clap accepts: `--previous` with `--trained` and `--best`, the later
/// iteration's flags only with it, `--reference-run` only without it.
fn design() -> impl Strategy<Value = DesignArgs> {
    (
        (
            path(),
            path(),
            proptest::option::of(text()),
            proptest::option::of(text()),
        ),
        (
            proptest::option::of(any::<usize>()),
            proptest::option::of(-10.0f64..10.0),
            proptest::option::of(any::<u32>()),
            proptest::option::of(0.0f64..1e4),
            any::<usize>(),
            any::<u64>(),
        ),
        (
            0..3u8,
            path(),
            path(),
            text(),
            proptest::option::of(path()),
            proptest::option::of(path()),
            proptest::option::of(path()),
        ),
    )
        .prop_map(
            |(
                (task, out, llm, base_url),
                (k, temperature, max_tokens, timeout, repairs, seed),
                (mode, a, b, best, evaluation, failures, template),
            )| {
                let mut d = DesignArgs {
                    task,
                    out,
                    llm,
                    base_url,
                    k,
                    temperature,
                    max_tokens,
                    timeout,
                    repairs,
                    seed,
                    evaluation,
                    ..DesignArgs::new(PathBuf::new(), PathBuf::new())
                };
                match mode {
                    0 => {}
                    1 => {
                        d.previous = Some(a);
                        d.trained = Some(b);
                        d.best = Some(best);
                        d.training_failures = failures;
                    }
                    _ => d.reference_run = Some(a),
                }
                // A template of the user's starts a loop: not with R_ref's run.
                if d.reference_run.is_none() {
                    d.template = template;
                }
                d
            },
        )
}

fn eval() -> impl Strategy<Value = EvalArgs> {
    (
        (
            proptest::option::of(path()),
            path(),
            reward(),
            proptest::collection::vec(path(), 0..3),
        ),
        (
            proptest::option::of(path()),
            proptest::option::of(text()),
            path(),
            any::<bool>(),
            any::<bool>(),
            any::<bool>(),
        ),
    )
        .prop_map(
            |((policy, task, reward, logs), (training, terrains, out, sweep, overwrite, video))| {
                // clap's own rules: a sweep needs a policy and no logs, and makes no video.
                let sweep = sweep && policy.is_some() && logs.is_empty();
                let video = video && !sweep;
                EvalArgs {
                    policy,
                    task,
                    reward,
                    logs,
                    training,
                    terrains,
                    out,
                    sweep,
                    overwrite,
                    video,
                }
            },
        )
}

fn render() -> impl Strategy<Value = RenderArgs> {
    (
        path(),
        path(),
        proptest::option::of(path()),
        (1u32..4096, 1u32..4096),
        (0.1f64..240.0, 0.0f64..1e3, 0.1f64..1e3),
    )
        .prop_map(
            |(log, task, out, (width, height), (fps, start, seconds))| RenderArgs {
                log,
                task,
                out,
                width,
                height,
                fps,
                start,
                seconds,
            },
        )
}

proptest! {
    #[test]
    fn train_arguments_parse_back(a in train()) {
        let s = Stage::Train(a);
        prop_assert_eq!(parse(&s), s);
    }

    #[test]
    fn design_arguments_parse_back(a in design()) {
        let s = Stage::Design(a);
        prop_assert_eq!(parse(&s), s);
    }

    #[test]
    fn eval_arguments_parse_back(a in eval()) {
        let s = Stage::Eval(a);
        prop_assert_eq!(parse(&s), s);
    }

    #[test]
    fn render_arguments_parse_back(a in render()) {
        let s = Stage::Render(a);
        prop_assert_eq!(parse(&s), s);
    }
}

#[test]
fn the_defaults_are_the_command_lines_defaults() {
    // A value built with `new` is what the bare subcommand parses to.
    let bare = |words: &[&str]| {
        let mut line = vec!["anybipe"];
        line.extend(words);
        Cli::try_parse_from(line).expect("parses").stage
    };
    let train = TrainArgs::new(
        "tasks/pointfoot_flat.toml".into(),
        RewardSpec::Reference,
        "runs/train".into(),
    );
    assert_eq!(bare(&["train"]), Stage::Train(train));
    let design = DesignArgs::new("tasks/pointfoot_flat.toml".into(), "runs/design".into());
    assert_eq!(bare(&["design"]), Stage::Design(design));
    let eval = EvalArgs::new(
        None,
        "tasks/pointfoot_flat.toml".into(),
        RewardSpec::Reference,
        "runs/eval".into(),
    );
    assert_eq!(bare(&["eval"]), Stage::Eval(eval));
    let render = RenderArgs::new("a.mcap".into(), "tasks/pointfoot_flat.toml".into(), None);
    assert_eq!(bare(&["render", "a.mcap"]), Stage::Render(render));
}

#[test]
fn flags_the_loop_does_not_set_are_not_written() {
    let t = TrainArgs::new("t.toml".into(), RewardSpec::File("r.rs".into()), "o".into());
    let line = Stage::Train(t).to_args();
    assert_eq!(
        line,
        [
            "train",
            "--task=t.toml",
            "--reward=r.rs",
            "--out=o",
            "--memory-limit-gib=64"
        ]
    );
}
