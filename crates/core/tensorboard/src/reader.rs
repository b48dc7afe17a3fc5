//! TensorBoard event-file reader: the scalars of a training folder, for the run report's curves.
//!
//! Reads the TFRecord framing and the few `Event` fields [`crate::writer`] writes (any other
//! field is skipped by its wire type, so files of other writers read too). A record cut short at
//! the end of a file (a run killed mid-write) ends that file; a bad CRC is an error naming the file
//! and offset. Several files in one folder (a resumed run opens a new one) are read in the order
//! they were created, and a step logged again by a later file replaces the earlier value.
use crate::writer::masked_crc32c;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// An event file that cannot be read.
#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    #[error("cannot read TensorBoard events {path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}: record at byte {offset}: {message}")]
    Corrupt {
        path: PathBuf,
        offset: usize,
        message: String,
    },
}

/// Scalar series by tag, each sorted by step.
pub type Scalars = BTreeMap<String, Vec<(i64, f32)>>;

/// One decoded protobuf field.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum Field {
    Varint(u64),
    Fixed64([u8; 8]),
    Fixed32([u8; 4]),
    Bytes(Vec<u8>),
}

/// A base-128 varint at `at`, advancing it.
pub(crate) fn varint(b: &[u8], at: &mut usize) -> Option<u64> {
    let mut v = 0u64;
    for shift in (0..64).step_by(7) {
        let byte = *b.get(*at)?;
        *at += 1;
        v |= u64::from(byte & 0x7F) << shift;
        if byte & 0x80 == 0 {
            return Some(v);
        }
    }
    None
}

fn take<'a>(b: &'a [u8], at: &mut usize, n: usize) -> Option<&'a [u8]> {
    let s = b.get(*at..at.checked_add(n)?)?;
    *at += n;
    Some(s)
}

/// The fields of one protobuf message, or `None` when it is malformed.
pub(crate) fn decode(b: &[u8]) -> Option<Vec<(u32, Field)>> {
    let mut at = 0;
    let mut out = Vec::new();
    while at < b.len() {
        let key = varint(b, &mut at)?;
        let field = u32::try_from(key >> 3).ok()?;
        let f = match key & 7 {
            0 => Field::Varint(varint(b, &mut at)?),
            1 => Field::Fixed64(take(b, &mut at, 8)?.try_into().ok()?),
            2 => {
                let n = usize::try_from(varint(b, &mut at)?).ok()?;
                Field::Bytes(take(b, &mut at, n)?.to_vec())
            }
            5 => Field::Fixed32(take(b, &mut at, 4)?.try_into().ok()?),
            _ => return None,
        };
        out.push((field, f));
    }
    Some(out)
}

/// The records of a TFRecord stream with both CRCs checked; a record cut short at the end stops
/// the stream (`Err((offset, why))` for a damaged one).
pub(crate) fn records(bytes: &[u8]) -> Result<Vec<&[u8]>, (usize, String)> {
    let mut out = Vec::new();
    let mut at = 0;
    while at + 12 <= bytes.len() {
        let len_bytes = &bytes[at..at + 8];
        let stored = u32::from_le_bytes(bytes[at + 8..at + 12].try_into().expect("4 bytes"));
        if stored != masked_crc32c(len_bytes) {
            return Err((at, "length CRC mismatch".into()));
        }
        let len = u64::from_le_bytes(len_bytes.try_into().expect("8 bytes"));
        let Some(end) = usize::try_from(len)
            .ok()
            .and_then(|l| (at + 16).checked_add(l))
        else {
            return Err((at, format!("impossible length {len}")));
        };
        if end > bytes.len() {
            break; // cut short by a kill: the file ends here
        }
        let data = &bytes[at + 12..end - 4];
        let stored = u32::from_le_bytes(bytes[end - 4..end].try_into().expect("4 bytes"));
        if stored != masked_crc32c(data) {
            return Err((at, "data CRC mismatch".into()));
        }
        out.push(data);
        at = end;
    }
    Ok(out)
}

fn bytes(fields: &[(u32, Field)], n: u32) -> impl Iterator<Item = &[u8]> {
    fields.iter().filter_map(move |(k, f)| match f {
        Field::Bytes(b) if *k == n => Some(b.as_slice()),
        _ => None,
    })
}

/// `(tag, step, value)` of every simple-value scalar in one event.
fn scalars_of(event: &[u8]) -> Option<Vec<(String, i64, f32)>> {
    let fields = decode(event)?;
    let step = fields
        .iter()
        .find_map(|(k, f)| match f {
            Field::Varint(v) if *k == 2 => Some(*v as i64),
            _ => None,
        })
        .unwrap_or(0);
    let mut out = Vec::new();
    for summary in bytes(&fields, 5) {
        for value in bytes(&decode(summary)?, 1) {
            let v = decode(value)?;
            let tag = bytes(&v, 1)
                .next()
                .map(|t| String::from_utf8_lossy(t).into_owned());
            let simple = v.iter().find_map(|(k, f)| match f {
                Field::Fixed32(b) if *k == 2 => Some(f32::from_le_bytes(*b)),
                _ => None,
            });
            if let (Some(tag), Some(x)) = (tag, simple) {
                out.push((tag, step, x));
            }
        }
    }
    Some(out)
}

/// The event files of `dir` in the order they were written (creation second, then the `.N`
/// suffix a writer adds when the name was taken).
fn event_files(dir: &Path) -> Result<Vec<PathBuf>, ReadError> {
    let entries = std::fs::read_dir(dir).map_err(|source| ReadError::Io {
        path: dir.to_path_buf(),
        source,
    })?;
    let mut files: Vec<(u64, u64, PathBuf)> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter_map(|p| {
            let name = p.file_name()?.to_str()?.to_string();
            let rest = name.strip_prefix("events.out.tfevents.")?;
            let secs = rest.split('.').next()?.parse().ok()?;
            let suffix = rest.rsplit('.').next()?.parse().unwrap_or(0);
            Some((secs, suffix, p))
        })
        .collect();
    files.sort();
    Ok(files.into_iter().map(|(_, _, p)| p).collect())
}

/// Every scalar series of the event files in `dir` (empty when it holds none).
pub fn read_scalars(dir: &Path) -> Result<Scalars, ReadError> {
    let mut by_tag: BTreeMap<String, BTreeMap<i64, f32>> = BTreeMap::new();
    for path in event_files(dir)? {
        let data = std::fs::read(&path).map_err(|source| ReadError::Io {
            path: path.clone(),
            source,
        })?;
        let corrupt = |offset, message| ReadError::Corrupt {
            path: path.clone(),
            offset,
            message,
        };
        for record in records(&data).map_err(|(o, m)| corrupt(o, m))? {
            let found = scalars_of(record).ok_or_else(|| corrupt(0, "malformed event".into()))?;
            for (tag, step, x) in found {
                by_tag.entry(tag).or_default().insert(step, x);
            }
        }
    }
    Ok(by_tag
        .into_iter()
        .map(|(t, s)| (t, s.into_iter().collect()))
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::writer::EventWriter;
    use proptest::prelude::*;

    fn temp_dir(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("anybipe-tbread-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        d
    }

    #[test]
    fn reads_back_what_the_writer_wrote_with_a_later_file_replacing_steps() {
        let dir = temp_dir("roundtrip");
        {
            let mut w = EventWriter::create(&dir).unwrap();
            for step in 1..=5 {
                w.add_scalar("Train/mean_reward", step, step as f32)
                    .unwrap();
            }
            w.add_text("hparams", 0, "| a | b |").unwrap();
            w.add_scalar("Loss/surrogate", 2, -0.5).unwrap();
        }
        {
            // A resumed run: a second file that logs steps 4.. again.
            let mut w = EventWriter::create(&dir).unwrap();
            for step in 4..=6 {
                w.add_scalar("Train/mean_reward", step, 10.0 * step as f32)
                    .unwrap();
            }
        }
        let s = read_scalars(&dir).unwrap();
        assert_eq!(
            s["Train/mean_reward"],
            vec![
                (1, 1.0),
                (2, 2.0),
                (3, 3.0),
                (4, 40.0),
                (5, 50.0),
                (6, 60.0)
            ]
        );
        assert_eq!(s["Loss/surrogate"], vec![(2, -0.5)]);
        assert!(!s.contains_key("hparams"), "text summaries are not scalars");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_cut_record_ends_the_file_and_a_bad_crc_is_named() {
        let dir = temp_dir("cut");
        let path;
        {
            let mut w = EventWriter::create(&dir).unwrap();
            path = w.path().to_path_buf();
            w.add_scalar("a", 1, 1.0).unwrap();
            w.add_scalar("a", 2, 2.0).unwrap();
        }
        let full = std::fs::read(&path).unwrap();
        std::fs::write(&path, &full[..full.len() - 5]).unwrap();
        assert_eq!(read_scalars(&dir).unwrap()["a"], vec![(1, 1.0)]);
        let mut bad = full.clone();
        let n = bad.len();
        bad[n - 6] ^= 0xFF;
        std::fs::write(&path, &bad).unwrap();
        let e = read_scalars(&dir).unwrap_err().to_string();
        assert!(
            e.contains(&path.display().to_string()) && e.contains("CRC"),
            "{e}"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }

    proptest! {
        #[test]
        fn decode_never_panics_on_arbitrary_bytes(b in proptest::collection::vec(any::<u8>(), 0..64)) {
            let _ = decode(&b);
            let _ = records(&b);
            let _ = scalars_of(&b);
        }
    }
}
