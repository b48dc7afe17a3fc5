//! The `anybipe` binary as a user runs it (real processes, real files): `anybipe eval` and
//! `render`: the twin, Table 2, videos.
mod common;
use common::*;
use std::path::Path;
use std::process::Command;

/// (seconds, width, height) of a video as ffprobe reads it back.
fn probe_video(video: &Path) -> (f64, u32, u32) {
    let o = Command::new("ffprobe")
        .args(["-v", "error", "-select_streams", "v:0"])
        .args(["-show_entries", "stream=width,height:format=duration"])
        .args(["-of", "csv=p=0:s=x"])
        .arg(video)
        .output()
        .expect("ffprobe (scripts/setup-video.sh installs ffmpeg)");
    let out = String::from_utf8_lossy(&o.stdout).to_string();
    let mut lines = out.lines();
    let size: Vec<u32> = lines
        .next()
        .unwrap_or_default()
        .split('x')
        .filter_map(|v| v.trim().parse().ok())
        .collect();
    let seconds: f64 = lines
        .next()
        .unwrap_or_default()
        .trim()
        .parse()
        .unwrap_or(0.0);
    assert_eq!(size.len(), 2, "ffprobe said: {out}");
    (seconds, size[0], size[1])
}

#[test]
fn eval_video_and_render_make_videos_of_a_twin_run() {
    let out = tmp("cli_eval_video");
    std::fs::create_dir_all(&out).unwrap();
    let clean = format!("{CORPUS}/runnable_clean.rs");
    // The mild twin the fixture walks in, for 12 s.
    let task = Path::new(&out).join("task.toml");
    let mild = std::fs::read_to_string(
        repo().join("crates/module3_evaluation/eval/tests/fixtures/mild_twin.toml"),
    )
    .unwrap();
    let schedule = "schedule = [{ duration_s = 12.0, command = [1.0, 0.0, 0.0] }]\n";
    std::fs::write(&task, pointfoot_task_with() + "\n" + &mild + schedule).unwrap();
    let task = task.to_str().unwrap();
    // With a reward file: the evaluation loads candidate code in a child, the video is made here.
    let o = anybipe(&[
        "eval",
        WALK,
        "--task",
        task,
        "--reward",
        clean.as_str(),
        "--video",
        "--out",
        out.as_str(),
    ]);
    let t = text(&o);
    assert!(o.status.success(), "{t}");
    assert!(
        t.contains("sandbox entered") && t.contains("verdict: "),
        "{t}"
    );
    assert!(
        t.contains("video: ") && t.contains("250 frames, 10.0 s at 25 fps, 480x360"),
        "{t}"
    );
    let video = Path::new(&out).join("twin_flat.webm");
    let (seconds, w, h) = probe_video(&video);
    assert_eq!((w, h), (480, 360));
    assert!((seconds - 10.0).abs() < 0.1, "{seconds}");
    let record: serde_json::Value =
        serde_json::from_slice(&std::fs::read(Path::new(&out).join("twin_flat.json")).unwrap())
            .unwrap();
    assert_eq!(record["base_pose"], "sim");
    assert_eq!(record["commanded_vx"], 1.0);
    assert!(record["tracked_vx"].as_f64().unwrap() > 0.5, "{record}");
    // Any log, any span and size.
    let log = format!("{out}/twin_flat.mcap");
    let short = format!("{out}/middle.webm");
    let o = anybipe(&[
        "render",
        log.as_str(),
        "--task",
        task,
        "--start",
        "5",
        "--seconds",
        "2",
        "--width",
        "160",
        "--height",
        "120",
        "--out",
        short.as_str(),
    ]);
    let t = text(&o);
    assert!(o.status.success(), "{t}");
    assert!(t.contains("50 frames, 2.0 s at 25 fps, 160x120"), "{t}");
    assert_eq!(probe_video(Path::new(&short)).1, 160);
    // A log that is not one is refused by name.
    let o = anybipe(&["render", clean.as_str()]);
    assert!(
        !o.status.success() && text(&o).contains("runnable_clean.rs"),
        "{}",
        text(&o)
    );
}

#[test]
fn eval_runs_the_twin_with_a_compiled_reward_and_writes_table_2() {
    let out = tmp("cli_eval");
    let clean = format!("{CORPUS}/runnable_clean.rs");
    let o = anybipe(&[
        "eval",
        WALK,
        "--reward",
        clean.as_str(),
        "--out",
        out.as_str(),
    ]);
    let t = text(&o);
    assert!(o.status.success(), "{t}");
    assert!(
        t.contains("sandbox entered")
            && t.contains("| term | training | twin:flat |")
            && t.contains("SA twin:flat:")
            && t.contains("verdict: "),
        "{t}"
    );
    // The fixture folder has the training run's reflection: the training column is filled for
    // the monitor terms (the candidate's own terms were not trained).
    assert!(t.contains("| gt_survival | 0.9450 |"), "{t}");
    for f in [
        "evaluation.json",
        "table2.md",
        "feedback.md",
        "twin_flat.mcap",
    ] {
        assert!(Path::new(&out).join(f).is_file(), "{f}");
    }
    // A second evaluation into the same folder keeps the first unless told otherwise.
    let o = anybipe(&["eval", WALK, "--out", out.as_str()]);
    assert!(
        !o.status.success() && text(&o).contains("already holds an evaluation"),
        "{}",
        text(&o)
    );
    // The sweep: one world per deployment difference.
    let sweep = format!("{out}/sweep");
    let o = anybipe(&["eval", WALK, "--sweep", "--out", sweep.as_str()]);
    let t = text(&o);
    assert!(o.status.success(), "{t}");
    assert!(
        t.contains("| none | 40.00 of 40 |") && t.contains("| latency |") && t.contains("| all |"),
        "{t}"
    );
    assert!(Path::new(&sweep).join("sweep.md").is_file());
    let o = anybipe(&["eval", WALK, "--sweep", "--out", sweep.as_str()]);
    assert!(
        !o.status.success() && text(&o).contains("already holds a sweep"),
        "{}",
        text(&o)
    );
    // The twin's own log evaluates as a deployment log (no policy).
    let log = format!("{out}/twin_flat.mcap");
    let o = anybipe(&[
        "eval",
        "--log",
        log.as_str(),
        "--out",
        &format!("{out}/again"),
    ]);
    let t = text(&o);
    assert!(o.status.success(), "{t}");
    assert!(
        t.contains("| term | training | twin:flat:twin_flat |"),
        "{t}"
    );
}

#[test]
fn eval_refuses_missing_input_by_name() {
    let o = anybipe(&["eval"]);
    assert!(!o.status.success());
    assert!(text(&o).contains("nothing to evaluate"), "{}", text(&o));
    let out = tmp("cli_eval_bad");
    let o = anybipe(&["eval", "--log", "no/such/run.mcap", "--out", out.as_str()]);
    let t = text(&o);
    assert!(!o.status.success());
    assert!(t.contains("no/such/run.mcap"), "{t}");
    let o = anybipe(&["eval", "tasks/pointfoot_flat.toml", "--out", out.as_str()]);
    let t = text(&o);
    assert!(
        !o.status.success() && t.contains("pointfoot_flat.toml"),
        "{t}"
    );
}
