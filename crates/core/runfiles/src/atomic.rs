//! The one atomic write: a reader (another process, or this one after a crash) sees the old file
//! or the new one, never a part, and a power loss after the call returns keeps the new one.
use serde::Serialize;
use serde::de::DeserializeOwned;
use std::io::Write;
use std::path::{Path, PathBuf};

/// A run file that could not be read, parsed or written.
#[derive(Debug, thiserror::Error)]
pub enum RunFileError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: not the expected JSON: {source}")]
    Json {
        path: PathBuf,
        source: serde_json::Error,
    },
}

impl RunFileError {
    /// The file at fault.
    pub fn path(&self) -> &Path {
        match self {
            RunFileError::Io { path, .. } | RunFileError::Json { path, .. } => path,
        }
    }
}

/// Writes `bytes` to `path` atomically: a temporary file beside it (its name unique to this
/// process and call, so that two writers never share one), fsync, rename over `path`, fsync of
/// the folder (the rename itself then survives a power loss). Creates the folder.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    use std::sync::atomic::{AtomicU64, Ordering};
    static CALLS: AtomicU64 = AtomicU64::new(0);
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir)?;
    let name = path.file_name().ok_or_else(|| {
        std::io::Error::new(std::io::ErrorKind::InvalidInput, "no file name to write")
    })?;
    let tmp = dir.join(format!(
        ".{}.{}-{}.part",
        name.to_string_lossy(),
        std::process::id(),
        CALLS.fetch_add(1, Ordering::Relaxed)
    ));
    let written = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        drop(f);
        commit_atomic(&tmp, path)
    })();
    if written.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    written
}

/// The end of an atomic write whose temporary file was written by a streaming writer (a log
/// recorded step by step): fsync of `tmp`, rename over `path`, fsync of the folder. [`write_atomic`]
/// ends the same way.
pub fn commit_atomic(tmp: &Path, path: &Path) -> std::io::Result<()> {
    std::fs::OpenOptions::new()
        .write(true)
        .open(tmp)?
        .sync_all()?;
    std::fs::rename(tmp, path)?;
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    // The folder's entry: on Linux a directory opened read-only can be synced.
    std::fs::File::open(dir)?.sync_all()
}

/// Writes `value` as pretty JSON to `path` with [`write_atomic`].
pub fn write_json<T: Serialize + ?Sized>(path: &Path, value: &T) -> Result<(), RunFileError> {
    let bytes = serde_json::to_vec_pretty(value).map_err(|source| RunFileError::Json {
        path: path.to_path_buf(),
        source,
    })?;
    write_atomic(path, &bytes).map_err(|source| RunFileError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// Reads the JSON file `path` as a `T`.
pub fn read_json<T: DeserializeOwned>(path: &Path) -> Result<T, RunFileError> {
    let bytes = std::fs::read(path).map_err(|source| RunFileError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    serde_json::from_slice(&bytes).map_err(|source| RunFileError::Json {
        path: path.to_path_buf(),
        source,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::{any, prop_assert_eq, proptest};

    fn dir(name: &str) -> PathBuf {
        let d =
            std::env::temp_dir().join(format!("anybipe-runfiles-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        d
    }

    proptest! {
        #[test]
        fn what_is_written_is_read_back_and_no_part_file_stays(bytes in any::<Vec<u8>>(), again in any::<Vec<u8>>()) {
            let d = dir("roundtrip");
            let p = d.join("sub/file.bin");
            write_atomic(&p, &bytes).unwrap();
            prop_assert_eq!(std::fs::read(&p).unwrap(), bytes);
            write_atomic(&p, &again).unwrap();
            prop_assert_eq!(std::fs::read(&p).unwrap(), again);
            let names: Vec<String> = std::fs::read_dir(p.parent().unwrap())
                .unwrap()
                .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
                .collect();
            prop_assert_eq!(names, vec!["file.bin".to_string()]);
        }
    }

    #[test]
    fn a_failed_write_keeps_the_old_file_and_names_the_path() {
        let d = dir("fail");
        let p = d.join("kept.json");
        write_json(&p, &[1, 2, 3]).unwrap();
        // A folder where the file should go: the rename fails, the old contents stay.
        let blocked = d.join("blocked");
        std::fs::create_dir_all(blocked.join("x")).unwrap();
        assert!(write_atomic(&blocked, b"new").is_err());
        assert_eq!(read_json::<Vec<i32>>(&p).unwrap(), vec![1, 2, 3]);
        let e = read_json::<Vec<String>>(&p).unwrap_err();
        assert!(e.to_string().contains("kept.json") && e.path() == p, "{e}");
        let e = read_json::<Vec<i32>>(&d.join("missing.json")).unwrap_err();
        assert!(matches!(e, RunFileError::Io { .. }) && e.to_string().contains("missing.json"));
        assert_eq!(
            std::fs::read_dir(&d).unwrap().count(),
            2,
            "no part file left"
        );
    }
}
