//! `anybipe render`: a state-tracker log (a twin run, a deployment, a real robot's log) replayed
//! and drawn offscreen to a WebM video, with its record beside it.
use anybipe_render::{RenderOptions, ffmpeg_program, render_log};
use anybipe_runfiles::video::{VideoInfo, info_path};
use anybipe_sim::TaskConfig;
use anybipe_stages::RenderArgs;
use anyhow::{Context, Result};

/// Renders one log as `args` says and returns the video's record.
pub fn render(args: &RenderArgs) -> Result<VideoInfo> {
    let path = crate::simulate::resolve(&args.task);
    let (task, robot) = TaskConfig::load(&path)?;
    let out = args.video();
    let opts = RenderOptions {
        width: args.width,
        height: args.height,
        fps: args.fps,
        start_s: args.start,
        max_seconds: args.seconds,
        ffmpeg: ffmpeg_program(),
    };
    render_log(&task, &robot, &args.log, &out, &opts)
        .with_context(|| format!("rendering {}", args.log.display()))
}

/// Prints what a video shows.
pub fn describe(info: &VideoInfo, video: &std::path::Path) -> String {
    format!(
        "{} ({}): {} frames, {:.1} s at {} fps, {}x{}; command {:.2} m/s, tracked {:.2} m/s (base pose: {}); rendered in {:.1} s; record {}",
        video.display(),
        info.source,
        info.frames,
        info.duration_s,
        info.fps,
        info.width,
        info.height,
        info.commanded_vx,
        info.tracked_vx,
        info.base_pose,
        info.render_s,
        info_path(video).display()
    )
}

/// Runs `anybipe render`.
pub fn run(args: RenderArgs) -> Result<()> {
    let info = render(&args)?;
    println!("{}", describe(&info, &args.video()));
    Ok(())
}
