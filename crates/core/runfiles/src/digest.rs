//! The SHA-256 of a file, as lower-case hex: `anybipe eval` records it for the policy it
//! evaluated and `anybipe deploy` compares it with the file it is about to run, so a verdict is
//! never carried over to another policy that happens to have the same path.
use crate::RunFileError;
use sha2::{Digest, Sha256};
use std::io::Read;
use std::path::Path;

/// The SHA-256 of the file at `path` (64 lower-case hex digits).
pub fn sha256_file(path: &Path) -> Result<String, RunFileError> {
    let io = |source| RunFileError::Io {
        path: path.to_path_buf(),
        source,
    };
    let mut file = std::fs::File::open(path).map_err(io)?;
    let mut hasher = Sha256::new();
    let mut buf = vec![0u8; 1 << 16];
    loop {
        let n = file.read(&mut buf).map_err(io)?;
        if n == 0 {
            break;
        }
        hasher.update(&buf[..n]);
    }
    Ok(hex(&hasher.finalize()))
}

/// `bytes` as lower-case hex, two digits a byte (how digests and DDS GUIDs are printed).
pub fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_digest_is_sha256_as_published() {
        // FIPS 180-2's test vector "abc", and the empty input.
        let dir = std::env::temp_dir().join(format!("anybipe_digest_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let abc = dir.join("abc");
        std::fs::write(&abc, b"abc").unwrap();
        assert_eq!(
            sha256_file(&abc).unwrap(),
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
        );
        let empty = dir.join("empty");
        std::fs::write(&empty, b"").unwrap();
        assert_eq!(
            sha256_file(&empty).unwrap(),
            "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855"
        );
        let missing = dir.join("missing");
        assert_eq!(sha256_file(&missing).unwrap_err().path(), missing);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
