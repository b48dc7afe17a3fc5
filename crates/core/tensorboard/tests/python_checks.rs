//! The event files, read back by PyPI's `tensorboard` (in the venv of
//! `crates/dev/python_env.rs`): raw records, the classic accumulator and the one TensorBoard's
//! server uses see every scalar and text we wrote.
use std::fmt::Write as _;

use anybipe_tensorboard::writer::EventWriter;

#[path = "../../../dev/python_env.rs"]
mod python_env;
use python_env::{run_python, temp_dir};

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
