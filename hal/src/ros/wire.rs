//! ROS 1 message serialisation: little-endian primitives, `u32`-length-prefixed strings and
//! variable arrays, fixed arrays without a prefix (the `genpy`/`roscpp` wire format).

use std::string::String;
use std::vec::Vec;

/// Why a message could not be decoded.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum DecodeError {
    /// The bytes ended inside a field.
    Truncated,
    /// A length prefix larger than what is left of the message.
    Length(usize),
    /// A string that is not UTF-8.
    Utf8,
    /// Bytes left over after the last field.
    Trailing(usize),
}

impl core::fmt::Display for DecodeError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            DecodeError::Truncated => f.write_str("message truncated"),
            DecodeError::Length(n) => write!(f, "a length prefix of {n} overruns the message"),
            DecodeError::Utf8 => f.write_str("a string is not UTF-8"),
            DecodeError::Trailing(n) => write!(f, "{n} bytes after the last field"),
        }
    }
}

impl std::error::Error for DecodeError {}

/// Appends fields to a message.
#[derive(Debug, Default)]
pub struct Writer {
    buf: Vec<u8>,
}

impl Writer {
    /// An empty message.
    pub fn new() -> Self {
        Self::default()
    }
    /// The bytes written.
    pub fn into_bytes(self) -> Vec<u8> {
        self.buf
    }
    /// `uint8` / `bool`.
    pub fn u8(&mut self, v: u8) {
        self.buf.push(v);
    }
    /// `uint32`.
    pub fn u32(&mut self, v: u32) {
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    /// `int32`.
    pub fn i32(&mut self, v: i32) {
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    /// `float64`.
    pub fn f64(&mut self, v: f64) {
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    /// A length prefix (ROS lengths are `uint32`; longer sequences do not exist on the wire).
    pub fn len(&mut self, n: usize) {
        self.u32(u32::try_from(n).unwrap_or(u32::MAX));
    }
    /// `string`.
    pub fn string(&mut self, s: &str) {
        self.len(s.len());
        self.buf.extend_from_slice(s.as_bytes());
    }
    /// `float64[]` (prefixed) or, with `fixed`, `float64[N]` (not prefixed).
    pub fn f64s(&mut self, v: &[f64], fixed: bool) {
        if !fixed {
            self.len(v.len());
        }
        for &x in v {
            self.f64(x);
        }
    }
    /// `string[]`.
    pub fn strings<S: AsRef<str>>(&mut self, v: &[S]) {
        self.len(v.len());
        for s in v {
            self.string(s.as_ref());
        }
    }
    /// `uint8[]`.
    pub fn bytes(&mut self, v: &[u8]) {
        self.len(v.len());
        self.buf.extend_from_slice(v);
    }
    /// `time` / `duration` (seconds, nanoseconds).
    pub fn time(&mut self, t: Time) {
        self.u32(t.sec);
        self.u32(t.nsec);
    }
}

/// Reads fields from a message.
#[derive(Debug)]
pub struct Reader<'a> {
    rest: &'a [u8],
}

impl<'a> Reader<'a> {
    /// Reads `bytes`.
    pub fn new(bytes: &'a [u8]) -> Self {
        Self { rest: bytes }
    }
    fn take(&mut self, n: usize) -> Result<&'a [u8], DecodeError> {
        if n > self.rest.len() {
            return Err(DecodeError::Truncated);
        }
        let (a, b) = self.rest.split_at(n);
        self.rest = b;
        Ok(a)
    }
    fn array<const N: usize>(&mut self) -> Result<[u8; N], DecodeError> {
        let mut a = [0u8; N];
        a.copy_from_slice(self.take(N)?);
        Ok(a)
    }
    /// `uint8` / `bool`.
    pub fn u8(&mut self) -> Result<u8, DecodeError> {
        Ok(self.array::<1>()?[0])
    }
    /// `uint32`.
    pub fn u32(&mut self) -> Result<u32, DecodeError> {
        Ok(u32::from_le_bytes(self.array()?))
    }
    /// `int32`.
    pub fn i32(&mut self) -> Result<i32, DecodeError> {
        Ok(i32::from_le_bytes(self.array()?))
    }
    /// `float64`.
    pub fn f64(&mut self) -> Result<f64, DecodeError> {
        Ok(f64::from_le_bytes(self.array()?))
    }
    /// A length prefix of elements `elem` bytes long at least, checked against what is left.
    pub fn len(&mut self, elem: usize) -> Result<usize, DecodeError> {
        let n = self.u32()? as usize;
        if n.saturating_mul(elem.max(1)) > self.rest.len() {
            return Err(DecodeError::Length(n));
        }
        Ok(n)
    }
    /// `string`.
    pub fn string(&mut self) -> Result<String, DecodeError> {
        let n = self.len(1)?;
        let b = self.take(n)?;
        String::from_utf8(b.to_vec()).map_err(|_| DecodeError::Utf8)
    }
    /// `float64[]`.
    pub fn f64s(&mut self) -> Result<Vec<f64>, DecodeError> {
        let n = self.len(8)?;
        (0..n).map(|_| self.f64()).collect()
    }
    /// `float64[N]`.
    pub fn f64_array<const N: usize>(&mut self) -> Result<[f64; N], DecodeError> {
        let mut a = [0.0; N];
        for x in &mut a {
            *x = self.f64()?;
        }
        Ok(a)
    }
    /// `string[]`.
    pub fn strings(&mut self) -> Result<Vec<String>, DecodeError> {
        let n = self.len(4)?;
        (0..n).map(|_| self.string()).collect()
    }
    /// `uint8[]`, borrowed.
    pub fn bytes(&mut self) -> Result<&'a [u8], DecodeError> {
        let n = self.len(1)?;
        self.take(n)
    }
    /// `time` / `duration`.
    pub fn time(&mut self) -> Result<Time, DecodeError> {
        Ok(Time { sec: self.u32()?, nsec: self.u32()? })
    }
    /// Fails unless every byte was read.
    pub fn finish(self) -> Result<(), DecodeError> {
        if self.rest.is_empty() { Ok(()) } else { Err(DecodeError::Trailing(self.rest.len())) }
    }
}

/// A ROS `time` (wall clock unless the graph runs on `/use_sim_time`) or `duration`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord)]
pub struct Time {
    /// Seconds.
    pub sec: u32,
    /// Nanoseconds.
    pub nsec: u32,
}

impl Time {
    /// The time `s` seconds after the epoch (negative and non-finite: zero).
    pub fn from_secs_f64(s: f64) -> Self {
        if !(s.is_finite() && s > 0.0) {
            return Self::default();
        }
        let sec = s.floor();
        let nsec = ((s - sec) * 1e9).round().min(999_999_999.0);
        Self { sec: sec.min(f64::from(u32::MAX)) as u32, nsec: nsec as u32 }
    }
    /// Seconds since the epoch.
    pub fn as_secs_f64(self) -> f64 {
        f64::from(self.sec) + f64::from(self.nsec) * 1e-9
    }
    /// The wall clock now.
    pub fn now() -> Self {
        let d =
            std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap_or_default();
        Self { sec: u32::try_from(d.as_secs()).unwrap_or(u32::MAX), nsec: d.subsec_nanos() }
    }
    /// Whether this is ROS's "no stamp".
    pub fn is_zero(self) -> bool {
        self.sec == 0 && self.nsec == 0
    }
}
