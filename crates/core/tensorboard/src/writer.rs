//! TensorBoard event-file writer.
//!
//! An event file is a sequence of TFRecords, each holding one serialized `tensorflow.Event`
//! protobuf. A record is framed as
//!
//! ```text
//! u64 length (little endian) | u32 masked_crc32c(length bytes) | data | u32 masked_crc32c(data)
//! ```
//!
//! with `masked(crc) = ((crc >> 15) | (crc << 17)) + 0xa282ead8`. The few protobuf messages needed
//! (`Event`, `Summary`, `Summary.Value`, `SummaryMetadata`, `TensorProto`) are encoded by hand
//! below, so no code generator is needed. Field numbers follow tensorflow's
//! `core/util/event.proto`, `core/framework/summary.proto` and `core/framework/tensor.proto`.

use std::fs::{File, OpenOptions};
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};
use std::time::{SystemTime, UNIX_EPOCH};

/// Errors of the event writer. Every I/O error names the file or folder involved.
#[derive(Debug, thiserror::Error)]
pub enum TbError {
    #[error("cannot create TensorBoard log folder {path}: {source}")]
    CreateDir {
        path: PathBuf,
        #[source]
        source: io::Error,
    },
    #[error("cannot create TensorBoard event file {path}: {source}")]
    CreateFile {
        path: PathBuf,
        #[source]
        source: io::Error,
    },
    #[error("cannot write TensorBoard event file {path}: {source}")]
    Write {
        path: PathBuf,
        #[source]
        source: io::Error,
    },
}

/// Writes one TensorBoard event file (`events.out.tfevents.<secs>.<host>.anybipe`).
///
/// Records go through a [`BufWriter`]; call [`EventWriter::flush`] to make them visible to a
/// running TensorBoard. The writer flushes when dropped (errors on drop are ignored).
pub struct EventWriter {
    path: PathBuf,
    out: BufWriter<File>,
    /// Reused scratch buffers: the serialized event and the framed record.
    event_buf: Vec<u8>,
    record_buf: Vec<u8>,
}

impl std::fmt::Debug for EventWriter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("EventWriter")
            .field("path", &self.path)
            .finish_non_exhaustive()
    }
}

impl EventWriter {
    /// Creates `dir` (and its parents) if needed, opens a new event file in it and writes the
    /// `brain.Event:2` file-version event. Never overwrites an existing file: if the name is
    /// taken (two writers in the same second), a `.1`, `.2`, ... suffix is added.
    pub fn create(dir: &Path) -> Result<Self, TbError> {
        std::fs::create_dir_all(dir).map_err(|source| TbError::CreateDir {
            path: dir.to_path_buf(),
            source,
        })?;
        let secs = SystemTime::now()
            .duration_since(UNIX_EPOCH)
            .map(|d| d.as_secs())
            .unwrap_or(0);
        let base = format!("events.out.tfevents.{secs}.{}.anybipe", hostname());
        let mut attempt = 0u32;
        let (path, file) = loop {
            let name = if attempt == 0 {
                base.clone()
            } else {
                format!("{base}.{attempt}")
            };
            let path = dir.join(name);
            match OpenOptions::new().write(true).create_new(true).open(&path) {
                Ok(file) => break (path, file),
                Err(e) if e.kind() == io::ErrorKind::AlreadyExists && attempt < 1000 => {
                    attempt += 1
                }
                Err(source) => return Err(TbError::CreateFile { path, source }),
            }
        };
        let mut writer = EventWriter {
            path,
            out: BufWriter::new(file),
            event_buf: Vec::with_capacity(256),
            record_buf: Vec::with_capacity(256),
        };
        encode_event_header(&mut writer.event_buf, wall_time(), 0);
        put_bytes_field(&mut writer.event_buf, EVENT_FILE_VERSION, b"brain.Event:2");
        writer.write_record()?;
        writer.flush()?;
        Ok(writer)
    }

    /// Path of the event file being written.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Logs a scalar (`Summary.Value.simple_value`), shown in TensorBoard's scalars tab.
    pub fn add_scalar(&mut self, tag: &str, step: i64, value: f32) -> Result<(), TbError> {
        let mut v = Vec::with_capacity(tag.len() + 8);
        put_bytes_field(&mut v, VALUE_TAG, tag.as_bytes());
        put_key(&mut v, VALUE_SIMPLE_VALUE, WIRE_FIXED32);
        v.extend_from_slice(&value.to_le_bytes());
        self.write_summary_event(step, &v)
    }

    /// Logs a text summary (a scalar string tensor with plugin `text`), shown in TensorBoard's
    /// text tab. TensorBoard renders the text as Markdown, so a hyperparameter table written as
    /// Markdown shows as a table.
    pub fn add_text(&mut self, tag: &str, step: i64, text: &str) -> Result<(), TbError> {
        // SummaryMetadata { plugin_data { plugin_name: "text" }, data_class: DATA_CLASS_TENSOR }
        let mut plugin_data = Vec::new();
        put_bytes_field(&mut plugin_data, PLUGIN_DATA_PLUGIN_NAME, b"text");
        let mut metadata = Vec::new();
        put_bytes_field(&mut metadata, METADATA_PLUGIN_DATA, &plugin_data);
        put_varint_field(&mut metadata, METADATA_DATA_CLASS, DATA_CLASS_TENSOR);
        // TensorProto { dtype: DT_STRING, tensor_shape: {} (a scalar), string_val: [text] }
        let mut tensor = Vec::with_capacity(text.len() + 16);
        put_varint_field(&mut tensor, TENSOR_DTYPE, DT_STRING);
        put_bytes_field(&mut tensor, TENSOR_SHAPE, &[]);
        put_bytes_field(&mut tensor, TENSOR_STRING_VAL, text.as_bytes());

        let mut v = Vec::with_capacity(tag.len() + text.len() + 32);
        put_bytes_field(&mut v, VALUE_TAG, tag.as_bytes());
        put_bytes_field(&mut v, VALUE_TENSOR, &tensor);
        put_bytes_field(&mut v, VALUE_METADATA, &metadata);
        self.write_summary_event(step, &v)
    }

    /// Flushes buffered records to the file.
    pub fn flush(&mut self) -> Result<(), TbError> {
        self.out.flush().map_err(|source| TbError::Write {
            path: self.path.clone(),
            source,
        })
    }

    /// Wraps one encoded `Summary.Value` into `Event { wall_time, step, summary { value } }`.
    fn write_summary_event(&mut self, step: i64, value: &[u8]) -> Result<(), TbError> {
        let mut event = std::mem::take(&mut self.event_buf);
        event.clear();
        encode_event_header(&mut event, wall_time(), step);
        // Summary { repeated Value value = 1 } holding one value: its length is the value's
        // length plus the value's own key and length prefix.
        let summary_len = 1 + varint_len(value.len() as u64) + value.len();
        put_key(&mut event, EVENT_SUMMARY, WIRE_LEN);
        put_varint(&mut event, summary_len as u64);
        put_bytes_field(&mut event, SUMMARY_VALUE, value);
        self.event_buf = event;
        self.write_record()
    }

    /// Frames `self.event_buf` as a TFRecord and writes it.
    fn write_record(&mut self) -> Result<(), TbError> {
        frame_record(&self.event_buf, &mut self.record_buf);
        self.out
            .write_all(&self.record_buf)
            .map_err(|source| TbError::Write {
                path: self.path.clone(),
                source,
            })
    }
}

impl Drop for EventWriter {
    fn drop(&mut self) {
        let _ = self.out.flush();
    }
}

fn wall_time() -> f64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_secs_f64())
        .unwrap_or(0.0)
}

/// The host name for the file name, restricted to `[A-Za-z0-9._-]`. Asked of the kernel
/// (`gethostname`), not read from `/proc` or `/etc`: a sandboxed run can read neither.
fn hostname() -> String {
    let mut buf = [0u8; 256];
    // SAFETY: the buffer is valid for its length; gethostname writes at most that many bytes.
    let ok = unsafe { libc::gethostname(buf.as_mut_ptr().cast(), buf.len()) } == 0;
    let len = buf.iter().position(|&b| b == 0).unwrap_or(buf.len());
    let raw = if ok {
        String::from_utf8_lossy(&buf[..len]).into_owned()
    } else {
        String::new()
    };
    let clean: String = raw
        .trim()
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '.' || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect();
    if clean.is_empty() {
        "localhost".to_string()
    } else {
        clean
    }
}

// ---------------------------------------------------------------------------------------------
// TFRecord framing and CRC32C
// ---------------------------------------------------------------------------------------------

/// Frames `data` as a TFRecord into `out` (cleared first).
fn frame_record(data: &[u8], out: &mut Vec<u8>) {
    out.clear();
    let len = (data.len() as u64).to_le_bytes();
    out.extend_from_slice(&len);
    out.extend_from_slice(&masked_crc32c(&len).to_le_bytes());
    out.extend_from_slice(data);
    out.extend_from_slice(&masked_crc32c(data).to_le_bytes());
}

/// CRC32C lookup table (Castagnoli, reflected polynomial 0x82F63B78), built at compile time.
const CRC32C_TABLE: [u32; 256] = {
    let mut table = [0u32; 256];
    let mut i = 0;
    while i < 256 {
        let mut crc = i as u32;
        let mut bit = 0;
        while bit < 8 {
            crc = if crc & 1 != 0 {
                (crc >> 1) ^ 0x82F6_3B78
            } else {
                crc >> 1
            };
            bit += 1;
        }
        table[i] = crc;
        i += 1;
    }
    table
};

/// CRC32C (Castagnoli) of `data`.
fn crc32c(data: &[u8]) -> u32 {
    let mut crc = !0u32;
    for &b in data {
        crc = CRC32C_TABLE[((crc ^ b as u32) & 0xFF) as usize] ^ (crc >> 8);
    }
    !crc
}

/// The masked CRC TFRecord stores.
pub(crate) fn masked_crc32c(data: &[u8]) -> u32 {
    let crc = crc32c(data);
    crc.rotate_right(15).wrapping_add(0xa282_ead8)
}

// ---------------------------------------------------------------------------------------------
// Minimal protobuf encoder
// ---------------------------------------------------------------------------------------------

const WIRE_VARINT: u32 = 0;
const WIRE_FIXED64: u32 = 1;
const WIRE_LEN: u32 = 2;
const WIRE_FIXED32: u32 = 5;

// tensorflow.Event
const EVENT_WALL_TIME: u32 = 1; // double
const EVENT_STEP: u32 = 2; // int64
const EVENT_FILE_VERSION: u32 = 3; // string
const EVENT_SUMMARY: u32 = 5; // Summary
// tensorflow.Summary
const SUMMARY_VALUE: u32 = 1; // repeated Value
// tensorflow.Summary.Value
const VALUE_TAG: u32 = 1; // string
const VALUE_SIMPLE_VALUE: u32 = 2; // float
const VALUE_TENSOR: u32 = 8; // TensorProto
const VALUE_METADATA: u32 = 9; // SummaryMetadata
// tensorflow.SummaryMetadata
const METADATA_PLUGIN_DATA: u32 = 1; // PluginData
const METADATA_DATA_CLASS: u32 = 4; // DataClass enum
const DATA_CLASS_TENSOR: u64 = 2;
// tensorflow.SummaryMetadata.PluginData
const PLUGIN_DATA_PLUGIN_NAME: u32 = 1; // string
// tensorflow.TensorProto
const TENSOR_DTYPE: u32 = 1; // DataType enum
const TENSOR_SHAPE: u32 = 2; // TensorShapeProto
const TENSOR_STRING_VAL: u32 = 8; // repeated bytes
const DT_STRING: u64 = 7;

fn put_varint(buf: &mut Vec<u8>, mut v: u64) {
    while v >= 0x80 {
        buf.push((v as u8) | 0x80);
        v >>= 7;
    }
    buf.push(v as u8);
}

fn varint_len(mut v: u64) -> usize {
    let mut n = 1;
    while v >= 0x80 {
        v >>= 7;
        n += 1;
    }
    n
}

fn put_key(buf: &mut Vec<u8>, field: u32, wire: u32) {
    put_varint(buf, ((field as u64) << 3) | wire as u64);
}

fn put_varint_field(buf: &mut Vec<u8>, field: u32, v: u64) {
    put_key(buf, field, WIRE_VARINT);
    put_varint(buf, v);
}

/// A length-delimited field: strings, bytes and embedded messages.
fn put_bytes_field(buf: &mut Vec<u8>, field: u32, bytes: &[u8]) {
    put_key(buf, field, WIRE_LEN);
    put_varint(buf, bytes.len() as u64);
    buf.extend_from_slice(bytes);
}

/// `wall_time` and `step` of an `Event` (int64 is a two's-complement varint, so a negative step
/// takes ten bytes, as protobuf specifies).
fn encode_event_header(buf: &mut Vec<u8>, wall_time: f64, step: i64) {
    put_key(buf, EVENT_WALL_TIME, WIRE_FIXED64);
    buf.extend_from_slice(&wall_time.to_le_bytes());
    put_varint_field(buf, EVENT_STEP, step as u64);
}

#[cfg(test)]
mod tests {
    use super::*;

    fn temp_dir(name: &str) -> PathBuf {
        std::env::temp_dir().join(format!(
            "anybipe-tb-{name}-{}-{}",
            std::process::id(),
            SystemTime::now()
                .duration_since(UNIX_EPOCH)
                .unwrap()
                .as_nanos()
        ))
    }

    use crate::reader::{Field, decode, records, varint};

    fn bytes_of(fields: &[(u32, Field)], field: u32) -> Vec<u8> {
        fields
            .iter()
            .find_map(|(n, f)| match f {
                Field::Bytes(b) if *n == field => Some(b.clone()),
                _ => None,
            })
            .unwrap_or_else(|| panic!("no bytes field {field} in {fields:?}"))
    }

    fn varint_of(fields: &[(u32, Field)], field: u32) -> u64 {
        fields
            .iter()
            .find_map(|(n, f)| match f {
                Field::Varint(v) if *n == field => Some(*v),
                _ => None,
            })
            .unwrap_or_else(|| panic!("no varint field {field} in {fields:?}"))
    }

    #[test]
    fn crc32c_check_value() {
        assert_eq!(crc32c(b"123456789"), 0xE306_9283);
        assert_eq!(crc32c(b""), 0);
        // RFC 3720 B.4: 32 bytes of zeros.
        assert_eq!(crc32c(&[0u8; 32]), 0x8A91_36AA);
        assert_eq!(crc32c(&[0xFFu8; 32]), 0x62A8_AB43);
    }

    #[test]
    fn varints() {
        let mut b = Vec::new();
        put_varint(&mut b, 300);
        assert_eq!(b, [0xAC, 0x02]);
        for v in [0u64, 1, 127, 128, 16383, 16384, u32::MAX as u64, u64::MAX] {
            let mut b = Vec::new();
            put_varint(&mut b, v);
            assert_eq!(b.len(), varint_len(v));
            let mut at = 0;
            assert_eq!(varint(&b, &mut at), Some(v));
        }
        let mut b = Vec::new();
        put_varint(&mut b, -1i64 as u64);
        assert_eq!(b.len(), 10);
    }

    #[test]
    fn writes_framed_events() {
        let dir = temp_dir("framed");
        let path;
        {
            let mut w = EventWriter::create(&dir).unwrap();
            path = w.path().to_path_buf();
            let name = path.file_name().unwrap().to_str().unwrap();
            assert!(name.starts_with("events.out.tfevents."), "{name}");
            assert!(name.ends_with(".anybipe"), "{name}");
            w.add_scalar("Train/mean_reward", 3, 1.5).unwrap();
            w.add_scalar("Loss/value_function", -2, 0.0).unwrap();
            w.add_text("hparams", 0, "| key | value |\n|---|---|\n| lr | 0.001 |")
                .unwrap();
            // dropped here: flushes
        }
        let bytes = std::fs::read(&path).unwrap();
        let records = records(&bytes).unwrap();
        assert_eq!(records.len(), 4);
        let decode = |b: &[u8]| decode(b).unwrap();

        let first = decode(records[0]);
        assert_eq!(bytes_of(&first, EVENT_FILE_VERSION), b"brain.Event:2");
        match first[0] {
            (EVENT_WALL_TIME, Field::Fixed64(b)) => {
                let t = f64::from_le_bytes(b);
                assert!((wall_time() - t).abs() < 3600.0, "wall time {t}");
            }
            ref other => panic!("{other:?}"),
        }

        let scalar = decode(records[1]);
        assert_eq!(varint_of(&scalar, EVENT_STEP), 3);
        let summary = decode(&bytes_of(&scalar, EVENT_SUMMARY));
        let value = decode(&bytes_of(&summary, SUMMARY_VALUE));
        assert_eq!(bytes_of(&value, VALUE_TAG), b"Train/mean_reward");
        match value[1] {
            (VALUE_SIMPLE_VALUE, Field::Fixed32(b)) => assert_eq!(f32::from_le_bytes(b), 1.5),
            ref other => panic!("{other:?}"),
        }

        let negative = decode(records[2]);
        assert_eq!(varint_of(&negative, EVENT_STEP) as i64, -2);

        let text = decode(records[3]);
        let summary = decode(&bytes_of(&text, EVENT_SUMMARY));
        let value = decode(&bytes_of(&summary, SUMMARY_VALUE));
        assert_eq!(bytes_of(&value, VALUE_TAG), b"hparams");
        let metadata = decode(&bytes_of(&value, VALUE_METADATA));
        let plugin = decode(&bytes_of(&metadata, METADATA_PLUGIN_DATA));
        assert_eq!(bytes_of(&plugin, PLUGIN_DATA_PLUGIN_NAME), b"text");
        let tensor = decode(&bytes_of(&value, VALUE_TENSOR));
        assert_eq!(varint_of(&tensor, TENSOR_DTYPE), DT_STRING);
        assert_eq!(
            bytes_of(&tensor, TENSOR_STRING_VAL),
            b"| key | value |\n|---|---|\n| lr | 0.001 |"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn two_writers_same_second_do_not_collide() {
        let dir = temp_dir("collide");
        let a = EventWriter::create(&dir).unwrap();
        let b = EventWriter::create(&dir).unwrap();
        assert_ne!(a.path(), b.path());
        drop((a, b));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn io_errors_name_the_path() {
        let dir = temp_dir("err");
        std::fs::create_dir_all(dir.parent().unwrap()).unwrap();
        // A file where the folder should be.
        std::fs::write(&dir, b"x").unwrap();
        let err = EventWriter::create(&dir.join("sub")).unwrap_err();
        assert!(
            err.to_string().contains(&dir.display().to_string()),
            "{err}"
        );
        std::fs::remove_file(&dir).unwrap();
    }
}
