//! Videos of real twin runs: the fixture walking policy in the twin, its log rendered offscreen
//! (EGL on the machine's Mesa) and encoded by ffmpeg, read back by ffprobe; the same run as a
//! robot would log it (no simulator truth) rendered from the estimated base pose.
use anybipe_eval::TwinConfig;
use anybipe_eval::tracker::{Log, TrackerWriter};
use anybipe_eval::twin::Twin;
use anybipe_policy::OnnxPolicy;
use anybipe_render::replay::{BaseSource, poses};
use anybipe_render::view::View;
use anybipe_render::{RenderError, RenderOptions, render_log};
use anybipe_runfiles::video::{VideoInfo, info_path};
use anybipe_sim::{RobotConfig, RobotModel, TaskConfig, Terrain};
use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn dir(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("render")
        .join(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The point-foot task in the mild twin the fixture walks in (as the evaluation tests'), 4 s at 1 m/s.
fn task() -> (TaskConfig, RobotConfig) {
    let path = root().join("tasks/pointfoot_flat.toml");
    let text = std::fs::read_to_string(&path).unwrap()
        + "\n"
        + &std::fs::read_to_string(
            root().join("crates/module3_evaluation/eval/tests/fixtures/mild_twin.toml"),
        )
        .unwrap()
        + "schedule = [{ duration_s = 4.0, command = [1.0, 0.0, 0.0] }]\n";
    TaskConfig::from_str(&path, &text).unwrap()
}

/// The fixture walking policy's twin log in `dir`.
fn twin_log(task: &TaskConfig, robot: &RobotConfig, dir: &Path) -> PathBuf {
    let policy = OnnxPolicy::load(
        &root().join("crates/module3_evaluation/eval/tests/fixtures/pointfoot_walk.onnx"),
    )
    .unwrap();
    let config = TwinConfig::from_task(&task.path, task.twin.as_ref()).unwrap();
    let twin = Twin {
        task,
        robot,
        config: &config,
        policy: &policy,
    };
    let run = twin.run("flat", dir).unwrap();
    assert!(
        run.fell_at.is_none(),
        "the fixture policy fell: {:?}",
        run.fall_cause
    );
    run.log
}

/// (seconds, width, height, frames) as ffprobe reads them back from the file.
fn probe(video: &Path) -> (f64, u32, u32, usize) {
    let o = Command::new("ffprobe")
        .args(["-v", "error", "-count_frames", "-select_streams", "v:0"])
        .args([
            "-show_entries",
            "stream=width,height,nb_read_frames:format=duration",
        ])
        .args(["-of", "default=noprint_wrappers=1"])
        .arg(video)
        .output()
        .expect("ffprobe (scripts/setup-video.sh installs ffmpeg)");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let out = String::from_utf8(o.stdout).unwrap();
    let get = |k: &str| {
        out.lines()
            .find_map(|l| l.strip_prefix(&format!("{k}=")))
            .unwrap_or_else(|| panic!("no {k} in {out}"))
            .to_string()
    };
    (
        get("duration").parse().unwrap(),
        get("width").parse().unwrap(),
        get("height").parse().unwrap(),
        get("nb_read_frames").parse().unwrap(),
    )
}

#[test]
fn a_twin_run_becomes_a_webm_that_ffprobe_reads_back() {
    let d = dir("twin");
    let (task, robot) = task();
    let log = twin_log(&task, &robot, &d);
    let out = d.join("twin_flat.webm");
    let opts = RenderOptions {
        width: 320,
        height: 240,
        fps: 20.0,
        max_seconds: 3.0,
        ..RenderOptions::default()
    };
    let info = render_log(&task, &robot, &log, &out, &opts).unwrap();
    assert_eq!((info.frames, info.width, info.height), (60, 320, 240));
    assert_eq!(info.base_pose, "sim");
    assert_eq!(info.source, "twin:flat");
    assert!((info.commanded_vx - 1.0).abs() < 1e-9, "{info:?}");
    // The fixture walks forward: the video shows it moving.
    assert!(info.tracked_vx > 0.3, "{info:?}");
    let (seconds, w, h, frames) = probe(&out);
    assert_eq!((w, h, frames), (320, 240, 60));
    assert!((seconds - 3.0).abs() < 0.1, "{seconds}");
    // The record beside the video says the same, and no partial file is left.
    let record: VideoInfo =
        serde_json::from_slice(&std::fs::read(info_path(&out)).unwrap()).unwrap();
    assert_eq!(record, info);
    assert!(!d.join("twin_flat.webm.part").exists());
}

#[test]
fn frames_show_the_robot_and_its_motion() {
    let d = dir("frames");
    let (task, robot) = task();
    let log_path = twin_log(&task, &robot, &d);
    let log = Log::read(&log_path).unwrap();
    let model = RobotModel::build(&task, &robot, &Terrain::new(&task.terrain)).unwrap();
    let (poses, source) = poses(&log, &log_path, &model).unwrap();
    assert_eq!(source, BaseSource::Sim);
    let opts = RenderOptions {
        width: 160,
        height: 120,
        ..RenderOptions::default()
    };
    let mut view = View::new(&model, model.model.clone(), true, &opts).unwrap();
    let first = view.draw(&poses[0]).unwrap().to_vec();
    let later = view.draw(&poses[100]).unwrap().to_vec();
    assert_eq!(first.len(), 160 * 120 * 3);
    // Not a black or empty frame: the floor's two tiles, the sky and the robot.
    let mut colours: Vec<[u8; 3]> = first.chunks(3).map(|c| [c[0], c[1], c[2]]).collect();
    colours.sort();
    colours.dedup();
    assert!(colours.len() > 50, "{} colours", colours.len());
    let changed = first.iter().zip(&later).filter(|(a, b)| a != b).count();
    assert!(changed > first.len() / 50, "{changed} bytes changed in 2 s");
}

#[test]
fn a_robot_log_without_simulator_truth_renders_from_the_estimate() {
    let d = dir("reality");
    let (task, robot) = task();
    let twin = Log::read(&twin_log(&task, &robot, &d)).unwrap();
    // What a robot writes: the same steps and events, no `sim` channel.
    let mut meta = twin.meta.clone();
    meta.source = "reality".into();
    let path = d.join("robot.mcap");
    let mut w = TrackerWriter::create(&path, &meta).unwrap();
    for s in &twin.steps {
        w.step(s).unwrap();
    }
    for e in &twin.events {
        w.event(e).unwrap();
    }
    w.finish().unwrap();
    let out = d.join("robot.webm");
    let opts = RenderOptions {
        width: 160,
        height: 120,
        fps: 10.0,
        max_seconds: 4.0,
        ..RenderOptions::default()
    };
    let info = render_log(&task, &robot, &path, &out, &opts).unwrap();
    assert_eq!(info.base_pose, "estimate");
    assert_eq!(info.source, "reality");
    // Leg odometry sees the robot walk forward too.
    assert!(info.tracked_vx > 0.3, "{info:?}");
    assert_eq!(probe(&out).3, 40);
}

#[test]
fn a_missing_ffmpeg_is_named_and_leaves_no_file() {
    let d = dir("no_ffmpeg");
    let (task, robot) = task();
    let log = twin_log(&task, &robot, &d);
    let out = d.join("v.webm");
    let opts = RenderOptions {
        width: 64,
        height: 48,
        max_seconds: 0.5,
        ffmpeg: "/nonexistent/ffmpeg".into(),
        ..RenderOptions::default()
    };
    let e = render_log(&task, &robot, &log, &out, &opts).unwrap_err();
    assert!(matches!(e, RenderError::FfmpegMissing { .. }), "{e}");
    assert!(e.to_string().contains("scripts/setup-video.sh"), "{e}");
    assert!(!out.exists() && !info_path(&out).exists());
    // An odd size is refused before anything runs.
    let odd = RenderOptions {
        width: 65,
        ..RenderOptions::default()
    };
    let e = render_log(&task, &robot, &log, &out, &odd).unwrap_err();
    assert!(e.to_string().contains("even"), "{e}");
}
