//! A small binary codec (little-endian, length-prefixed) for env snapshots and trainer checkpoints:
//! exact bit patterns, so a restored run continues bit for bit.
use crate::error::SimError;
use std::path::Path;

/// Values that can be written and read back exactly.
pub trait Codec: Sized {
    fn put(&self, w: &mut Writer);
    fn get(r: &mut Reader) -> Result<Self, CodecError>;
}

/// A snapshot that does not fit what reads it.
#[derive(Debug, thiserror::Error)]
#[error("snapshot is corrupt or from another version: {0}")]
pub struct CodecError(pub String);

impl From<CodecError> for SimError {
    fn from(e: CodecError) -> Self {
        SimError::Model {
            path: Path::new("<snapshot>").to_path_buf(),
            message: e.0,
        }
    }
}

/// Appends values to a byte buffer.
#[derive(Default)]
pub struct Writer {
    pub bytes: Vec<u8>,
}

impl Writer {
    pub fn new() -> Self {
        Self::default()
    }
    pub fn put<T: Codec>(&mut self, v: &T) -> &mut Self {
        v.put(self);
        self
    }
    fn raw(&mut self, b: &[u8]) {
        self.bytes.extend_from_slice(b);
    }
}

/// Reads values back in the order they were written.
pub struct Reader<'a> {
    bytes: &'a [u8],
    pos: usize,
}

impl<'a> Reader<'a> {
    pub fn new(bytes: &'a [u8]) -> Self {
        Self { bytes, pos: 0 }
    }
    pub fn get<T: Codec>(&mut self) -> Result<T, CodecError> {
        T::get(self)
    }
    fn take(&mut self, n: usize) -> Result<&'a [u8], CodecError> {
        let end = self
            .pos
            .checked_add(n)
            .filter(|e| *e <= self.bytes.len())
            .ok_or_else(|| CodecError(format!("truncated at byte {}", self.pos)))?;
        let out = &self.bytes[self.pos..end];
        self.pos = end;
        Ok(out)
    }
    /// Whether everything was read.
    pub fn is_done(&self) -> bool {
        self.pos == self.bytes.len()
    }
}

macro_rules! num {
    ($($t:ty),*) => {$(
        impl Codec for $t {
            fn put(&self, w: &mut Writer) { w.raw(&self.to_le_bytes()); }
            fn get(r: &mut Reader) -> Result<Self, CodecError> {
                let b = r.take(std::mem::size_of::<$t>())?;
                Ok(<$t>::from_le_bytes(b.try_into().expect("sized")))
            }
        }
    )*};
}
num!(u8, f32, f64, u32, u64, i64);

impl Codec for usize {
    fn put(&self, w: &mut Writer) {
        (*self as u64).put(w)
    }
    fn get(r: &mut Reader) -> Result<Self, CodecError> {
        Ok(u64::get(r)? as usize)
    }
}

impl Codec for bool {
    fn put(&self, w: &mut Writer) {
        w.raw(&[*self as u8])
    }
    fn get(r: &mut Reader) -> Result<Self, CodecError> {
        match r.take(1)?[0] {
            0 => Ok(false),
            1 => Ok(true),
            b => Err(CodecError(format!("bad bool byte {b}"))),
        }
    }
}

impl<T: Codec, const N: usize> Codec for [T; N] {
    fn put(&self, w: &mut Writer) {
        self.iter().for_each(|x| x.put(w))
    }
    fn get(r: &mut Reader) -> Result<Self, CodecError> {
        let v: Vec<T> = (0..N).map(|_| T::get(r)).collect::<Result<_, _>>()?;
        v.try_into().map_err(|_| CodecError("array length".into()))
    }
}

impl<T: Codec> Codec for Vec<T> {
    fn put(&self, w: &mut Writer) {
        self.len().put(w);
        self.iter().for_each(|x| x.put(w))
    }
    fn get(r: &mut Reader) -> Result<Self, CodecError> {
        let n = usize::get(r)?;
        if n > r.bytes.len() {
            return Err(CodecError(format!("implausible length {n}")));
        }
        (0..n).map(|_| T::get(r)).collect()
    }
}

impl Codec for String {
    fn put(&self, w: &mut Writer) {
        self.len().put(w);
        w.raw(self.as_bytes());
    }
    fn get(r: &mut Reader) -> Result<Self, CodecError> {
        let n = usize::get(r)?;
        let b = r.take(n)?;
        String::from_utf8(b.to_vec()).map_err(|e| CodecError(e.to_string()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::{any, prop_assert_eq, proptest};

    proptest! {
        #[test]
        fn values_roundtrip_bit_for_bit(a in any::<f32>(), b in any::<Vec<f32>>(), c in any::<[u64; 4]>(), d in any::<Vec<bool>>(), s in ".*") {
            let mut w = Writer::new();
            w.put(&a).put(&b).put(&c).put(&d).put(&s.to_string());
            let mut r = Reader::new(&w.bytes);
            prop_assert_eq!(r.get::<f32>().unwrap().to_bits(), a.to_bits());
            let b2: Vec<f32> = r.get().unwrap();
            prop_assert_eq!(b2.iter().map(|x| x.to_bits()).collect::<Vec<_>>(), b.iter().map(|x| x.to_bits()).collect::<Vec<_>>());
            prop_assert_eq!(r.get::<[u64; 4]>().unwrap(), c);
            prop_assert_eq!(r.get::<Vec<bool>>().unwrap(), d);
            prop_assert_eq!(r.get::<String>().unwrap(), s);
            prop_assert_eq!(r.is_done(), true);
        }

        #[test]
        fn truncated_input_is_an_error_not_a_panic(b in any::<Vec<u64>>(), cut in 0usize..64) {
            let mut w = Writer::new();
            w.put(&b);
            let n = w.bytes.len().saturating_sub(cut + 1);
            let mut r = Reader::new(&w.bytes[..n]);
            prop_assert_eq!(r.get::<Vec<u64>>().is_err(), true);
        }
    }
}
