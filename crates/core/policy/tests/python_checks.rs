//! Cross-checks of the ONNX exporter and runner against the Python reference implementations
//! (PyPI's `onnx` and `numpy`, in the venv of `crates/dev/python_env.rs`): the checker and the
//! reference evaluator accept our export and compute what tract does, and a policy made with
//! `onnx.helper` runs in tract as numpy computes it.
//!
//! `foreign_policy_fixture_matches_recorded_outputs` needs no Python.
use std::path::{Path, PathBuf};
use std::process::Command;

use anybipe_policy::{ActorExport, OnnxActivation, OnnxPolicy, export_actor};
use anybipe_rng::Rng;

#[path = "../../../dev/python_env.rs"]
mod python_env;
use python_env::{assert_close, python, read_matrix, run_python, temp_dir, write_matrix};

#[path = "common/actor.rs"]
mod actor;
use actor::Actor;

fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests")
        .join("fixtures")
}

// Our exporter, checked and evaluated by onnx.
const ONNX_CHECK: &str = r#"
import sys
import numpy as np
import onnx
from onnx.reference import ReferenceEvaluator

model_path, obs_path, out_path, n_in, n_out, names = sys.argv[1:7]
n_in, n_out = int(n_in), int(n_out)
model = onnx.load(model_path)
onnx.checker.check_model(model, full_check=True)
assert model.ir_version == 8, model.ir_version
assert [(o.domain, o.version) for o in model.opset_import] == [("", 17)], model.opset_import
assert model.producer_name == "anybipe", model.producer_name
meta = {p.key: p.value for p in model.metadata_props}
assert meta.get("obs_names") == names, meta
[inp] = model.graph.input
[out] = model.graph.output
assert inp.name == "obs" and out.name == "actions", (inp.name, out.name)
dims = [(d.dim_param, d.dim_value) for d in inp.type.tensor_type.shape.dim]
assert dims == [("batch", 0), ("", n_in)], dims
dims = [(d.dim_param, d.dim_value) for d in out.type.tensor_type.shape.dim]
assert dims == [("batch", 0), ("", n_out)], dims
inferred = onnx.shape_inference.infer_shapes(model, check_type=True, strict_mode=True)

obs = np.loadtxt(obs_path, dtype=np.float32, ndmin=2)
sess = ReferenceEvaluator(model)
for rows in (obs[:1], obs):
    (y,) = sess.run(None, {"obs": rows})
    assert y.shape == (rows.shape[0], n_out) and y.dtype == np.float32, (y.shape, y.dtype)
(y,) = sess.run(None, {"obs": obs})
np.savetxt(out_path, y.astype(np.float64), fmt="%.9g")
print("onnx OK", y.shape)
"#;

#[test]
fn onnx_checker_and_reference_evaluator_accept_our_export() {
    let dir = temp_dir("onnx");
    let cases = [
        ([30usize, 32, 16, 6], OnnxActivation::Elu, None, 1u64),
        ([30, 32, 16, 6], OnnxActivation::Tanh, Some(5.0f32), 2),
        ([6, 8, 8, 3], OnnxActivation::Relu, Some(0.7), 3),
    ];
    for (sizes, activation, clip, seed) in cases {
        let actor = Actor::random(&sizes, activation, clip, seed);
        let (n_in, n_out) = (sizes[0], sizes[3]);
        let model = dir.join(format!("actor_{activation:?}.onnx"));
        export_actor(&model, &actor.export()).unwrap();
        let batch = 37;
        let obs = Rng::new(seed + 100, 0).uniform_vec(batch * n_in, -3.0, 3.0);
        let obs_path = dir.join(format!("obs_{activation:?}.txt"));
        let out_path = dir.join(format!("out_{activation:?}.txt"));
        write_matrix(&obs_path, &obs, n_in);
        let names = actor.names.join(",");
        let out = run_python(
            ONNX_CHECK,
            &[
                &model,
                &obs_path,
                &out_path,
                Path::new(&n_in.to_string()),
                Path::new(&n_out.to_string()),
                Path::new(&names),
            ],
        );
        assert!(out.contains("onnx OK"), "{out}");
        let python: Vec<f32> = read_matrix(&out_path).concat();
        let reference = actor.forward(&obs);
        assert_close(
            &format!("{activation:?}: onnx.reference vs Rust"),
            &python,
            &reference,
            1e-5,
        );
        let policy = OnnxPolicy::load(&model).unwrap();
        let mut tract = Vec::new();
        policy.run(&obs, batch, &mut tract).unwrap();
        assert_close(
            &format!("{activation:?}: tract vs onnx.reference"),
            &tract,
            &python,
            1e-5,
        );
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

// A policy made with onnx.helper, run by OnnxPolicy.

const FOREIGN_EVAL: &str = r#"
import sys
import numpy as np
import onnx
from onnx import numpy_helper

model_path, obs_path, out_path = sys.argv[1:4]
model = onnx.load(model_path)
w = {t.name: numpy_helper.to_array(t) for t in model.graph.initializer}
x = np.loadtxt(obs_path, dtype=np.float32, ndmin=2)
y = np.tanh(x @ w["W1"] + w["b1"]) @ w["W2"] + w["b2"]
np.savetxt(out_path, y.astype(np.float64), fmt="%.9g")
print("numpy OK", y.shape)
"#;

#[test]
fn onnx_helper_policy_runs_in_tract_like_numpy() {
    let dir = temp_dir("foreign");
    let script = fixtures().join("make_foreign_policy.py");
    let out = Command::new(python())
        .arg(&script)
        .arg(&dir)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{} failed:\n{}",
        script.display(),
        String::from_utf8_lossy(&out.stderr)
    );
    let generated = dir.join("foreign_policy.onnx");
    let policy = OnnxPolicy::load(&generated).unwrap();
    assert_eq!(
        (policy.input_name(), policy.output_name()),
        ("observation", "mu")
    );
    assert_eq!((policy.input_size(), policy.output_size()), (30, 6));
    assert_eq!(policy.obs_names(), None);
    let checked_in = OnnxPolicy::load(&fixtures().join("foreign_policy.onnx")).unwrap();

    for batch in [1usize, 37] {
        let obs = Rng::new(batch as u64, 0).uniform_vec(batch * 30, -2.5, 2.5);
        let obs_path = dir.join(format!("obs_{batch}.txt"));
        let out_path = dir.join(format!("out_{batch}.txt"));
        write_matrix(&obs_path, &obs, 30);
        let out = run_python(FOREIGN_EVAL, &[&generated, &obs_path, &out_path]);
        assert!(out.contains("numpy OK"), "{out}");
        let numpy: Vec<f32> = read_matrix(&out_path).concat();
        let mut tract = Vec::new();
        policy.run(&obs, batch, &mut tract).unwrap();
        assert_close(
            &format!("batch {batch}: tract vs numpy"),
            &tract,
            &numpy,
            1e-5,
        );
        // The checked-in fixture is what the script makes.
        let mut fixture = Vec::new();
        checked_in.run(&obs, batch, &mut fixture).unwrap();
        assert_eq!(
            fixture, tract,
            "tests/fixtures/foreign_policy.onnx is stale: rerun the script"
        );
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// No Python: the checked-in fixture reproduces the outputs recorded with it.
#[test]
fn foreign_policy_fixture_matches_recorded_outputs() {
    let policy = OnnxPolicy::load(&fixtures().join("foreign_policy.onnx")).unwrap();
    assert_eq!((policy.input_size(), policy.output_size()), (30, 6));
    let text = std::fs::read_to_string(fixtures().join("foreign_policy_io.txt")).unwrap();
    let (mut inputs, mut outputs) = (Vec::new(), Vec::new());
    for line in text.lines().filter(|l| !l.starts_with('#')) {
        let mut it = line.split_whitespace();
        let kind = it.next().unwrap();
        let values: Vec<f32> = it.map(|v| v.parse().unwrap()).collect();
        match kind {
            "in" => inputs.extend(values),
            "out" => outputs.extend(values),
            other => panic!("unexpected line kind {other:?}"),
        }
    }
    let batch = inputs.len() / 30;
    assert!(batch > 0 && outputs.len() == batch * 6);
    let mut got = Vec::new();
    policy.run(&inputs, batch, &mut got).unwrap();
    assert_close("fixture vs recorded numpy", &got, &outputs, 1e-5);
    // Row by row gives the same numbers.
    for r in 0..batch {
        policy
            .run(&inputs[r * 30..(r + 1) * 30], 1, &mut got)
            .unwrap();
        assert_close(
            &format!("fixture row {r}"),
            &got,
            &outputs[r * 6..(r + 1) * 6],
            1e-5,
        );
    }
}
