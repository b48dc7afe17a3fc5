//! What can stop a video, named precisely: a video is never worth a lost evaluation, so callers
//! report these and go on.
use std::path::PathBuf;

/// Why a video could not be made.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    /// The log, task or model could not be used.
    #[error(transparent)]
    Eval(#[from] anybipe_eval::EvalError),
    /// The log could not be read.
    #[error(transparent)]
    Log(#[from] anybipe_eval::tracker::LogError),
    /// The log holds no control step.
    #[error("{path}: the log holds no control step to show")]
    Empty { path: PathBuf },
    /// No OpenGL context could be opened offscreen.
    #[error(
        "no offscreen OpenGL: {message} (install Mesa's EGL, e.g. scripts/setup-video.sh, or set EGL_PLATFORM=surfaceless)"
    )]
    Gl { message: String },
    /// The video size is not usable.
    #[error("video size {width}x{height}: {message}")]
    Size {
        width: u32,
        height: u32,
        message: String,
    },
    /// ffmpeg is not installed.
    #[error("`{program}` was not found: install ffmpeg (scripts/setup-video.sh) to make videos")]
    FfmpegMissing { program: String },
    /// ffmpeg failed.
    #[error("ffmpeg failed writing {path}: {message}")]
    Encode { path: PathBuf, message: String },
    /// A file could not be written.
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
}
