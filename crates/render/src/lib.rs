//! Rollout videos (issue 21): a state-tracker log replayed pose by pose in the world it ran in
//! (the twin's for a twin log, flat ground for a robot's), drawn by MuJoCo's offscreen renderer
//! and encoded to WebM. Rendering replays a finished log, so it never slows training or the twin:
//! the loop renders only the videos its report shows, in a job of their own.
mod encode;
mod error;
pub mod replay;
pub mod view;

pub use encode::program as ffmpeg_program;
pub use error::RenderError;

use anybipe_eval::TwinConfig;
use anybipe_eval::tracker::Log;
use anybipe_runfiles::video::VideoInfo;
use anybipe_sim::{RobotConfig, TaskConfig};
use std::path::Path;

/// What to render.
#[derive(Debug, Clone)]
pub struct RenderOptions {
    /// Frame size (pixels) and rate.
    pub width: u32,
    pub height: u32,
    pub fps: f64,
    /// Start of the shown part and its longest length (s of the log).
    pub start_s: f64,
    pub max_seconds: f64,
    /// The ffmpeg program ([`ffmpeg_program`]: `ffmpeg`, or what `ANYBIPE_FFMPEG` names).
    pub ffmpeg: String,
}

impl Default for RenderOptions {
    fn default() -> Self {
        Self {
            width: 480,
            height: 360,
            fps: 25.0,
            start_s: 0.0,
            max_seconds: 10.0,
            ffmpeg: ffmpeg_program(),
        }
    }
}

/// Renders `log` (a state-tracker MCAP of `task`'s robot) to the WebM `out`, writes its record
/// beside it (`anybipe_runfiles::video::info_path`) and returns the record.
pub fn render_log(
    task: &TaskConfig,
    robot: &RobotConfig,
    log_path: &Path,
    out: &Path,
    opts: &RenderOptions,
) -> Result<VideoInfo, RenderError> {
    let t0 = std::time::Instant::now();
    if opts.width < 16 || opts.height < 16 || opts.width % 2 == 1 || opts.height % 2 == 1 {
        return Err(RenderError::Size {
            width: opts.width,
            height: opts.height,
            message: "width and height must be even and at least 16".into(),
        });
    }
    if !(opts.fps > 0.0 && opts.fps <= 120.0 && opts.max_seconds > 0.0) {
        return Err(RenderError::Size {
            width: opts.width,
            height: opts.height,
            message: format!(
                "fps {} must be in (0, 120] and the length {} s positive",
                opts.fps, opts.max_seconds
            ),
        });
    }
    let log = Log::read(log_path)?;
    if log.steps.is_empty() {
        return Err(RenderError::Empty {
            path: log_path.to_path_buf(),
        });
    }
    // A twin log replays in the world of its scenario; anything else on flat ground.
    let scenario = log
        .meta
        .source
        .strip_prefix("twin:")
        .unwrap_or("flat")
        .to_string();
    let twin = TwinConfig::from_task(&task.path, task.twin.as_ref())
        .map_err(anybipe_eval::EvalError::from)?;
    let (model, mjmodel, _) = anybipe_eval::twin::world(task, robot, &twin, &scenario)?;
    let (poses, source) = replay::poses(&log, log_path, &model)?;
    let end = poses[poses.len() - 1].t;
    let start = opts.start_s.clamp(0.0, end);
    let length = opts.max_seconds.min(end - start + log.meta.control_dt);
    let frames = ((length * opts.fps).round() as usize).max(1);
    let shown: Vec<&replay::Pose> = (0..frames)
        .map(|f| {
            let t = start + f as f64 / opts.fps;
            let k = ((t / log.meta.control_dt).round() as usize).min(poses.len() - 1);
            &poses[k]
        })
        .collect();
    let window: Vec<replay::Pose> = poses
        .iter()
        .filter(|p| p.t >= start - 1e-9 && p.t <= start + length + 1e-9)
        .cloned()
        .collect();
    let commanded_vx = if window.is_empty() {
        0.0
    } else {
        window.iter().map(|p| p.command[0]).sum::<f64>() / window.len() as f64
    };
    let tracked_vx = replay::mean_forward_velocity(&window);
    if let Some(dir) = out.parent() {
        std::fs::create_dir_all(dir).map_err(|source| RenderError::Io {
            path: dir.to_path_buf(),
            source,
        })?;
    }
    let mut view = view::View::new(&model, mjmodel, scenario == "flat", opts)?;
    let mut encoder = encode::Encoder::start(&opts.ffmpeg, out, opts.width, opts.height, opts.fps)?;
    for p in &shown {
        encoder.frame(view.draw(p)?)?;
    }
    encoder.finish()?;
    let info = VideoInfo {
        file: out
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default(),
        log: log_path.to_path_buf(),
        source: log.meta.source.clone(),
        frames,
        fps: opts.fps,
        width: opts.width,
        height: opts.height,
        duration_s: frames as f64 / opts.fps,
        base_pose: source.name().into(),
        commanded_vx,
        tracked_vx,
        render_s: t0.elapsed().as_secs_f64(),
    };
    let record = anybipe_runfiles::video::info_path(out);
    anybipe_runfiles::write_json(&record, &info).map_err(|e| RenderError::Io {
        path: record.clone(),
        source: std::io::Error::other(e.to_string()),
    })?;
    Ok(info)
}
