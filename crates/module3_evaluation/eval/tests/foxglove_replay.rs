//! The 3-D replay channels of a real twin run, read back by Foxglove's own Python MCAP reader
//! (`mcap` from PyPI, set up by scripts/setup-mcap-reader.sh): the schemas Foxglove's 3D panel
//! recognises, one scene with the robot's geoms, one set of body transforms per control step that
//! moves as the robot walks; the evaluation's own channels are unchanged by them.
use anybipe_eval::twin::Twin;
use anybipe_eval::{Log, TwinConfig};
use anybipe_policy::OnnxPolicy;
use anybipe_sim::TaskConfig;
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../..")
}

/// What the Python reader found in `log`, per topic.
fn read_with_python(log: &Path) -> Value {
    let setup = Command::new(root().join("scripts/setup-mcap-reader.sh"))
        .output()
        .expect("scripts/setup-mcap-reader.sh runs");
    assert!(
        setup.status.success(),
        "the MCAP reader could not be set up: {}",
        String::from_utf8_lossy(&setup.stderr)
    );
    let o = Command::new(root().join(".venv-mcap/bin/python"))
        .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/read_mcap.py"))
        .arg(log)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    serde_json::from_slice(&o.stdout).unwrap()
}

#[test]
fn a_twin_log_replays_in_foxglove_3d_as_python_mcap_reads_it() {
    let path = root().join("tasks/pointfoot_flat.toml");
    let text = std::fs::read_to_string(&path).unwrap()
        + "\n"
        + &std::fs::read_to_string(
            root().join("crates/module3_evaluation/eval/tests/fixtures/mild_twin.toml"),
        )
        .unwrap()
        + "schedule = [{ duration_s = 2.0, command = [1.0, 0.0, 0.0] }]\n";
    let (task, robot) = TaskConfig::from_str(&path, &text).unwrap();
    let policy = OnnxPolicy::load(
        &root().join("crates/module3_evaluation/eval/tests/fixtures/pointfoot_walk.onnx"),
    )
    .unwrap();
    let config = TwinConfig::from_task(&task.path, task.twin.as_ref()).unwrap();
    let twin = Twin {
        task: &task,
        robot: &robot,
        config: &config,
        policy: &policy,
    };
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("foxglove_replay");
    let run = twin.run("flat", &dir).unwrap();
    let steps = Log::read(&run.log).unwrap().steps.len();
    assert_eq!(steps, 100, "2 s at 50 Hz");
    let found = read_with_python(&run.log);
    let tf = &found["/tf"];
    assert_eq!(tf["schema"], "foxglove.FrameTransforms", "{found}");
    assert_eq!(tf["count"], steps, "one set of transforms per control step");
    let scene = &found["/anybipe/scene"];
    assert_eq!(scene["schema"], "foxglove.SceneUpdate");
    assert_eq!(scene["count"], 1);
    for t in [tf, scene, &found["/anybipe/state"]] {
        assert_eq!(t["schema_encoding"], "jsonschema");
        assert_eq!(t["message_encoding"], "json");
        assert_eq!(t["schema_parses"], true);
        assert_eq!(t["monotonic"], true);
    }
    // Every body of the point-foot robot is a frame in `world`, the base first.
    let transforms = tf["first"]["transforms"].as_array().unwrap();
    let frames: Vec<&str> = transforms
        .iter()
        .map(|t| t["child_frame_id"].as_str().unwrap())
        .collect();
    assert_eq!(frames[0], "base", "{frames:?}");
    for body in ["hip_L", "knee_R"] {
        assert!(frames.contains(&body), "{body} missing from {frames:?}");
    }
    assert!(transforms.iter().all(|t| t["parent_frame_id"] == "world"));
    // The scene draws each body's geoms in its frame, and the ground; the feet are spheres.
    let entities = scene["first"]["entities"].as_array().unwrap();
    assert_eq!(
        entities.len(),
        frames.len() + 1,
        "one entity per body and the ground"
    );
    let sphere_frames: Vec<&str> = entities
        .iter()
        .filter(|e| !e["spheres"].as_array().unwrap().is_empty())
        .map(|e| e["frame_id"].as_str().unwrap())
        .collect();
    assert!(
        sphere_frames.iter().any(|f| f.starts_with("foot")),
        "no sphere foot in {sphere_frames:?}"
    );
    let shapes: usize = entities
        .iter()
        .map(|e| {
            ["cubes", "spheres", "cylinders"]
                .iter()
                .map(|k| e[*k].as_array().unwrap().len())
                .sum::<usize>()
        })
        .sum();
    assert!(
        shapes > frames.len(),
        "{shapes} shapes for {} bodies",
        frames.len()
    );
    // The robot walks forward in its transforms: the base moved along x.
    let x = |m: &Value| m["transforms"][0]["translation"]["x"].as_f64().unwrap();
    let moved = x(&tf["last"]) - x(&tf["first"]);
    assert!(moved > 0.5, "the base moved {moved} m in 2 s");
    // Written in zstd chunks, which the reader decompressed.
    assert_eq!(found["chunk_compression"], serde_json::json!(["zstd"]));
    // The evaluation's channels are all there, as before.
    assert_eq!(found["/anybipe/state"]["count"], steps);
    assert_eq!(found["/anybipe/meta"]["count"], 1);
}
