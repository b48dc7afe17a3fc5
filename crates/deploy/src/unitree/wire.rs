//! The two byte layouts of Unitree's low-level messages, from one description of each message
//! (a [`Message`] walks its fields in order): XCDR1 little-endian as DDS carries them (each
//! primitive aligned to its size, counted from the payload's start; nested structs add nothing),
//! and the C struct layout the robot's CRC runs over (the same, plus every struct 4-aligned at
//! its start and padded to 4 at its end).

/// Visits a message's fields in declaration order.
pub trait Walker {
    fn u8(&mut self, v: &mut u8);
    fn i16(&mut self, v: &mut i16);
    fn u16(&mut self, v: &mut u16);
    fn u32(&mut self, v: &mut u32);
    fn i32(&mut self, v: &mut i32);
    fn f32(&mut self, v: &mut f32);
    /// A nested struct starts or ends (the C layout aligns there).
    fn begin(&mut self) {}
    fn end(&mut self) {}
}

/// A message (or a struct inside one): its fields, in order.
pub trait Message {
    fn walk<W: Walker>(&mut self, w: &mut W);
}

/// Walks every element of an array.
pub fn each<W: Walker, T>(w: &mut W, xs: &mut [T], f: impl Fn(&mut W, &mut T)) {
    for x in xs {
        f(w, x)
    }
}

/// Walks a nested struct.
pub fn nested<W: Walker, M: Message>(w: &mut W, m: &mut M) {
    w.begin();
    m.walk(w);
    w.end();
}

/// A byte layout to write.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Layout {
    Cdr,
    C,
}

struct Writer {
    buf: Vec<u8>,
    layout: Layout,
}

impl Writer {
    fn align(&mut self, n: usize) {
        while !self.buf.len().is_multiple_of(n) {
            self.buf.push(0);
        }
    }

    fn put(&mut self, bytes: &[u8]) {
        self.align(bytes.len());
        self.buf.extend_from_slice(bytes);
    }
}

impl Walker for Writer {
    fn u8(&mut self, v: &mut u8) {
        self.buf.push(*v);
    }
    fn i16(&mut self, v: &mut i16) {
        self.put(&v.to_le_bytes());
    }
    fn u16(&mut self, v: &mut u16) {
        self.put(&v.to_le_bytes());
    }
    fn u32(&mut self, v: &mut u32) {
        self.put(&v.to_le_bytes());
    }
    fn i32(&mut self, v: &mut i32) {
        self.put(&v.to_le_bytes());
    }
    fn f32(&mut self, v: &mut f32) {
        self.put(&v.to_le_bytes());
    }
    fn begin(&mut self) {
        if self.layout == Layout::C {
            self.align(4);
        }
    }
    fn end(&mut self) {
        if self.layout == Layout::C {
            self.align(4);
        }
    }
}

fn write<M: Message + Clone>(m: &M, layout: Layout) -> Vec<u8> {
    let mut w = Writer {
        buf: Vec::with_capacity(2200),
        layout,
    };
    w.begin();
    m.clone().walk(&mut w);
    w.end();
    w.buf
}

/// The XCDR1 payload of `m` (without the 4-byte encapsulation header the DDS layer adds).
pub fn to_cdr<M: Message + Clone>(m: &M) -> Vec<u8> {
    write(m, Layout::Cdr)
}

/// A payload that is not the message it should be.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{message}: a payload of {got} bytes, the message needs {need}")]
pub struct WireError {
    pub message: &'static str,
    pub got: usize,
    pub need: usize,
}

struct Reader<'a> {
    b: &'a [u8],
    pos: usize,
    short: bool,
}

impl Reader<'_> {
    fn take<const N: usize>(&mut self) -> [u8; N] {
        self.pos = self.pos.div_ceil(N) * N;
        match self.b.get(self.pos..self.pos + N) {
            Some(s) => {
                self.pos += N;
                s.try_into().expect("N bytes")
            }
            None => {
                self.pos += N;
                self.short = true;
                [0; N]
            }
        }
    }
}

impl Walker for Reader<'_> {
    fn u8(&mut self, v: &mut u8) {
        *v = self.take::<1>()[0];
    }
    fn i16(&mut self, v: &mut i16) {
        *v = i16::from_le_bytes(self.take());
    }
    fn u16(&mut self, v: &mut u16) {
        *v = u16::from_le_bytes(self.take());
    }
    fn u32(&mut self, v: &mut u32) {
        *v = u32::from_le_bytes(self.take());
    }
    fn i32(&mut self, v: &mut i32) {
        *v = i32::from_le_bytes(self.take());
    }
    fn f32(&mut self, v: &mut f32) {
        *v = f32::from_le_bytes(self.take());
    }
}

/// Reads an XCDR1 payload (without its header) as `M` named `message` in errors.
pub fn from_cdr<M: Message + Default>(
    payload: &[u8],
    message: &'static str,
) -> Result<M, WireError> {
    let mut m = M::default();
    let mut r = Reader {
        b: payload,
        pos: 0,
        short: false,
    };
    m.walk(&mut r);
    if r.short {
        return Err(WireError {
            message,
            got: payload.len(),
            need: r.pos,
        });
    }
    Ok(m)
}

/// The robot's CRC of `m`: CRC-32/MPEG-2 (polynomial 0x04C11DB7, initial value all ones, no
/// reflection, no final xor) over the C layout read as little-endian 32-bit words, most
/// significant bit first, every word but the last (the `crc` field itself).
pub fn crc32<M: Message + Clone>(m: &M) -> u32 {
    let bytes = write(m, Layout::C);
    let words = bytes.len() / 4 - 1;
    let mut crc = u32::MAX;
    for w in bytes.chunks_exact(4).take(words) {
        let word = u32::from_le_bytes(w.try_into().expect("4 bytes"));
        for bit in (0..32).rev() {
            let top = crc >> 31 == 1;
            crc <<= 1;
            if top != ((word >> bit) & 1 == 1) {
                crc ^= 0x04C1_1DB7;
            }
        }
    }
    crc
}
