//! The one error type of the weights module.

use core::fmt;

use super::blob::{DType, NAME_LEN};

/// A tensor name carried by an error: up to [`NAME_LEN`] bytes of the name, copied, so that the
/// error owns it and stays `Copy` and `'static`.
#[derive(Clone, Copy, PartialEq, Eq)]
pub struct TensorName {
    bytes: [u8; NAME_LEN],
    len: u8,
    truncated: bool,
}

impl TensorName {
    /// The first [`NAME_LEN`] bytes of `name` (cut back to a character boundary).
    pub fn new(name: &str) -> Self {
        let mut end = name.len().min(NAME_LEN);
        while !name.is_char_boundary(end) {
            end -= 1;
        }
        let mut bytes = [0u8; NAME_LEN];
        let src = name.as_bytes().get(..end).unwrap_or_default();
        if let Some(dst) = bytes.get_mut(..end) {
            dst.copy_from_slice(src);
        }
        Self { bytes, len: end as u8, truncated: end < name.len() }
    }

    /// The (possibly truncated) name.
    pub fn as_str(&self) -> &str {
        let b = self.bytes.get(..usize::from(self.len)).unwrap_or_default();
        core::str::from_utf8(b).unwrap_or_default()
    }

    /// Whether the original name was longer than [`NAME_LEN`] bytes.
    pub const fn is_truncated(&self) -> bool {
        self.truncated
    }
}

impl fmt::Display for TensorName {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())?;
        if self.truncated { f.write_str("…") } else { Ok(()) }
    }
}

impl fmt::Debug for TensorName {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{:?}", self.as_str())?;
        if self.truncated { f.write_str("…") } else { Ok(()) }
    }
}

/// What is wrong with one tensor-table entry (see [`WeightsError::BadEntry`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum TableFault {
    /// The dtype code is not one of 1 (f32), 2 (i8), 3 (i16), 4 (i32).
    DType(u8),
    /// `ndim` is not in `1..=4`.
    NDim(u8),
    /// A reserved byte is not zero.
    Reserved,
    /// A used dimension is zero.
    ZeroDim,
    /// An unused dimension (index ≥ `ndim`) is not zero.
    UnusedDim,
    /// `len_bytes` is not `numel · dtype size` (`expected` is `None` when that overflows `u32`).
    LenBytes {
        /// `numel · dtype size`, if it fits a `u32`.
        expected: Option<u32>,
        /// The stored `len_bytes`.
        found: u32,
    },
    /// The data offset is not a multiple of [`ALIGN`](super::ALIGN).
    UnalignedOffset(u32),
}

impl fmt::Display for TableFault {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::DType(d) => write!(f, "unknown dtype code {d}"),
            Self::NDim(n) => write!(f, "ndim {n} is not in 1..=4"),
            Self::Reserved => f.write_str("reserved bytes are not zero"),
            Self::ZeroDim => f.write_str("a used dimension is zero"),
            Self::UnusedDim => f.write_str("an unused dimension is not zero"),
            Self::LenBytes { expected: Some(e), found } => {
                write!(f, "len_bytes is {found}, the shape and dtype need {e}")
            }
            Self::LenBytes { expected: None, found } => {
                write!(f, "len_bytes is {found}, the shape and dtype overflow u32")
            }
            Self::UnalignedOffset(o) => write!(f, "data offset {o} is not a multiple of 16"),
        }
    }
}

/// What is wrong with a manifest (see [`WeightsError::Manifest`]).
#[derive(Clone, Copy, Debug, PartialEq)]
#[non_exhaustive]
pub enum ManifestError {
    /// The JSON does not parse into the manifest schema: a syntax error, an unknown or missing
    /// field, a wrong type or an unknown enum name. The text is serde-json-core's error.
    Json(&'static str),
    /// A string holds a JSON escape (`\`) or a control character; manifests carry plain strings
    /// only, so that they are borrowed from the document unchanged.
    EscapedString,
    /// The output buffer of [`Manifest::write`](super::Manifest::write) is too small.
    BufferFull {
        /// Size of the buffer given.
        have: usize,
    },
    /// `format` is not 1.
    UnsupportedFormat(u32),
    /// `arch` is not the name of the spec it is checked against.
    ArchName {
        /// The spec's name.
        expected: &'static str,
    },
    /// `blob.len` is not the blob's length.
    BlobLen {
        /// The blob's length.
        blob: usize,
        /// The manifest's `blob.len`.
        manifest: u32,
    },
    /// `blob.crc32` is not the blob's checksum.
    BlobCrc {
        /// The blob's stored checksum.
        blob: u32,
        /// The manifest's `blob.crc32`.
        manifest: u32,
    },
    /// A blob tensor's dtype differs from the manifest's `dtype`.
    DType {
        /// The manifest's dtype.
        manifest: DType,
        /// The first tensor's dtype that differs.
        found: DType,
    },
    /// `risk.beta_min ≤ risk.beta_max` does not hold, or one of them is not finite.
    BetaRange {
        /// `risk.beta_min`.
        min: f32,
        /// `risk.beta_max`.
        max: f32,
    },
    /// `normaliser.eps` is not [`NORM_EPS`](crate::obs::NORM_EPS) (compared bit for bit).
    NormEps(f32),
    /// An `evaluation` number is not finite (JSON has no NaN).
    Evaluation,
    /// The manifest's quantisation entry is missing, non-finite or does not match the blob's
    /// activation table.
    Quantisation,
    /// The `camera` entry's focal lengths are not positive and finite, or its principal point
    /// is not finite.
    Camera,
}

impl fmt::Display for ManifestError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Json(e) => write!(f, "manifest JSON does not match the schema: {e}"),
            Self::EscapedString => f.write_str(
                "manifest string holds a JSON escape or control character (unsupported)",
            ),
            Self::BufferFull { have } => write!(f, "manifest does not fit a {have}-byte buffer"),
            Self::UnsupportedFormat(v) => {
                write!(f, "manifest format {v} is not supported (want 1)")
            }
            Self::ArchName { expected } => write!(f, "manifest arch is not {expected:?}"),
            Self::BlobLen { blob, manifest } => {
                write!(f, "manifest says the blob is {manifest} bytes, it is {blob}")
            }
            Self::BlobCrc { blob, manifest } => {
                write!(f, "manifest blob crc32 {manifest:#010x} is not the blob's {blob:#010x}")
            }
            Self::DType { manifest, found } => {
                write!(f, "manifest dtype is {manifest}, the blob holds a {found} tensor")
            }
            Self::BetaRange { min, max } => {
                write!(f, "manifest beta range [{min}, {max}] is empty or not finite")
            }
            Self::NormEps(e) => {
                write!(f, "manifest normaliser eps {e} is not {}", crate::obs::NORM_EPS)
            }
            Self::Evaluation => f.write_str("manifest evaluation holds a non-finite number"),
            Self::Quantisation => {
                f.write_str("manifest quantisation is missing, non-finite or not the blob's")
            }
            Self::Camera => f.write_str("manifest camera intrinsics are not positive and finite"),
        }
    }
}

impl core::error::Error for ManifestError {}

/// Every way reading, writing or checking weights can fail.
///
/// Every malformed input maps to one of these; no input makes the weights module panic.
#[derive(Clone, Copy, Debug, PartialEq)]
#[non_exhaustive]
pub enum WeightsError {
    /// The input is shorter than the header, or than the header's `total_len`.
    Truncated {
        /// Bytes the header says (or the format needs).
        needed: usize,
        /// Bytes given.
        have: usize,
    },
    /// The input is longer than the header's `total_len`.
    TrailingBytes {
        /// The header's `total_len`.
        total_len: usize,
        /// Bytes given.
        have: usize,
    },
    /// The first four bytes are not `RMMW`.
    BadMagic {
        /// The first four bytes.
        found: [u8; 4],
    },
    /// The format version is not 1.
    UnsupportedVersion(u16),
    /// `header_len` is not 32.
    BadHeaderLen(u16),
    /// The stored CRC-32 is not the CRC-32 of the blob.
    ChecksumMismatch {
        /// The header's checksum.
        stored: u32,
        /// The checksum of the bytes.
        computed: u32,
    },
    /// The blob (or manifest) was written for another architecture.
    WrongArchitecture {
        /// The spec's fingerprint.
        expected: u32,
        /// The blob's `arch_id`.
        found: u32,
    },
    /// The input does not start on a 16-byte boundary; see [`Aligned`](super::Aligned).
    Misaligned {
        /// The start address modulo [`ALIGN`](super::ALIGN).
        offset: usize,
    },
    /// The header's table and data regions do not nest as
    /// `header_len ≤ table_offset`, `table_offset + 64 · tensor_count ≤ data_offset ≤ total_len`,
    /// with `data_offset` a multiple of 16.
    BadLayout {
        /// The header's `tensor_count`.
        tensor_count: u32,
        /// The header's `table_offset`.
        table_offset: u32,
        /// The header's `data_offset`.
        data_offset: u32,
        /// The header's `total_len`.
        total_len: u32,
    },
    /// More tensors than [`MAX_TENSOR_COUNT`](super::MAX_TENSOR_COUNT).
    TooManyTensors {
        /// Tensors declared.
        count: usize,
    },
    /// The tensor table is not what it must be: its region does not match the header, or (for a
    /// caller walking a spec) the spec's table ended early.
    BadTable,
    /// Table entry `index` is malformed.
    BadEntry {
        /// Entry index.
        index: usize,
        /// What is wrong.
        fault: TableFault,
    },
    /// Table entry `index` has an invalid name (empty, not printable ASCII, or an interior NUL).
    BadName {
        /// Entry index.
        index: usize,
    },
    /// A name handed to the writer is not a valid tensor name (1 to 36 bytes of printable ASCII
    /// without spaces).
    InvalidName {
        /// The name (possibly truncated).
        name: TensorName,
    },
    /// Tensor `index`'s data does not lie inside `[data_offset, total_len)`.
    TensorOutOfBounds {
        /// Entry index.
        index: usize,
        /// Its data offset.
        offset: u32,
        /// Its `len_bytes`.
        len_bytes: u32,
    },
    /// The data regions of two tensors overlap.
    Overlap {
        /// The earlier entry's index.
        first: usize,
        /// The later entry's index.
        second: usize,
    },
    /// Two table entries have the same name.
    Duplicate {
        /// The repeated name.
        name: TensorName,
    },
    /// No tensor of this name.
    MissingTensor {
        /// The name looked for.
        name: TensorName,
    },
    /// The tensor's dtype is not the one asked for.
    WrongDType {
        /// The tensor.
        name: TensorName,
        /// The dtype asked for.
        expected: DType,
        /// The tensor's dtype.
        found: DType,
    },
    /// The tensor's shape is not the one the architecture wants (unused dims are 0).
    ShapeMismatch {
        /// The tensor.
        name: TensorName,
        /// The architecture's shape.
        expected: [u32; 4],
        /// The blob's shape.
        found: [u32; 4],
    },
    /// The blob holds a different number of tensors than the architecture (or the writer was
    /// told).
    WrongTensorCount {
        /// Tensors expected.
        expected: usize,
        /// Tensors found (or written).
        found: usize,
    },
    /// A shape handed to the writer has no dimensions, more than 4, a zero dimension, or a size
    /// that does not fit the format's `u32` fields.
    InvalidShape,
    /// The data handed to the writer is not `numel · dtype size` bytes.
    DataLength {
        /// Bytes the shape and dtype need.
        expected: usize,
        /// Bytes given.
        found: usize,
    },
    /// The writer's buffer is too small.
    BufferTooSmall {
        /// Bytes needed so far.
        needed: usize,
        /// Bytes available.
        have: usize,
    },
    /// The manifest is malformed or does not match the blob or the spec.
    Manifest(ManifestError),
}

impl From<ManifestError> for WeightsError {
    fn from(e: ManifestError) -> Self {
        Self::Manifest(e)
    }
}

impl fmt::Display for WeightsError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Truncated { needed, have } => {
                write!(f, "weights blob truncated: {have} bytes, {needed} needed")
            }
            Self::TrailingBytes { total_len, have } => {
                write!(f, "weights blob is {total_len} bytes but {have} were given")
            }
            Self::BadMagic { found } => {
                write!(f, "not a weights blob: magic is {found:02x?}, want \"RMMW\"")
            }
            Self::UnsupportedVersion(v) => write!(f, "weights blob version {v} is not supported"),
            Self::BadHeaderLen(n) => write!(f, "weights blob header_len is {n}, want 32"),
            Self::ChecksumMismatch { stored, computed } => write!(
                f,
                "weights blob is corrupt: stored crc32 {stored:#010x}, computed {computed:#010x}"
            ),
            Self::WrongArchitecture { expected, found } => write!(
                f,
                "weights are for architecture {found:#010x}, this policy is {expected:#010x}"
            ),
            Self::Misaligned { offset } => write!(
                f,
                "weights blob starts {offset} bytes past a 16-byte boundary (store it in `Aligned`)"
            ),
            Self::BadLayout { tensor_count, table_offset, data_offset, total_len } => write!(
                f,
                "weights blob layout is inconsistent: {tensor_count} tensors, table at \
                 {table_offset}, data at {data_offset}, total {total_len}"
            ),
            Self::TooManyTensors { count } => {
                write!(f, "{count} tensors exceed the limit of {}", super::MAX_TENSOR_COUNT)
            }
            Self::BadTable => f.write_str("tensor table is inconsistent"),
            Self::BadEntry { index, fault } => write!(f, "tensor table entry {index}: {fault}"),
            Self::BadName { index } => write!(f, "tensor table entry {index}: invalid name"),
            Self::InvalidName { name } => write!(f, "invalid tensor name {name:?}"),
            Self::TensorOutOfBounds { index, offset, len_bytes } => write!(
                f,
                "tensor table entry {index}: data {offset}..+{len_bytes} lies outside the data region"
            ),
            Self::Overlap { first, second } => {
                write!(f, "the data of tensors {first} and {second} overlap")
            }
            Self::Duplicate { name } => write!(f, "tensor {name:?} appears twice"),
            Self::MissingTensor { name } => write!(f, "no tensor {name:?} in the weights blob"),
            Self::WrongDType { name, expected, found } => {
                write!(f, "tensor {name:?} is {found}, want {expected}")
            }
            Self::ShapeMismatch { name, expected, found } => {
                write!(f, "tensor {name:?} has shape {found:?}, want {expected:?}")
            }
            Self::WrongTensorCount { expected, found } => {
                write!(f, "{found} tensors, want {expected}")
            }
            Self::InvalidShape => f.write_str("invalid tensor shape (1..=4 non-zero u32 dims)"),
            Self::DataLength { expected, found } => {
                write!(f, "tensor data is {found} bytes, the shape needs {expected}")
            }
            Self::BufferTooSmall { needed, have } => {
                write!(f, "buffer of {have} bytes is too small, {needed} needed")
            }
            Self::Manifest(e) => e.fmt(f),
        }
    }
}

impl core::error::Error for WeightsError {}
