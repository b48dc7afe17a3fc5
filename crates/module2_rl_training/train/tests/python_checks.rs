//! Cross-checks of the TensorBoard writer and the ONNX exporter/runner against the Python
//! reference implementations (PyPI's `tensorboard`, `onnx` and `numpy`).
//!
//! The first run creates a virtual environment under `$CARGO_TARGET_TMPDIR/pyenv` and installs
//! pinned packages with pip (it needs PyPI; a few minutes). Later runs reuse it. Set
//! `ANYBIPE_PYTHON3` to choose the interpreter that creates the venv (default `python3`).
//!
//! `foreign_policy_fixture_matches_recorded_outputs` needs no Python.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use anybipe_policy::{ActorExport, OnnxActivation, OnnxPolicy, export_actor};
use anybipe_sim::rng::Rng;
use anybipe_tensorboard::writer::EventWriter;

/// Pinned packages (Python 3.11 wheels exist for all of them).
const REQUIREMENTS: &[&str] = &["onnx==1.17.0", "tensorboard==2.18.0", "numpy>=1.26,<2.3"];

// ---------------------------------------------------------------------------------------------
// Python environment
// ---------------------------------------------------------------------------------------------

/// Removes the lock folder when dropped (also on panic).
struct LockGuard(PathBuf);
impl Drop for LockGuard {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir(&self.0);
    }
}

fn run_checked(cmd: &mut Command, what: &str) {
    let out = cmd
        .output()
        .unwrap_or_else(|e| panic!("{what}: cannot start {cmd:?}: {e}"));
    if !out.status.success() {
        panic!(
            "{what} failed ({}): {cmd:?}\n--- stdout ---\n{}\n--- stderr ---\n{}",
            out.status,
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        );
    }
}

fn create_python_env() -> PathBuf {
    let root = Path::new(env!("CARGO_TARGET_TMPDIR")).join("pyenv");
    let python = root.join("bin").join("python");
    let marker = root.join(".anybipe-ready");
    let wanted = REQUIREMENTS.join("\n");
    let ready = || std::fs::read_to_string(&marker).is_ok_and(|m| m == wanted) && python.exists();
    if ready() {
        return python;
    }
    // Cross-process lock: creating a folder is atomic. A lock older than 30 min is stale.
    let lock = root.with_extension("lock");
    std::fs::create_dir_all(lock.parent().unwrap()).unwrap();
    let start = Instant::now();
    let _guard = loop {
        match std::fs::create_dir(&lock) {
            Ok(()) => break LockGuard(lock.clone()),
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                let stale = std::fs::metadata(&lock)
                    .and_then(|m| m.modified())
                    .ok()
                    .and_then(|t| t.elapsed().ok())
                    .is_some_and(|age| age > Duration::from_secs(1800));
                if stale {
                    let _ = std::fs::remove_dir(&lock);
                } else if start.elapsed() > Duration::from_secs(1800) {
                    panic!(
                        "timed out waiting for the Python env lock {}",
                        lock.display()
                    );
                }
                std::thread::sleep(Duration::from_millis(500));
            }
            Err(e) => panic!("cannot create lock {}: {e}", lock.display()),
        }
    };
    if ready() {
        return python;
    }
    if root.exists() {
        std::fs::remove_dir_all(&root)
            .unwrap_or_else(|e| panic!("cannot remove partial venv {}: {e}", root.display()));
    }
    let base = std::env::var("ANYBIPE_PYTHON3").unwrap_or_else(|_| "python3".into());
    run_checked(
        Command::new(&base).args(["-m", "venv"]).arg(&root),
        &format!(
            "creating a Python venv in {} with `{base} -m venv`",
            root.display()
        ),
    );
    run_checked(
        Command::new(&python)
            .args([
                "-m",
                "pip",
                "install",
                "--quiet",
                "--disable-pip-version-check",
            ])
            .args(REQUIREMENTS),
        &format!(
            "pip install {} into {} (needs access to PyPI)",
            REQUIREMENTS.join(" "),
            root.display()
        ),
    );
    std::fs::write(&marker, &wanted).unwrap();
    python
}

/// The venv's interpreter, created once per target folder (thread- and process-safe).
fn python() -> PathBuf {
    static PYTHON: OnceLock<PathBuf> = OnceLock::new();
    PYTHON.get_or_init(create_python_env).clone()
}

/// Runs a Python snippet with arguments in the venv; panics with its output if it fails.
fn run_python(script: &str, args: &[&Path]) -> String {
    let out = Command::new(python())
        .arg("-c")
        .arg(script)
        .args(args)
        .output()
        .expect("cannot start the venv's python");
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    if !out.status.success() {
        panic!(
            "Python check failed ({}):\n--- stdout ---\n{stdout}\n--- stderr ---\n{}",
            out.status,
            String::from_utf8_lossy(&out.stderr)
        );
    }
    stdout
}

// ---------------------------------------------------------------------------------------------
// Helpers
// ---------------------------------------------------------------------------------------------

fn temp_dir(name: &str) -> PathBuf {
    let nanos = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .unwrap()
        .as_nanos();
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!(
        "python-checks-{name}-{}-{nanos}",
        std::process::id()
    ));
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests")
        .join("fixtures")
}

/// Writes a row-major matrix as text, one row per line (exact: `{:?}` round-trips f32).
fn write_matrix(path: &Path, data: &[f32], cols: usize) {
    let mut s = String::new();
    for row in data.chunks(cols) {
        let line: Vec<String> = row.iter().map(|v| format!("{v:?}")).collect();
        writeln!(s, "{}", line.join(" ")).unwrap();
    }
    std::fs::write(path, s).unwrap();
}

fn read_matrix(path: &Path) -> Vec<Vec<f32>> {
    std::fs::read_to_string(path)
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()))
        .lines()
        .filter(|l| !l.trim().is_empty())
        .map(|l| {
            l.split_whitespace()
                .map(|v| v.parse::<f32>().unwrap())
                .collect()
        })
        .collect()
}

fn assert_close(what: &str, got: &[f32], want: &[f32], tol: f32) {
    assert_eq!(got.len(), want.len(), "{what}: lengths differ");
    for (i, (g, w)) in got.iter().zip(want).enumerate() {
        assert!(
            (g - w).abs() <= tol * (1.0 + w.abs()),
            "{what}: entry {i}: got {g}, want {w} (diff {})",
            (g - w).abs()
        );
    }
}

struct Actor {
    sizes: Vec<usize>,
    activation: OnnxActivation,
    params: Vec<f32>,
    mean: Vec<f32>,
    std: Vec<f32>,
    eps: f32,
    clip: Option<f32>,
    names: Vec<String>,
}

impl Actor {
    fn random(sizes: &[usize], activation: OnnxActivation, clip: Option<f32>, seed: u64) -> Self {
        let mut rng = Rng::new(seed, 0);
        let mut params = Vec::new();
        for w in sizes.windows(2) {
            let s = 1.7 / (w[0] as f32).sqrt();
            params.extend(rng.uniform_vec(w[0] * w[1], -s, s));
            params.extend(rng.uniform_vec(w[1], -0.3, 0.3));
        }
        let n = sizes[0];
        Actor {
            sizes: sizes.to_vec(),
            activation,
            params,
            mean: rng.uniform_vec(n, -1.0, 1.0),
            std: rng.uniform_vec(n, 0.2, 2.0),
            eps: 1e-2,
            clip,
            names: (0..n).map(|i| format!("o{i}")).collect(),
        }
    }

    fn export(&self) -> ActorExport<'_> {
        ActorExport {
            sizes: &self.sizes,
            activation: self.activation,
            params: &self.params,
            obs_mean: &self.mean,
            obs_std: &self.std,
            eps: self.eps,
            obs_clip: self.clip,
            input_names_doc: &self.names,
        }
    }

    /// Plain-Rust reference forward (f64 accumulation) of `batch` rows.
    fn forward(&self, obs: &[f32]) -> Vec<f32> {
        let n = self.sizes[0];
        let mut out = Vec::new();
        for x in obs.chunks(n) {
            let mut h: Vec<f64> = (0..n)
                .map(|i| {
                    let v = (x[i] as f64 - self.mean[i] as f64) / (self.std[i] + self.eps) as f64;
                    self.clip.map_or(v, |c| v.clamp(-c as f64, c as f64))
                })
                .collect();
            let mut off = 0;
            let layers = self.sizes.len() - 1;
            for l in 0..layers {
                let (ni, no) = (self.sizes[l], self.sizes[l + 1]);
                let w = &self.params[off..off + ni * no];
                let b = &self.params[off + ni * no..off + ni * no + no];
                off += ni * no + no;
                let mut y: Vec<f64> = b.iter().map(|&v| v as f64).collect();
                for i in 0..ni {
                    for j in 0..no {
                        y[j] += h[i] * w[i * no + j] as f64;
                    }
                }
                if l + 1 < layers {
                    for v in &mut y {
                        *v = match self.activation {
                            OnnxActivation::Elu if *v <= 0.0 => v.exp() - 1.0,
                            OnnxActivation::Elu => *v,
                            OnnxActivation::Tanh => v.tanh(),
                            OnnxActivation::Relu => v.max(0.0),
                        };
                    }
                }
                h = y;
            }
            out.extend(h.into_iter().map(|v| v as f32));
        }
        out
    }
}

// ---------------------------------------------------------------------------------------------
// (a) TensorBoard event files read back by tensorboard
// ---------------------------------------------------------------------------------------------

const TB_CHECK: &str = r#"
import json, sys, time
import numpy as np
from tensorboard.backend.event_processing import event_accumulator as ea
from tensorboard.backend.event_processing import event_file_loader as efl
from tensorboard.backend.event_processing import plugin_event_accumulator as pea

logdir, event_file, expected_path = sys.argv[1], sys.argv[2], sys.argv[3]
expected = json.load(open(expected_path))

# Raw records: the file-version event first, every wall time plausible.
events = list(efl.EventFileLoader(event_file).Load())
assert events[0].file_version == "brain.Event:2", events[0]
n_values = sum(len(v) for v in expected["scalars"].values()) + len(expected["texts"])
assert len(events) == 1 + n_values, (len(events), n_values)
now = time.time()
for e in events:
    assert now - 3600 < e.wall_time < now + 60, e.wall_time

# The classic accumulator: scalars from simple_value, text as a string tensor.
acc = ea.EventAccumulator(logdir, size_guidance={ea.SCALARS: 0, ea.TENSORS: 0})
acc.Reload()
tags = acc.Tags()
assert sorted(tags["scalars"]) == sorted(expected["scalars"]), tags
for tag, points in expected["scalars"].items():
    got = [(e.step, e.value) for e in acc.Scalars(tag)]
    assert len(got) == len(points), (tag, got, points)
    for (step, value), (want_step, want_value) in zip(got, points):
        assert step == want_step, (tag, step, want_step)
        assert np.float32(value) == np.float32(want_value), (tag, step, value, want_value)
for tag, (want_step, want_text) in expected["texts"].items():
    assert tag in tags["tensors"], tags
    [t] = acc.Tensors(tag)
    assert t.step == want_step, (tag, t.step)
    assert t.tensor_proto.dtype == 7, t.tensor_proto  # DT_STRING
    assert len(t.tensor_proto.tensor_shape.dim) == 0, t.tensor_proto
    assert t.tensor_proto.string_val[0].decode("utf-8") == want_text, t.tensor_proto
    assert acc.SummaryMetadata(tag).plugin_data.plugin_name == "text"

# The accumulator TensorBoard's server uses: scalars and text reach their plugins.
pacc = pea.EventAccumulator(logdir)
pacc.Reload()
assert sorted(pacc.PluginTagToContent("scalars")) == sorted(expected["scalars"])
assert sorted(pacc.PluginTagToContent("text")) == sorted(expected["texts"])
print("tensorboard OK", len(events), "events")
"#;

#[test]
fn tensorboard_reads_our_event_files() {
    let dir = temp_dir("tb");
    let scalars: Vec<(&str, Vec<(i64, f32)>)> = vec![
        (
            "Train/mean_reward",
            (0..20).map(|i| (i, 0.37 * i as f32 - 2.0)).collect(),
        ),
        (
            "Loss/learning_rate",
            vec![
                (0, 1e-3),
                (1, 6.666_667e-4),
                (2, 1e-5),
                (3, 0.0),
                (4, -1.5e-7),
            ],
        ),
        (
            "Perf/total_fps",
            vec![
                (1 << 40, 123_456.78),
                (-3, f32::MAX),
                (7, f32::MIN_POSITIVE),
            ],
        ),
    ];
    let hparams =
        "| hyperparameter | value |\n|---|---|\n| lr | 0.001 |\n| gamma | 0.99 |\n\nunicode: ü ∑";
    let texts = [("hparams", 0i64, hparams), ("notes/run", 5, "")];
    let file;
    {
        let mut w = EventWriter::create(&dir).unwrap();
        file = w.path().to_path_buf();
        // Interleave tags like a training loop.
        let longest = scalars.iter().map(|(_, p)| p.len()).max().unwrap();
        w.add_text(texts[0].0, texts[0].1, texts[0].2).unwrap();
        for i in 0..longest {
            for (tag, points) in &scalars {
                if let Some(&(step, value)) = points.get(i) {
                    w.add_scalar(tag, step, value).unwrap();
                }
            }
        }
        w.add_text(texts[1].0, texts[1].1, texts[1].2).unwrap();
        w.flush().unwrap();
    }
    // The expected values as JSON (hand-written: no serde_json dependency).
    let json_str = |s: &str| {
        let mut o = String::from("\"");
        for c in s.chars() {
            match c {
                '"' => o.push_str("\\\""),
                '\\' => o.push_str("\\\\"),
                '\n' => o.push_str("\\n"),
                c if (c as u32) < 0x20 => write!(o, "\\u{:04x}", c as u32).unwrap(),
                c => o.push(c),
            }
        }
        o.push('"');
        o
    };
    let scalars_json: Vec<String> = scalars
        .iter()
        .map(|(tag, points)| {
            let p: Vec<String> = points
                .iter()
                .map(|(s, v)| format!("[{s}, {v:e}]"))
                .collect();
            format!("{}: [{}]", json_str(tag), p.join(", "))
        })
        .collect();
    let texts_json: Vec<String> = texts
        .iter()
        .map(|(tag, step, text)| format!("{}: [{step}, {}]", json_str(tag), json_str(text)))
        .collect();
    let expected = dir.join("expected.json");
    std::fs::write(
        &expected,
        format!(
            "{{\"scalars\": {{{}}}, \"texts\": {{{}}}}}",
            scalars_json.join(", "),
            texts_json.join(", ")
        ),
    )
    .unwrap();
    let out = run_python(TB_CHECK, &[&dir, &file, &expected]);
    assert!(out.contains("tensorboard OK"), "{out}");
    std::fs::remove_dir_all(&dir).unwrap();
}

// ---------------------------------------------------------------------------------------------
// (b) our exporter, checked and evaluated by onnx
// ---------------------------------------------------------------------------------------------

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

// ---------------------------------------------------------------------------------------------
// (c) a policy made with onnx.helper, run by OnnxPolicy
// ---------------------------------------------------------------------------------------------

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
