//! Raw RGB frames to a WebM (VP9) through an `ffmpeg` child process: VP9 in WebM plays in every
//! browser without patent-encumbered codecs, and ffmpeg is what robotics labs already have.
//! The file appears under its name only once it is complete.
use crate::RenderError;
use std::io::{Read, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, Command, Stdio};

/// The encoder program; `ANYBIPE_FFMPEG` names another one.
pub fn program() -> String {
    std::env::var("ANYBIPE_FFMPEG").unwrap_or_else(|_| "ffmpeg".into())
}

/// An ffmpeg process taking frames on its standard input.
pub struct Encoder {
    child: Child,
    stdin: Option<ChildStdin>,
    stderr: Option<std::thread::JoinHandle<String>>,
    frame_bytes: usize,
    tmp: PathBuf,
    out: PathBuf,
}

impl Encoder {
    /// Starts encoding `width` x `height` RGB frames at `fps` into `out`.
    pub fn start(
        program: &str,
        out: &Path,
        width: u32,
        height: u32,
        fps: f64,
    ) -> Result<Self, RenderError> {
        let tmp = out.with_extension("webm.part");
        let mut child = Command::new(program)
            .args(["-hide_banner", "-loglevel", "error", "-nostdin", "-y"])
            .args(["-f", "rawvideo", "-pix_fmt", "rgb24"])
            .args(["-s", &format!("{width}x{height}")])
            .args(["-framerate", &format!("{fps}")])
            .args(["-i", "pipe:0"])
            // Quality-bound VP9 at the encoder's fastest setting: a rollout video is small
            // and mostly still background.
            .args(["-c:v", "libvpx-vp9", "-pix_fmt", "yuv420p", "-b:v", "0"])
            .args(["-crf", "36", "-deadline", "realtime", "-cpu-used", "8"])
            .args(["-row-mt", "1", "-threads", "1", "-f", "webm"])
            .arg(&tmp)
            .stdin(Stdio::piped())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .map_err(|e| {
                if e.kind() == std::io::ErrorKind::NotFound {
                    RenderError::FfmpegMissing {
                        program: program.to_string(),
                    }
                } else {
                    RenderError::Encode {
                        path: out.to_path_buf(),
                        message: format!("could not start `{program}`: {e}"),
                    }
                }
            })?;
        let stdin = child.stdin.take();
        let mut err = child.stderr.take().expect("stderr is piped");
        let stderr = std::thread::spawn(move || {
            let mut s = String::new();
            let _ = err.read_to_string(&mut s);
            s
        });
        Ok(Self {
            child,
            stdin,
            stderr: Some(stderr),
            frame_bytes: width as usize * height as usize * 3,
            tmp,
            out: out.to_path_buf(),
        })
    }

    /// Hands one frame (rows top to bottom, RGB) to the encoder.
    pub fn frame(&mut self, rgb: &[u8]) -> Result<(), RenderError> {
        assert_eq!(rgb.len(), self.frame_bytes, "frame of the encoder's size");
        let stdin = self.stdin.as_mut().expect("open until finish");
        if stdin.write_all(rgb).is_err() {
            // ffmpeg has gone: its own words say why.
            let message = self.end().err().map(|e| e.to_string());
            return Err(RenderError::Encode {
                path: self.out.clone(),
                message: message.unwrap_or_else(|| "ffmpeg stopped reading frames".into()),
            });
        }
        Ok(())
    }

    /// Waits for ffmpeg and returns its exit and stderr as an error if it failed.
    fn end(&mut self) -> Result<(), String> {
        drop(self.stdin.take());
        let status = self.child.wait().map_err(|e| e.to_string())?;
        let stderr = self
            .stderr
            .take()
            .map(|h| h.join().unwrap_or_default())
            .unwrap_or_default();
        if status.success() {
            Ok(())
        } else {
            Err(format!("{status}: {}", stderr.trim()))
        }
    }

    /// Ends the stream and moves the finished video to its name.
    pub fn finish(mut self) -> Result<PathBuf, RenderError> {
        self.end().map_err(|message| RenderError::Encode {
            path: self.out.clone(),
            message,
        })?;
        anybipe_runfiles::commit_atomic(&self.tmp, &self.out).map_err(|source| {
            RenderError::Io {
                path: self.out.clone(),
                source,
            }
        })?;
        Ok(self.out.clone())
    }
}

impl Drop for Encoder {
    fn drop(&mut self) {
        if self.stdin.is_some() {
            drop(self.stdin.take());
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
        // An unfinished video never stays behind (after `finish` it has been renamed).
        let _ = std::fs::remove_file(&self.tmp);
    }
}
