//! Export and inference together: what is exported runs as the actor it came from.
use crate::export::{actor_model, node};
use crate::*;
use anybipe_rng::Rng;
use prost::Message;
use std::path::PathBuf;
use tract_onnx::pb;

#[path = "../tests/common/actor.rs"]
mod actor;
use actor::Actor;

fn temp_path(name: &str) -> PathBuf {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap()
        .as_nanos();
    std::env::temp_dir()
        .join(format!("anybipe-onnx-{}-{nanos}", std::process::id()))
        .join(name)
}

fn check_against_reference(actor: &Actor, policy: &OnnxPolicy, batch: usize, seed: u64) {
    let n = actor.sizes[0];
    let m = *actor.sizes.last().unwrap();
    let mut rng = Rng::new(seed, 0);
    let obs = rng.uniform_vec(batch * n, -3.0, 3.0);
    let mut out = vec![123.0; 5];
    policy.run(&obs, batch, &mut out).unwrap();
    assert_eq!(out.len(), batch * m);
    for r in 0..batch {
        let want = actor.forward(&obs[r * n..(r + 1) * n]);
        for j in 0..m {
            let got = out[r * m + j];
            assert!(
                (got - want[j]).abs() <= 1e-5 * (1.0 + want[j].abs()),
                "{:?} batch {batch} row {r} col {j}: tract {got}, reference {}",
                actor.activation,
                want[j]
            );
        }
    }
}

fn roundtrip(activation: OnnxActivation, clip: Option<f32>, seed: u64) {
    let actor = Actor::random(&[6, 8, 8, 3], activation, clip, seed);
    let path = temp_path("actor.onnx");
    export_actor(&path, &actor.export()).unwrap();
    let policy = OnnxPolicy::load(&path).unwrap();
    assert_eq!(policy.input_size(), 6);
    assert_eq!(policy.output_size(), 3);
    assert_eq!(policy.input_name(), "obs");
    assert_eq!(policy.output_name(), "actions");
    assert_eq!(policy.fixed_batch(), None, "the batch should stay symbolic");
    assert_eq!(policy.obs_names().unwrap(), actor.names);
    for (batch, s) in [(1, 1), (37, 2), (1, 3), (5, 4)] {
        check_against_reference(&actor, &policy, batch, seed * 10 + s);
    }
    std::fs::remove_dir_all(path.parent().unwrap()).unwrap();
}

#[test]
fn elu_actor_roundtrip() {
    roundtrip(OnnxActivation::Elu, None, 1);
}

#[test]
fn tanh_actor_roundtrip() {
    roundtrip(OnnxActivation::Tanh, None, 2);
}

#[test]
fn relu_actor_roundtrip() {
    roundtrip(OnnxActivation::Relu, None, 3);
}

#[test]
fn clipped_actor_roundtrip() {
    roundtrip(OnnxActivation::Elu, Some(0.8), 4);
}

#[test]
fn single_layer_without_normaliser() {
    let mut actor = Actor::random(&[4, 2], OnnxActivation::Elu, None, 5);
    actor.names.clear();
    let path = temp_path("linear.onnx");
    let mut export = actor.export();
    export.obs_mean = &[];
    export.obs_std = &[];
    export_actor(&path, &export).unwrap();
    let policy = OnnxPolicy::load(&path).unwrap();
    assert_eq!(policy.obs_names(), None);
    let obs = [0.5f32, -1.0, 2.0, 0.25];
    let mut out = Vec::new();
    policy.run(&obs, 1, &mut out).unwrap();
    for (j, got) in out.iter().enumerate() {
        let mut want = actor.params[8 + j];
        for (i, x) in obs.iter().enumerate() {
            want += x * actor.params[i * 2 + j];
        }
        assert!((got - want).abs() < 1e-5, "{got} vs {want}");
    }
    std::fs::remove_dir_all(path.parent().unwrap()).unwrap();
}

#[test]
fn export_rejects_inconsistent_actors() {
    let actor = Actor::random(&[6, 8, 3], OnnxActivation::Tanh, None, 6);
    let path = temp_path("bad.onnx");
    let mut e = actor.export();
    e.params = &actor.params[1..];
    let err = export_actor(&path, &e).unwrap_err().to_string();
    assert!(
        err.contains("parameters") && err.contains("bad.onnx"),
        "{err}"
    );
    let mut e = actor.export();
    e.obs_std = &actor.std[1..];
    assert!(export_actor(&path, &e).is_err());
    let names: Vec<String> = (0..6).map(|i| format!("a,{i}")).collect();
    let mut e = actor.export();
    e.input_names_doc = &names;
    assert!(
        export_actor(&path, &e)
            .unwrap_err()
            .to_string()
            .contains("comma")
    );
    let mut e = actor.export();
    e.obs_clip = Some(-1.0);
    assert!(export_actor(&path, &e).is_err());
    assert!(!path.exists());
}

#[test]
fn load_errors_name_the_file() {
    let path = temp_path("missing.onnx");
    let err = OnnxPolicy::load(&path).unwrap_err().to_string();
    assert!(err.contains("missing.onnx"), "{err}");

    std::fs::create_dir_all(path.parent().unwrap()).unwrap();
    let garbage = path.with_file_name("garbage.onnx");
    std::fs::write(&garbage, b"\x08\x07\xff\xff\xff not a model").unwrap();
    let err = OnnxPolicy::load(&garbage).unwrap_err().to_string();
    assert!(err.contains("garbage.onnx"), "{err}");

    // A model whose input has rank 3.
    let actor = Actor::random(&[3, 2], OnnxActivation::Relu, None, 7);
    let mut model = actor_model(&actor.export()).unwrap();
    let graph = model.graph.as_mut().unwrap();
    if let Some(pb::type_proto::Value::TensorType(t)) =
        graph.input[0].r#type.as_mut().unwrap().value.as_mut()
    {
        t.shape
            .as_mut()
            .unwrap()
            .dim
            .push(pb::tensor_shape_proto::Dimension {
                value: Some(pb::tensor_shape_proto::dimension::Value::DimValue(5)),
                ..Default::default()
            });
    }
    let rank3 = path.with_file_name("rank3.onnx");
    std::fs::write(&rank3, model.encode_to_vec()).unwrap();
    let err = OnnxPolicy::load(&rank3).unwrap_err().to_string();
    assert!(
        err.contains("rank3.onnx") && err.contains("input `obs`") && err.contains("[batch, 3, 5]"),
        "{err}"
    );
    std::fs::remove_dir_all(path.parent().unwrap()).unwrap();
}

#[test]
fn run_checks_obs_length_and_empty_batch() {
    let actor = Actor::random(&[6, 4, 2], OnnxActivation::Elu, None, 8);
    let path = temp_path("len.onnx");
    export_actor(&path, &actor.export()).unwrap();
    let policy = OnnxPolicy::load(&path).unwrap();
    let mut out = vec![1.0];
    let err = policy.run(&[0.0; 11], 2, &mut out).unwrap_err().to_string();
    assert!(err.contains("len.onnx") && err.contains("12"), "{err}");
    policy.run(&[], 0, &mut out).unwrap();
    assert!(out.is_empty());
    std::fs::remove_dir_all(path.parent().unwrap()).unwrap();
}

/// A model declared with a fixed batch of 1 still runs any batch (symbolic re-typing, or
/// row-by-row fallback).
#[test]
fn fixed_batch_model_runs_any_batch() {
    let actor = Actor::random(&[6, 8, 3], OnnxActivation::Tanh, None, 9);
    let mut model = actor_model(&actor.export()).unwrap();
    let graph = model.graph.as_mut().unwrap();
    for vi in graph.input.iter_mut().chain(graph.output.iter_mut()) {
        if let Some(pb::type_proto::Value::TensorType(t)) =
            vi.r#type.as_mut().unwrap().value.as_mut()
        {
            t.shape.as_mut().unwrap().dim[0].value =
                Some(pb::tensor_shape_proto::dimension::Value::DimValue(1));
        }
    }
    let path = temp_path("fixed.onnx");
    std::fs::create_dir_all(path.parent().unwrap()).unwrap();
    std::fs::write(&path, model.encode_to_vec()).unwrap();
    let policy = OnnxPolicy::load(&path).unwrap();
    assert_eq!(
        policy.fixed_batch(),
        None,
        "a plain MLP takes a symbolic batch"
    );
    check_against_reference(&actor, &policy, 1, 1);
    check_against_reference(&actor, &policy, 37, 2);
    std::fs::remove_dir_all(path.parent().unwrap()).unwrap();
}

/// A model that hard-codes batch 2 in a Reshape cannot take a symbolic batch: it falls back
/// to a fixed-batch plan and runs other batch sizes in (zero-padded) chunks.
#[test]
fn hard_coded_batch_falls_back_to_chunks() {
    let actor = Actor::random(&[6, 8, 3], OnnxActivation::Elu, None, 12);
    let mut model = actor_model(&actor.export()).unwrap();
    let graph = model.graph.as_mut().unwrap();
    let int64 = pb::tensor_proto::DataType::Int64 as i32;
    graph.initializer.push(pb::TensorProto {
        name: "fixed_shape".into(),
        dims: vec![2],
        data_type: int64,
        int64_data: vec![2, 6],
        ..Default::default()
    });
    graph.node.insert(
        0,
        node(
            "reshape",
            "Reshape",
            &["obs", "fixed_shape"],
            "obs_r",
            vec![],
        ),
    );
    graph.node[1].input[0] = "obs_r".into();
    for vi in graph.input.iter_mut().chain(graph.output.iter_mut()) {
        if let Some(pb::type_proto::Value::TensorType(t)) =
            vi.r#type.as_mut().unwrap().value.as_mut()
        {
            t.shape.as_mut().unwrap().dim[0].value =
                Some(pb::tensor_shape_proto::dimension::Value::DimValue(2));
        }
    }
    let path = temp_path("reshape.onnx");
    std::fs::create_dir_all(path.parent().unwrap()).unwrap();
    std::fs::write(&path, model.encode_to_vec()).unwrap();
    let policy = OnnxPolicy::load(&path).unwrap();
    assert_eq!(policy.fixed_batch(), Some(2));
    for (batch, seed) in [(1, 1), (2, 2), (37, 3)] {
        check_against_reference(&actor, &policy, batch, seed);
    }
    std::fs::remove_dir_all(path.parent().unwrap()).unwrap();
}

#[test]
fn policy_is_send_and_sync_and_threads_agree() {
    fn assert_send_sync<T: Send + Sync>() {}
    assert_send_sync::<OnnxPolicy>();
    let actor = Actor::random(&[6, 16, 3], OnnxActivation::Elu, None, 10);
    let path = temp_path("threads.onnx");
    export_actor(&path, &actor.export()).unwrap();
    let policy = OnnxPolicy::load(&path).unwrap();
    std::thread::scope(|s| {
        for t in 0..4 {
            let (policy, actor) = (&policy, &actor);
            s.spawn(move || {
                for i in 0..50 {
                    check_against_reference(actor, policy, 1 + (i % 7), t * 100 + i as u64);
                }
            });
        }
    });
    std::fs::remove_dir_all(path.parent().unwrap()).unwrap();
}
