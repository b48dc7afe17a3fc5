//! The rollout videos: `anybipe render` (and `anybipe eval --video`) writes a WebM next to the log
//! it replays and a `<video>.json` beside it that says what the video shows; the report reads it.
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// File name of the twin's flat-ground video in an evaluation folder.
pub const TWIN_VIDEO_FILE: &str = "twin_flat.webm";

/// What a rendered video holds (`<video>.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VideoInfo {
    /// The video's file name (in the same folder as this record).
    pub file: String,
    /// The state-tracker log it replays.
    pub log: PathBuf,
    /// Where the log came from (`twin:flat`, `reality`, ...).
    pub source: String,
    /// Frames, rate and size.
    pub frames: usize,
    pub fps: f64,
    pub width: u32,
    pub height: u32,
    /// Length of the video (s).
    pub duration_s: f64,
    /// Where the base pose came from: `sim` (the simulator's truth) or `estimate` (IMU and leg
    /// odometry, for a log from a robot).
    pub base_pose: String,
    /// Mean commanded and tracked forward velocity over the shown part (m/s); the tracked one
    /// from the base pose the video shows.
    pub commanded_vx: f64,
    pub tracked_vx: f64,
    /// Wall time of the rendering (s).
    pub render_s: f64,
}

/// The record of the video at `video` (`x.webm` -> `x.json`).
pub fn info_path(video: &Path) -> PathBuf {
    video.with_extension("json")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_record_sits_beside_the_video() {
        assert_eq!(
            info_path(Path::new("/r/iter_1/eval/c/twin_flat.webm")),
            Path::new("/r/iter_1/eval/c/twin_flat.json")
        );
    }
}
