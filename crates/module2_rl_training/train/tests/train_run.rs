//! Training runs on real MuJoCo: reproducibility, resume, export, reference policies, teacher term.
mod common;

use anybipe_policy::OnnxPolicy;
use anybipe_sim::TaskConfig;
use anybipe_stages::ReferenceSpec;
use anybipe_train::reference::{ReferencePolicy, from_spec};
use anybipe_train::{TrainConfig, TrainOptions, Trainer};
use common::*;

fn parse(spec: &str) -> ReferenceSpec {
    spec.parse().unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn one_thread_and_a_fixed_seed_reproduce_a_run_bit_for_bit() {
    let (a, _) = train(&out_dir("repro_a"), TrainOptions::default(), None, "");
    let (b, _) = train(&out_dir("repro_b"), TrainOptions::default(), None, "");
    assert_eq!(a.ac.params, b.ac.params);
    let (c, _) = train(
        &out_dir("repro_c"),
        TrainOptions::default(),
        None,
        "seed = 2\n",
    );
    assert_ne!(a.ac.params, c.ac.params, "another seed trains differently");
}

#[test]
fn two_threads_train_exactly_what_one_thread_trains() {
    // The env steps deterministically at any thread count, and at 2+ threads the actor and the
    // critic run side by side, each computing what one thread computes: the runs must agree.
    let (one, _) = train_on(&out_dir("threads_1"), TrainOptions::default(), None, "", 1);
    let (two, _) = train_on(&out_dir("threads_2"), TrainOptions::default(), None, "", 2);
    assert_eq!(two.env.threads(), 2);
    assert_eq!(one.ac.params, two.ac.params);
}

#[test]
fn symmetry_augmentation_is_reproducible_at_any_thread_count_and_names_its_pairs() {
    let sym = "[algorithm.symmetry_cfg]\nuse_data_augmentation = true\n";
    let (one, _) = train_on(&out_dir("sym_1"), TrainOptions::default(), None, sym, 1);
    let (two, _) = train_on(&out_dir("sym_2"), TrainOptions::default(), None, sym, 2);
    assert_eq!(one.ac.params, two.ac.params);
    let (plain, _) = train(&out_dir("sym_off"), TrainOptions::default(), None, "");
    assert_ne!(
        one.ac.params, plain.ac.params,
        "the mirror images change the update"
    );
    let said = one.describe();
    assert!(
        said.contains(
            "mirror pairs: abad_L_joint <-> abad_R_joint (-), hip_L_joint <-> hip_R_joint (+)"
        ),
        "{said}"
    );
    assert!(!plain.describe().contains("mirror"));
}

#[test]
fn a_resumed_run_ends_exactly_where_an_uninterrupted_one_does() {
    let (whole, s) = train(&out_dir("whole"), TrainOptions::default(), None, "");
    assert_eq!(s.iterations, 4);
    let dir = out_dir("resumed");
    let (half, s) = train(
        &dir,
        TrainOptions {
            stop_after: Some(2),
            ..Default::default()
        },
        None,
        "",
    );
    assert_eq!((s.iterations, half.iteration()), (2, 2));
    assert!(dir.join("model_2.ckpt").exists());
    let (resumed, s) = train(
        &dir,
        TrainOptions {
            resume: true,
            ..Default::default()
        },
        None,
        "",
    );
    assert_eq!(s.iterations, 2, "resumed after iteration 2");
    assert_eq!(
        resumed.ac.params, whole.ac.params,
        "bit-identical to the uninterrupted run"
    );
    assert!(dir.join("model_4.ckpt").exists() && dir.join("policy.onnx").exists());
    // The reward reflection (sampled at iterations 1..=4 of this 4-iteration run, where episodes
    // had ended: none has after the first) survives the resume.
    let its: Vec<usize> = whole
        .reflection()
        .samples
        .iter()
        .map(|s| s.iteration)
        .collect();
    assert_eq!(its, [2, 3, 4]);
    assert_eq!(
        whole.reflection().samples[0].terms.len(),
        whole.env.term_names().len()
    );
    assert_eq!(resumed.reflection(), whole.reflection());
    let file: anybipe_rewards::reflection::Reflection = serde_json::from_slice(
        &std::fs::read(dir.join(anybipe_runfiles::REFLECTION_FILE)).unwrap(),
    )
    .unwrap();
    assert_eq!(&file, whole.reflection());
    // A new run into a folder that holds one is refused, so nothing is overwritten.
    let again = Trainer::new(
        small_env(""),
        reward(),
        None,
        TrainOptions {
            out_dir: dir.clone(),
            ..Default::default()
        },
    );
    let err = again.err().expect("refused").to_string();
    assert!(
        err.contains("already holds a run") && err.contains("--resume"),
        "{err}"
    );
}

#[test]
fn the_exported_onnx_policy_matches_our_forward_pass() {
    let dir = out_dir("export");
    let (t, s) = train(
        &dir,
        TrainOptions {
            stop_after: Some(1),
            ..Default::default()
        },
        None,
        "",
    );
    let onnx = OnnxPolicy::load(s.onnx.as_ref().unwrap()).unwrap();
    assert_eq!((onnx.input_name(), onnx.output_name()), ("obs", "actions"));
    assert_eq!(onnx.obs_names().unwrap(), t.env.layout().policy);
    let obs = t.env.output().obs.to_vec();
    let ours = t.act_mean(&obs, 8);
    for batch in [1usize, 8] {
        let mut out = Vec::new();
        onnx.run(&obs[..batch * 30], batch, &mut out).unwrap();
        for (a, b) in out.iter().zip(&ours) {
            assert!(
                (a - b).abs() <= 1e-5 * (1.0 + b.abs()),
                "onnx {a} vs ours {b}"
            );
        }
    }
}

#[test]
fn every_reference_kind_acts_on_the_batch() {
    let env = small_env("");
    let cfg = TrainConfig::default().reference;
    let ckpt_dir = out_dir("ref_ckpt");
    let (_, s) = train(
        &ckpt_dir,
        TrainOptions {
            stop_after: Some(1),
            ..Default::default()
        },
        None,
        "",
    );
    let foreign = repo().join("crates/core/policy/tests/fixtures/foreign_policy.onnx");
    let specs = [
        "pd".to_string(),
        "sine".to_string(),
        format!("checkpoint:{}", s.checkpoint.unwrap().display()),
        format!("onnx:{}", s.onnx.unwrap().display()),
        format!("onnx:{}", foreign.display()),
    ];
    let obs = env.output().obs.to_vec();
    for spec in &specs {
        let mut r: Box<dyn ReferencePolicy> =
            from_spec(&parse(spec), &env, &cfg).unwrap_or_else(|e| panic!("{spec}: {e}"));
        let mut out = vec![f32::NAN; 8 * 6];
        r.act(&env, &obs, &mut out).unwrap();
        assert!(out.iter().all(|x| x.is_finite()), "{spec}: {out:?}");
    }
    // A foreign ONNX file reading a reordered subset of our observation, declared by name.
    let names: Vec<String> = env.layout().policy.iter().rev().cloned().collect();
    let mut cfg2 = cfg.clone();
    cfg2.obs_names = names.clone();
    let mut r = from_spec(&ReferenceSpec::Onnx(foreign.clone()), &env, &cfg2).unwrap();
    let mut reversed_out = vec![0.0; 48];
    r.act(&env, &obs, &mut reversed_out).unwrap();
    let mut plain_out = vec![0.0; 48];
    from_spec(&ReferenceSpec::Onnx(foreign.clone()), &env, &cfg)
        .unwrap()
        .act(&env, &obs, &mut plain_out)
        .unwrap();
    assert_ne!(
        reversed_out, plain_out,
        "the declared order reaches the ONNX input"
    );
    // Unknown names and wrong sizes are refused with a message that names them.
    cfg2.obs_names[0] = "no_such_entry".into();
    let err = from_spec(&ReferenceSpec::Onnx(foreign.clone()), &env, &cfg2)
        .err()
        .unwrap()
        .to_string();
    assert!(err.contains("no_such_entry"), "{err}");
    cfg2.obs_names.truncate(5);
    let err = from_spec(&ReferenceSpec::Onnx(foreign.clone()), &env, &cfg2)
        .err()
        .unwrap()
        .to_string();
    assert!(
        err.contains("30 entries") && err.contains("5 observation names"),
        "{err}"
    );
    assert!("mpc".parse::<ReferenceSpec>().is_err());
}

#[test]
fn the_pd_balance_controller_steps_toward_the_fall() {
    let mut env = small_env("");
    let cfg = TrainConfig::default().reference;
    let mut pd = from_spec(&ReferenceSpec::Pd, &env, &cfg).unwrap();
    // Let the robot topple a little under zero actions, then compare the hip command with the pitch.
    for _ in 0..10 {
        env.step(&[0.0; 48]);
    }
    let obs = env.output().obs.to_vec();
    let mut out = vec![0.0; 48];
    pd.act(&env, &obs, &mut out).unwrap();
    let hip = env
        .robot()
        .joints
        .iter()
        .position(|j| j.name == "hip_L_joint")
        .unwrap();
    let mut checked = 0;
    for e in 0..8 {
        let pitch = env.state(e).base_euler[1];
        let cmd = out[e * 6 + hip];
        if pitch.abs() > 0.05 {
            checked += 1;
            assert!(
                cmd * pitch < 0.0,
                "env {e}: pitch {pitch} needs a hip command against it, got {cmd}"
            );
        }
    }
    assert!(
        checked > 0,
        "no env tilted past 0.05 rad: nothing was checked"
    );
}

#[test]
fn the_teacher_term_pulls_the_policy_to_the_reference() {
    let extra = "[reference]\nbeta = 5.0\n";
    let dir = out_dir("teacher");
    let (with, s) = train(&dir, TrainOptions::default(), Some("sine"), extra);
    assert!(s.final_log.losses.teacher.is_finite() && s.final_log.beta == 5.0);
    let (without, _) = train(&out_dir("no_teacher"), TrainOptions::default(), None, "");
    // Distance of the mean action to the sine gait's action on the same observations.
    let env = small_env("");
    let obs = env.output().obs.to_vec();
    let mut sine = from_spec(
        &ReferenceSpec::Sine,
        &env,
        &TrainConfig::default().reference,
    )
    .unwrap();
    let mut target = vec![0.0; 48];
    sine.act(&env, &obs, &mut target).unwrap();
    let dist = |t: &Trainer| {
        t.act_mean(&obs, 8)
            .iter()
            .zip(&target)
            .map(|(a, b)| (a - b) * (a - b))
            .sum::<f32>()
    };
    assert!(
        dist(&with) < dist(&without),
        "teacher {} vs none {}",
        dist(&with),
        dist(&without)
    );
    // The NLL form shrinks the std instead of inflating it.
    assert!(
        with.ac.mean_std() < without.ac.mean_std(),
        "std with teacher {} vs without {}",
        with.ac.mean_std(),
        without.ac.mean_std()
    );
}

#[test]
fn unknown_train_keys_are_errors_that_name_the_task_file() {
    let path = repo().join("tasks/pointfoot_flat.toml");
    let mut doc: toml::Table = std::fs::read_to_string(&path).unwrap().parse().unwrap();
    doc.get_mut("train")
        .and_then(|t| t.as_table_mut())
        .unwrap()
        .insert("num_step_per_env".into(), 3.into());
    let (t, _) = TaskConfig::from_str(&path, &toml::to_string(&doc).unwrap()).unwrap();
    let err = TrainConfig::from_task(&t.path, t.train.as_ref())
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("pointfoot_flat.toml")
            && err.contains("num_step_per_env")
            && err.contains("[train]"),
        "{err}"
    );
}

#[test]
fn a_walk_check_stops_the_run_at_the_first_policy_that_walks_and_keeps_that_policy() {
    let dir = out_dir("until_walks");
    let asked = std::sync::Arc::new(std::sync::Mutex::new(Vec::new()));
    let seen = asked.clone();
    let mut t = Trainer::new(
        small_env(""),
        reward(),
        None,
        TrainOptions {
            out_dir: dir.clone(),
            max_iterations: Some(9),
            walk_check_every: Some(3),
            ..Default::default()
        },
    )
    .unwrap();
    // The check the binary runs is a child `anybipe eval` (tested in the CLI's tests); here it
    // answers by iteration, to pin down when the trainer asks and what it keeps.
    t.set_walk_check(Box::new(move |it, onnx: &std::path::Path| {
        seen.lock().unwrap().push((it, onnx.to_path_buf()));
        anybipe_train::walk::WalkVerdict {
            walks: it == 6,
            summary: format!("answer at {it}"),
        }
    }));
    let s = t.run(&mut |_| {}).unwrap();
    let asked = asked.lock().unwrap().clone();
    assert_eq!(
        asked.iter().map(|(it, _)| *it).collect::<Vec<_>>(),
        [3, 6],
        "checked every 3 iterations until one walked"
    );
    assert_eq!(s.early_stop, Some(anybipe_train::EarlyStop::Walks));
    let walked = s.walked.clone().unwrap();
    assert_eq!(
        (walked.iteration, walked.summary.as_str()),
        (6, "answer at 6")
    );
    assert_eq!(walked.env_steps, 6 * 8 * 8);
    assert!(walked.train_seconds > 0.0 && s.walk_check_s >= 0.0);
    // walked.json tells a repeated or resumed stage that this run is done.
    let file: anybipe_runfiles::Walked =
        serde_json::from_slice(&std::fs::read(dir.join(anybipe_runfiles::WALKED_FILE)).unwrap())
            .unwrap();
    assert_eq!(file, walked);
    // The checked policy is the run's policy, and its checkpoint was saved (save_interval is 2,
    // so iteration 3 was saved only because it was checked).
    assert_eq!(
        std::fs::read(&asked[1].1).unwrap(),
        std::fs::read(dir.join("policy.onnx")).unwrap()
    );
    assert_eq!(asked[1].1, anybipe_train::walk::policy_path(&dir, 6));
    for it in [3, 6] {
        assert!(dir.join(format!("model_{it}.ckpt")).exists(), "model_{it}");
    }
    assert!(
        !dir.join("model_8.ckpt").exists(),
        "it went on past the walking policy"
    );
}
