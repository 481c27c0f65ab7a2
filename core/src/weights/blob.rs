//! The blob v1 layout and its zero-copy, fully validating reader.

use core::fmt;

use bytemuck::{AnyBitPattern, PodCastError};
use serde::{Deserialize, Serialize};

use super::crc32::Crc32;
use super::error::{TableFault, TensorName, WeightsError};
use super::{ALIGN, MAX_TENSOR_COUNT};
use crate::arch::{PolicySpec, TensorDesc};

/// The four magic bytes a blob starts with.
pub const MAGIC: [u8; 4] = *b"RMMW";
/// The format version this module reads and writes.
pub const VERSION: u16 = 1;
/// Bytes of the header.
pub const HEADER_LEN: usize = 32;
/// Bytes of one tensor-table entry.
pub const ENTRY_LEN: usize = 64;
/// Bytes of the NUL-padded name field of a table entry (the longest name).
pub const NAME_LEN: usize = 36;
/// Offset of the `crc32` field in the header (the four bytes the checksum skips).
pub const CRC_OFFSET: usize = 28;

/// Element type of a tensor, with its table code.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
#[repr(u8)]
pub enum DType {
    /// IEEE-754 binary32, code 1.
    F32 = 1,
    /// Signed 8-bit integer, code 2.
    I8 = 2,
    /// Signed 16-bit integer, code 3.
    I16 = 3,
    /// Signed 32-bit integer, code 4.
    I32 = 4,
}

impl DType {
    /// The dtype of table code `code`, if any.
    pub const fn from_code(code: u8) -> Option<Self> {
        match code {
            1 => Some(Self::F32),
            2 => Some(Self::I8),
            3 => Some(Self::I16),
            4 => Some(Self::I32),
            _ => None,
        }
    }
    /// The table code.
    pub const fn code(self) -> u8 {
        self as u8
    }
    /// Bytes of one element.
    pub const fn size(self) -> usize {
        match self {
            Self::F32 | Self::I32 => 4,
            Self::I16 => 2,
            Self::I8 => 1,
        }
    }
    /// Lower-case name (`f32`, `i8`, …), as in manifests.
    pub const fn name(self) -> &'static str {
        match self {
            Self::F32 => "f32",
            Self::I8 => "i8",
            Self::I16 => "i16",
            Self::I32 => "i32",
        }
    }
}

impl fmt::Display for DType {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// The decoded 32-byte header (see the module docs for the layout).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Header {
    /// Format version (1).
    pub version: u16,
    /// Header length in bytes (32).
    pub header_len: u16,
    /// Architecture id, [`PolicySpec::fingerprint`].
    pub arch_id: u32,
    /// Entries in the tensor table.
    pub tensor_count: u32,
    /// Offset of the tensor table from the blob start.
    pub table_offset: u32,
    /// Offset of the data region from the blob start (a multiple of 16).
    pub data_offset: u32,
    /// Length of the whole blob.
    pub total_len: u32,
    /// CRC-32/IEEE of every byte except the four of this field.
    pub crc32: u32,
}

impl Header {
    /// Decodes the fields of `b`; does not validate them.
    pub fn decode(b: &[u8; HEADER_LEN]) -> Self {
        Self {
            version: le_u16(b, 4),
            header_len: le_u16(b, 6),
            arch_id: le_u32(b, 8),
            tensor_count: le_u32(b, 12),
            table_offset: le_u32(b, 16),
            data_offset: le_u32(b, 20),
            total_len: le_u32(b, 24),
            crc32: le_u32(b, CRC_OFFSET),
        }
    }

    /// Encodes the header, magic included.
    pub fn encode(&self) -> [u8; HEADER_LEN] {
        let mut b = [0u8; HEADER_LEN];
        put(&mut b, 0, &MAGIC);
        put(&mut b, 4, &self.version.to_le_bytes());
        put(&mut b, 6, &self.header_len.to_le_bytes());
        put(&mut b, 8, &self.arch_id.to_le_bytes());
        put(&mut b, 12, &self.tensor_count.to_le_bytes());
        put(&mut b, 16, &self.table_offset.to_le_bytes());
        put(&mut b, 20, &self.data_offset.to_le_bytes());
        put(&mut b, 24, &self.total_len.to_le_bytes());
        put(&mut b, CRC_OFFSET, &self.crc32.to_le_bytes());
        b
    }
}

/// Little-endian `u16` at `at`; 0 if out of range (callers pass in-range constants).
fn le_u16(b: &[u8], at: usize) -> u16 {
    b.get(at..at + 2).and_then(|s| s.try_into().ok()).map_or(0, u16::from_le_bytes)
}

/// Little-endian `u32` at `at`; 0 if out of range (callers pass in-range constants).
fn le_u32(b: &[u8], at: usize) -> u32 {
    b.get(at..at + 4).and_then(|s| s.try_into().ok()).map_or(0, u32::from_le_bytes)
}

/// Copies `src` to `dst[at..]`; a no-op if it does not fit (callers pass in-range constants).
pub(super) fn put(dst: &mut [u8], at: usize, src: &[u8]) {
    if let Some(d) = dst.get_mut(at..at + src.len()) {
        d.copy_from_slice(src);
    }
}

/// `n` rounded up to a multiple of [`ALIGN`]; `None` on overflow.
pub(super) const fn align_up(n: usize) -> Option<usize> {
    match n.checked_add(ALIGN - 1) {
        Some(m) => Some(m & !(ALIGN - 1)),
        None => None,
    }
}

/// Whether `name` is a valid tensor name: 1 to [`NAME_LEN`] bytes of printable ASCII other than
/// space (`0x21..=0x7E`).
pub fn is_valid_name(name: &str) -> bool {
    !name.is_empty() && name.len() <= NAME_LEN && name.bytes().all(|b| b.is_ascii_graphic())
}

/// The name of a raw name field, if valid: NUL-padded, no interior NUL, see [`is_valid_name`].
fn decode_name(raw: &[u8]) -> Option<&str> {
    let n = raw.iter().position(|&b| b == 0).unwrap_or(raw.len());
    let (name, pad) = raw.split_at_checked(n)?;
    if !pad.iter().all(|&b| b == 0) {
        return None;
    }
    let s = core::str::from_utf8(name).ok()?;
    is_valid_name(s).then_some(s)
}

/// One decoded, validated table entry.
#[derive(Clone, Copy)]
pub(super) struct Entry<'a> {
    pub name: &'a str,
    pub dtype: DType,
    pub ndim: usize,
    pub shape: [u32; 4],
    pub offset: u32,
    pub len_bytes: u32,
}

impl Entry<'_> {
    fn end(&self) -> u64 {
        u64::from(self.offset) + u64::from(self.len_bytes)
    }
}

/// Encodes one table entry (the writer validates the fields first).
pub(super) fn encode_entry(
    name: &str,
    dtype: DType,
    ndim: usize,
    shape: [u32; 4],
    offset: u32,
    len_bytes: u32,
) -> [u8; ENTRY_LEN] {
    let mut e = [0u8; ENTRY_LEN];
    put(&mut e, 0, name.as_bytes());
    put(&mut e, 36, &[dtype.code(), ndim as u8, 0, 0]);
    for (i, d) in shape.iter().enumerate() {
        put(&mut e, 40 + 4 * i, &d.to_le_bytes());
    }
    put(&mut e, 56, &offset.to_le_bytes());
    put(&mut e, 60, &len_bytes.to_le_bytes());
    e
}

/// Decodes and validates table entry `index` (bounds against the data region included).
fn decode_entry<'a>(
    raw: &'a [u8],
    index: usize,
    data_offset: u32,
    total_len: u32,
) -> Result<Entry<'a>, WeightsError> {
    let bad = |fault| WeightsError::BadEntry { index, fault };
    let name = raw.get(..NAME_LEN).and_then(decode_name).ok_or(WeightsError::BadName { index })?;
    let code = raw.get(36).copied().unwrap_or(0);
    let dtype = DType::from_code(code).ok_or(bad(TableFault::DType(code)))?;
    let nd = raw.get(37).copied().unwrap_or(0);
    if !(1..=4).contains(&nd) {
        return Err(bad(TableFault::NDim(nd)));
    }
    let ndim = usize::from(nd);
    if raw.get(38..40) != Some(&[0u8, 0][..]) {
        return Err(bad(TableFault::Reserved));
    }
    let shape: [u32; 4] = core::array::from_fn(|i| le_u32(raw, 40 + 4 * i));
    let (used, unused) = shape.split_at_checked(ndim).unwrap_or((&shape, &[]));
    if used.contains(&0) {
        return Err(bad(TableFault::ZeroDim));
    }
    if unused.iter().any(|&d| d != 0) {
        return Err(bad(TableFault::UnusedDim));
    }
    let offset = le_u32(raw, 56);
    let len_bytes = le_u32(raw, 60);
    let expected = used
        .iter()
        .try_fold(dtype.size() as u64, |n, &d| n.checked_mul(u64::from(d)))
        .and_then(|n| u32::try_from(n).ok());
    if expected != Some(len_bytes) {
        return Err(bad(TableFault::LenBytes { expected, found: len_bytes }));
    }
    if !(offset as usize).is_multiple_of(ALIGN) {
        return Err(bad(TableFault::UnalignedOffset(offset)));
    }
    let entry = Entry { name, dtype, ndim, shape, offset, len_bytes };
    if offset < data_offset || entry.end() > u64::from(total_len) {
        return Err(WeightsError::TensorOutOfBounds { index, offset, len_bytes });
    }
    Ok(entry)
}

/// A byte buffer (or any value) aligned to [`ALIGN`] = 16 bytes.
///
/// Blobs must start on a 16-byte boundary so that every tensor (at a 16-aligned offset) can be
/// viewed as `&[f32]` in place. Embed a blob in firmware with
///
/// ```ignore
/// use ramm_core::weights::{Aligned, Blob};
/// static BLOB: &Aligned<[u8]> = &Aligned(*include_bytes!("nav-student-cpu.rmw"));
/// let blob = Blob::parse(&BLOB.0)?;
/// ```
///
/// (`&Aligned<[u8; N]>` coerces to `&Aligned<[u8]>`, so the length need not be spelled out.)
/// The same idiom with an inline array instead of a file:
///
/// ```
/// use ramm_core::weights::{Aligned, Blob, WeightsError};
/// static BLOB: &Aligned<[u8]> = &Aligned([0u8; 48]);
/// assert_eq!(BLOB.0.as_ptr().addr() % 16, 0);
/// assert!(matches!(Blob::parse(&BLOB.0), Err(WeightsError::BadMagic { .. })));
/// ```
///
/// A
/// statically sized, writable buffer is `Aligned([0u8; N])`; on the host, a `Vec<u128>` viewed
/// with `bytemuck::cast_slice_mut` is 16-aligned on x86_64 and aarch64.
#[repr(C, align(16))]
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub struct Aligned<B: ?Sized>(pub B);

impl<B: ?Sized> core::ops::Deref for Aligned<B> {
    type Target = B;
    fn deref(&self) -> &B {
        &self.0
    }
}

impl<B: ?Sized> core::ops::DerefMut for Aligned<B> {
    fn deref_mut(&mut self) -> &mut B {
        &mut self.0
    }
}

/// A validated, borrowed weights blob.
///
/// [`Blob::parse`] checks every structural rule of the format once; afterwards every lookup is a
/// table scan and a slice, and no accessor can fail for structural reasons.
#[derive(Clone, Copy)]
pub struct Blob<'a> {
    bytes: &'a [u8],
    header: Header,
}

impl<'a> Blob<'a> {
    /// Parses and validates `bytes`, which must be exactly one blob starting on a 16-byte
    /// boundary (see [`Aligned`]).
    ///
    /// Checks, in order: length of the header, alignment, magic, version, header length,
    /// `total_len == bytes.len()`, the CRC-32, the nesting of header, table and data, and every
    /// table entry (name, dtype, ndim, reserved bytes, shape, `len_bytes`, offset alignment,
    /// bounds), then duplicate names and overlapping data. The architecture is not checked here;
    /// see [`Blob::check_arch`].
    ///
    /// # Errors
    ///
    /// The first rule broken, as a [`WeightsError`]; a truncated blob is
    /// [`WeightsError::Truncated`], a corrupted one almost always
    /// [`WeightsError::ChecksumMismatch`].
    pub fn parse(bytes: &'a [u8]) -> Result<Self, WeightsError> {
        let have = bytes.len();
        let (head, _) = bytes
            .split_first_chunk::<HEADER_LEN>()
            .ok_or(WeightsError::Truncated { needed: HEADER_LEN, have })?;
        let offset = bytes.as_ptr().addr() % ALIGN;
        if offset != 0 {
            return Err(WeightsError::Misaligned { offset });
        }
        let (magic, _) = head
            .split_first_chunk::<4>()
            .ok_or(WeightsError::Truncated { needed: HEADER_LEN, have })?;
        if *magic != MAGIC {
            return Err(WeightsError::BadMagic { found: *magic });
        }
        let header = Header::decode(head);
        if header.version != VERSION {
            return Err(WeightsError::UnsupportedVersion(header.version));
        }
        if usize::from(header.header_len) != HEADER_LEN {
            return Err(WeightsError::BadHeaderLen(header.header_len));
        }
        let layout = WeightsError::BadLayout {
            tensor_count: header.tensor_count,
            table_offset: header.table_offset,
            data_offset: header.data_offset,
            total_len: header.total_len,
        };
        let total = header.total_len as usize;
        if total < HEADER_LEN {
            return Err(layout);
        }
        if have < total {
            return Err(WeightsError::Truncated { needed: total, have });
        }
        if have > total {
            return Err(WeightsError::TrailingBytes { total_len: total, have });
        }
        let computed = checksum(bytes);
        if computed != header.crc32 {
            return Err(WeightsError::ChecksumMismatch { stored: header.crc32, computed });
        }

        let count = header.tensor_count as usize;
        if count > MAX_TENSOR_COUNT {
            return Err(WeightsError::TooManyTensors { count });
        }
        let table_end = u64::from(header.table_offset) + (ENTRY_LEN as u64) * (count as u64);
        if (header.table_offset as usize) < HEADER_LEN
            || table_end > u64::from(header.data_offset)
            || header.data_offset > header.total_len
            || !(header.data_offset as usize).is_multiple_of(ALIGN)
        {
            return Err(layout);
        }

        let blob = Self { bytes, header };
        let table = blob.table();
        if table.len() != count * ENTRY_LEN {
            return Err(WeightsError::BadTable);
        }
        for (i, raw) in table.chunks_exact(ENTRY_LEN).enumerate() {
            let a = decode_entry(raw, i, header.data_offset, header.total_len)?;
            // Compare with every earlier entry (already validated): O(n²), n ≤ MAX_TENSOR_COUNT.
            for (j, prev) in table.chunks_exact(ENTRY_LEN).take(i).enumerate() {
                let b = decode_entry(prev, j, header.data_offset, header.total_len)?;
                if a.name == b.name {
                    return Err(WeightsError::Duplicate { name: TensorName::new(a.name) });
                }
                if u64::from(a.offset) < b.end() && u64::from(b.offset) < a.end() {
                    return Err(WeightsError::Overlap { first: j, second: i });
                }
            }
        }
        Ok(blob)
    }

    /// The table bytes (empty if the header is inconsistent, which `parse` rules out).
    fn table(&self) -> &'a [u8] {
        let start = self.header.table_offset as usize;
        let len = self.header.tensor_count as usize * ENTRY_LEN;
        self.bytes.get(start..start.saturating_add(len)).unwrap_or_default()
    }

    /// The decoded header.
    pub const fn header(&self) -> &Header {
        &self.header
    }
    /// The whole blob.
    pub const fn as_bytes(&self) -> &'a [u8] {
        self.bytes
    }
    /// Length of the blob in bytes.
    pub const fn total_len(&self) -> usize {
        self.bytes.len()
    }
    /// The architecture id stored in the header.
    pub const fn arch_id(&self) -> u32 {
        self.header.arch_id
    }
    /// The stored (and verified) CRC-32 of the blob.
    pub const fn crc32(&self) -> u32 {
        self.header.crc32
    }
    /// Number of tensors.
    pub const fn tensor_count(&self) -> usize {
        self.header.tensor_count as usize
    }

    /// Every tensor, in table order.
    pub fn iter(&self) -> Tensors<'a> {
        Tensors {
            bytes: self.bytes,
            table: self.table().chunks_exact(ENTRY_LEN),
            header: self.header,
        }
    }

    /// Whether the blob holds a quantised policy: it has the int8 activation table
    /// (`quant.scale`, [`crate::qnn::layout`]).
    pub fn is_quantised(&self) -> bool {
        self.tensor("quant.scale").is_ok()
    }

    /// The tensor called `name`.
    ///
    /// # Errors
    ///
    /// [`WeightsError::MissingTensor`] if there is none.
    pub fn tensor(&self, name: &str) -> Result<TensorView<'a>, WeightsError> {
        self.iter()
            .find(|t| t.name == name)
            .ok_or(WeightsError::MissingTensor { name: TensorName::new(name) })
    }

    /// The f32 data of the tensor `desc` describes, after checking its dtype and shape.
    ///
    /// # Errors
    ///
    /// [`WeightsError::MissingTensor`], [`WeightsError::WrongDType`] or
    /// [`WeightsError::ShapeMismatch`] (`expected` is `desc.shape[..desc.ndim]`, zero-padded).
    pub fn f32_tensor(&self, desc: &TensorDesc) -> Result<&'a [f32], WeightsError> {
        self.checked_tensor(desc.name, DType::F32, &desc.shape, desc.ndim)?.as_f32()
    }

    /// The tensor `name`, after checking that it is of `dtype` and its used dimensions are
    /// `shape[..ndim]`.
    ///
    /// # Errors
    ///
    /// [`WeightsError::MissingTensor`], [`WeightsError::WrongDType`] or
    /// [`WeightsError::ShapeMismatch`] (`expected` is `shape[..ndim]`, zero-padded).
    pub fn checked_tensor(
        &self,
        name: &str,
        dtype: DType,
        shape: &[usize; 4],
        ndim: usize,
    ) -> Result<TensorView<'a>, WeightsError> {
        let t = self.tensor(name)?;
        if t.dtype != dtype {
            return Err(WeightsError::WrongDType {
                name: TensorName::new(t.name),
                expected: dtype,
                found: t.dtype,
            });
        }
        let expected: [u32; 4] = core::array::from_fn(|i| {
            if i < ndim {
                shape.get(i).map_or(u32::MAX, |&d| u32::try_from(d).unwrap_or(u32::MAX))
            } else {
                0
            }
        });
        if t.ndim != ndim || t.shape != expected {
            return Err(WeightsError::ShapeMismatch {
                name: TensorName::new(t.name),
                expected,
                found: t.shape,
            });
        }
        Ok(t)
    }

    /// Checks that the blob was written for `spec`.
    ///
    /// # Errors
    ///
    /// [`WeightsError::WrongArchitecture`] if `arch_id` is not `spec.fingerprint()`.
    pub fn check_arch(&self, spec: &PolicySpec) -> Result<(), WeightsError> {
        let expected = spec.fingerprint();
        if self.header.arch_id == expected {
            Ok(())
        } else {
            Err(WeightsError::WrongArchitecture { expected, found: self.header.arch_id })
        }
    }

    /// Checks that the blob holds exactly `spec`'s tensors as f32 with `spec`'s shapes, and was
    /// written for `spec` — everything a policy loader needs before it reads a tensor.
    ///
    /// # Errors
    ///
    /// As [`Blob::check_arch`] and [`Blob::f32_tensor`], and
    /// [`WeightsError::WrongTensorCount`] if the blob holds extra tensors.
    pub fn check_spec(&self, spec: &PolicySpec) -> Result<(), WeightsError> {
        self.check_arch(spec)?;
        let (descs, n) = spec.tensors();
        for d in descs.iter().take(n) {
            self.f32_tensor(d)?;
        }
        if self.tensor_count() != n {
            return Err(WeightsError::WrongTensorCount { expected: n, found: self.tensor_count() });
        }
        Ok(())
    }
}

impl fmt::Debug for Blob<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Blob").field("header", &self.header).finish_non_exhaustive()
    }
}

impl<'a> IntoIterator for &Blob<'a> {
    type Item = TensorView<'a>;
    type IntoIter = Tensors<'a>;
    fn into_iter(self) -> Tensors<'a> {
        self.iter()
    }
}

/// The CRC-32 of a blob: every byte except `bytes[28..32]`.
pub(super) fn checksum(bytes: &[u8]) -> u32 {
    let (head, rest) = bytes.split_at_checked(CRC_OFFSET).unwrap_or((bytes, &[]));
    let tail = rest.get(4..).unwrap_or_default();
    Crc32::new().update(head).update(tail).finish()
}

/// Iterator over the tensors of a [`Blob`], in table order.
#[derive(Clone, Debug)]
pub struct Tensors<'a> {
    bytes: &'a [u8],
    table: core::slice::ChunksExact<'a, u8>,
    header: Header,
}

impl<'a> Iterator for Tensors<'a> {
    type Item = TensorView<'a>;
    fn next(&mut self) -> Option<TensorView<'a>> {
        // Every entry was validated by `Blob::parse`, so `find_map` never skips one.
        let (bytes, h) = (self.bytes, self.header);
        self.table.find_map(|raw| {
            let e = decode_entry(raw, 0, h.data_offset, h.total_len).ok()?;
            let start = e.offset as usize;
            let data = bytes.get(start..start + e.len_bytes as usize)?;
            Some(TensorView { name: e.name, dtype: e.dtype, shape: e.shape, ndim: e.ndim, data })
        })
    }
    fn size_hint(&self) -> (usize, Option<usize>) {
        (0, Some(self.table.len()))
    }
}

/// A borrowed view of one tensor of a blob.
#[derive(Clone, Copy, PartialEq, Eq)]
pub struct TensorView<'a> {
    /// Name (printable ASCII).
    pub name: &'a str,
    /// Element type.
    pub dtype: DType,
    /// Shape, outermost first; dimensions at index ≥ `ndim` are 0.
    pub shape: [u32; 4],
    /// Number of used dimensions (1 to 4).
    pub ndim: usize,
    /// The raw little-endian data, `numel · dtype.size()` bytes.
    pub data: &'a [u8],
}

impl<'a> TensorView<'a> {
    /// The used dimensions.
    pub fn dims(&self) -> &[u32] {
        self.shape.get(..self.ndim).unwrap_or(&self.shape)
    }
    /// Number of elements.
    pub fn numel(&self) -> usize {
        self.data.len() / self.dtype.size()
    }
    fn cast<T: AnyBitPattern>(&self, want: DType) -> Result<&'a [T], WeightsError> {
        if self.dtype != want {
            return Err(WeightsError::WrongDType {
                name: TensorName::new(self.name),
                expected: want,
                found: self.dtype,
            });
        }
        bytemuck::try_cast_slice(self.data).map_err(|e| match e {
            PodCastError::TargetAlignmentGreaterAndInputNotAligned => {
                WeightsError::Misaligned { offset: self.data.as_ptr().addr() % ALIGN }
            }
            _ => WeightsError::DataLength {
                expected: self.data.len().next_multiple_of(want.size()),
                found: self.data.len(),
            },
        })
    }
    /// The data as `f32`s.
    ///
    /// # Errors
    ///
    /// [`WeightsError::WrongDType`] unless the dtype is f32; [`WeightsError::Misaligned`] if the
    /// data is not 4-aligned (impossible for a view from a parsed blob).
    pub fn as_f32(&self) -> Result<&'a [f32], WeightsError> {
        self.cast(DType::F32)
    }
    /// The data as `i8`s.
    ///
    /// # Errors
    ///
    /// [`WeightsError::WrongDType`] unless the dtype is i8.
    pub fn as_i8(&self) -> Result<&'a [i8], WeightsError> {
        self.cast(DType::I8)
    }
    /// The data as `i16`s.
    ///
    /// # Errors
    ///
    /// As [`TensorView::as_f32`], for i16.
    pub fn as_i16(&self) -> Result<&'a [i16], WeightsError> {
        self.cast(DType::I16)
    }
    /// The data as `i32`s.
    ///
    /// # Errors
    ///
    /// As [`TensorView::as_f32`], for i32.
    pub fn as_i32(&self) -> Result<&'a [i32], WeightsError> {
        self.cast(DType::I32)
    }
}

impl fmt::Debug for TensorView<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("TensorView")
            .field("name", &self.name)
            .field("dtype", &self.dtype)
            .field("shape", &self.dims())
            .field("len_bytes", &self.data.len())
            .finish()
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used, clippy::indexing_slicing, clippy::panic)]
mod tests {
    use super::super::{BlobWriter, f32_blob_len};
    use super::*;
    use crate::arch::NAV_TEACHER_CPU;

    const N: usize = 512;

    /// A blob of three tensors: f32 `w` [2, 3] = 0..6, f32 `b` [2] = [0.5, -0.5], i8 `q` [3].
    fn sample() -> (Aligned<[u8; N]>, usize) {
        let mut buf = Aligned([0u8; N]);
        let mut w = BlobWriter::new(&mut buf.0, 0xABCD_0123, 3).unwrap();
        w.add_f32("w", &[2, 3], &[0.0, 1.0, 2.0, 3.0, 4.0, 5.0]).unwrap();
        w.add_f32("b", &[2], &[0.5, -0.5]).unwrap();
        w.add_raw("q", DType::I8, &[3], &[1, 0xFF, 0x80]).unwrap();
        let len = w.finish().unwrap();
        (buf, len)
    }

    /// Recomputes the checksum after a deliberate edit, so only the structural check can fail.
    fn reseal(b: &mut [u8]) {
        let crc = checksum(b);
        b[CRC_OFFSET..CRC_OFFSET + 4].copy_from_slice(&crc.to_le_bytes());
    }

    fn entry_at(i: usize) -> usize {
        HEADER_LEN + ENTRY_LEN * i
    }

    /// Edits entry `i` of the sample, reseals it and parses it.
    fn parse_edited(i: usize, edit: impl FnOnce(&mut [u8])) -> Result<(), WeightsError> {
        let (mut buf, len) = sample();
        edit(&mut buf.0[entry_at(i)..entry_at(i + 1)]);
        reseal(&mut buf.0[..len]);
        Blob::parse(&buf.0[..len]).map(|_| ())
    }

    /// Header layout, byte for byte: 3 tensors → table 32..224, data at 224; `w` 24 bytes at
    /// 224, `b` 8 bytes at 256, `q` 3 bytes at 272, total 275 padded to 288.
    #[test]
    fn header_bytes_are_the_documented_layout() {
        let (buf, len) = sample();
        assert_eq!(len, 288);
        let b = &buf.0;
        assert_eq!(&b[0..4], b"RMMW");
        assert_eq!(&b[4..8], &[1, 0, 32, 0]);
        assert_eq!(&b[8..12], &0xABCD_0123u32.to_le_bytes());
        assert_eq!(&b[12..16], &3u32.to_le_bytes());
        assert_eq!(&b[16..20], &32u32.to_le_bytes());
        assert_eq!(&b[20..24], &224u32.to_le_bytes());
        assert_eq!(&b[24..28], &288u32.to_le_bytes());
        let crc = crate::weights::crc32::Crc32::new().update(&b[..28]).update(&b[32..288]).finish();
        assert_eq!(&b[28..32], &crc.to_le_bytes());
        // Entry 1: "b", f32, ndim 1, shape [2, 0, 0, 0], offset 256, len 8.
        let e = &b[entry_at(1)..entry_at(2)];
        assert_eq!(&e[..2], b"b\0");
        assert!(e[2..36].iter().all(|&x| x == 0));
        assert_eq!(&e[36..40], &[1, 1, 0, 0]);
        assert_eq!(&e[40..44], &2u32.to_le_bytes());
        assert!(e[44..56].iter().all(|&x| x == 0));
        assert_eq!(&e[56..60], &256u32.to_le_bytes());
        assert_eq!(&e[60..64], &8u32.to_le_bytes());
        assert_eq!(&b[256..264], bytemuck::cast_slice::<f32, u8>(&[0.5, -0.5]));
        // Padding after `q` is zero.
        assert!(b[275..288].iter().all(|&x| x == 0));
    }

    #[test]
    fn parse_reads_what_was_written() {
        let (buf, len) = sample();
        let blob = Blob::parse(&buf.0[..len]).unwrap();
        assert_eq!(blob.arch_id(), 0xABCD_0123);
        assert_eq!(blob.tensor_count(), 3);
        assert_eq!(blob.total_len(), len);
        let w = blob.tensor("w").unwrap();
        assert_eq!(w.dims(), &[2, 3]);
        assert_eq!(w.numel(), 6);
        assert_eq!(w.as_f32().unwrap(), &[0.0, 1.0, 2.0, 3.0, 4.0, 5.0]);
        assert_eq!(blob.tensor("q").unwrap().as_i8().unwrap(), &[1, -1, -128]);
        let names: heapless::Vec<&str, 4> = blob.iter().map(|t| t.name).collect();
        assert_eq!(names.as_slice(), &["w", "b", "q"]);
    }

    #[test]
    fn views_check_the_dtype() {
        let (buf, len) = sample();
        let blob = Blob::parse(&buf.0[..len]).unwrap();
        let q = blob.tensor("q").unwrap();
        assert!(matches!(
            q.as_f32(),
            Err(WeightsError::WrongDType { expected: DType::F32, found: DType::I8, .. })
        ));
        assert!(matches!(q.as_i16(), Err(WeightsError::WrongDType { .. })));
        assert!(matches!(q.as_i32(), Err(WeightsError::WrongDType { .. })));
    }

    #[test]
    fn integer_views() {
        let mut buf = Aligned([0u8; 256]);
        let mut w = BlobWriter::new(&mut buf.0, 0, 2).unwrap();
        w.add_raw("s", DType::I16, &[2], bytemuck::cast_slice(&[-2i16, 300])).unwrap();
        w.add_raw("l", DType::I32, &[1, 1], bytemuck::cast_slice(&[-70_000i32])).unwrap();
        let len = w.finish().unwrap();
        let blob = Blob::parse(&buf.0[..len]).unwrap();
        assert_eq!(blob.tensor("s").unwrap().as_i16().unwrap(), &[-2, 300]);
        assert_eq!(blob.tensor("l").unwrap().as_i32().unwrap(), &[-70_000]);
    }

    #[test]
    fn empty_blob_is_valid() {
        let mut buf = Aligned([0u8; 32]);
        let len = BlobWriter::new(&mut buf.0, 7, 0).unwrap().finish().unwrap();
        assert_eq!(len, 32);
        let blob = Blob::parse(&buf.0[..len]).unwrap();
        assert_eq!(blob.iter().count(), 0);
    }

    #[test]
    fn header_faults() {
        let (buf, len) = sample();
        let good = &buf.0[..len];
        let edit = |at: usize, v: &[u8], seal: bool| {
            let mut b = Aligned([0u8; N]);
            b.0[..len].copy_from_slice(good);
            b.0[at..at + v.len()].copy_from_slice(v);
            if seal {
                reseal(&mut b.0[..len]);
            }
            Blob::parse(&b.0[..len]).map(|_| ())
        };
        assert_eq!(edit(0, b"RMMX", false), Err(WeightsError::BadMagic { found: *b"RMMX" }));
        assert_eq!(edit(4, &[2, 0], false), Err(WeightsError::UnsupportedVersion(2)));
        assert_eq!(edit(6, &[64, 0], false), Err(WeightsError::BadHeaderLen(64)));
        assert_eq!(
            edit(24, &300u32.to_le_bytes(), false),
            Err(WeightsError::Truncated { needed: 300, have: len })
        );
        assert_eq!(
            edit(24, &280u32.to_le_bytes(), false),
            Err(WeightsError::TrailingBytes { total_len: 280, have: len })
        );
        assert!(matches!(edit(100, &[0x55], false), Err(WeightsError::ChecksumMismatch { .. })));
        // Layout: table before the header's end, data offset unaligned or before the table's end.
        for (at, v) in [(16, 16u32), (20, 232), (20, 160), (20, 1000)] {
            assert!(
                matches!(edit(at, &v.to_le_bytes(), true), Err(WeightsError::BadLayout { .. })),
                "field {at} = {v}"
            );
        }
        assert_eq!(
            edit(12, &2000u32.to_le_bytes(), true),
            Err(WeightsError::TooManyTensors { count: 2000 })
        );
    }

    #[test]
    fn short_input_is_truncated_and_empty_input_too() {
        let (buf, len) = sample();
        assert_eq!(Blob::parse(&[]).unwrap_err(), WeightsError::Truncated { needed: 32, have: 0 });
        assert_eq!(
            Blob::parse(&buf.0[..31]).unwrap_err(),
            WeightsError::Truncated { needed: 32, have: 31 }
        );
        assert_eq!(
            Blob::parse(&buf.0[..len - 1]).unwrap_err(),
            WeightsError::Truncated { needed: len, have: len - 1 }
        );
    }

    #[test]
    fn misaligned_start_is_refused() {
        let (buf, len) = sample();
        let mut shifted = Aligned([0u8; N + 16]);
        for off in [1, 4, 8, 15] {
            shifted.0[off..off + len].copy_from_slice(&buf.0[..len]);
            assert_eq!(
                Blob::parse(&shifted.0[off..off + len]).unwrap_err(),
                WeightsError::Misaligned { offset: off }
            );
        }
    }

    #[test]
    fn entry_faults() {
        let fault = |i, f| Err(WeightsError::BadEntry { index: i, fault: f });
        assert_eq!(parse_edited(0, |e| e[36] = 9), fault(0, TableFault::DType(9)));
        assert_eq!(parse_edited(1, |e| e[37] = 0), fault(1, TableFault::NDim(0)));
        assert_eq!(parse_edited(1, |e| e[37] = 5), fault(1, TableFault::NDim(5)));
        assert_eq!(parse_edited(1, |e| e[39] = 1), fault(1, TableFault::Reserved));
        assert_eq!(parse_edited(1, |e| e[40] = 0), fault(1, TableFault::ZeroDim));
        assert_eq!(parse_edited(1, |e| e[44] = 1), fault(1, TableFault::UnusedDim));
        assert_eq!(
            parse_edited(1, |e| e[60] = 12),
            fault(1, TableFault::LenBytes { expected: Some(8), found: 12 })
        );
        // 2^16 · 2^16 · 4 overflows u32.
        assert_eq!(
            parse_edited(0, |e| {
                e[37] = 2;
                e[40..44].copy_from_slice(&65536u32.to_le_bytes());
                e[44..48].copy_from_slice(&65536u32.to_le_bytes());
            }),
            fault(0, TableFault::LenBytes { expected: None, found: 24 })
        );
        assert_eq!(parse_edited(1, |e| e[56] = 8), fault(1, TableFault::UnalignedOffset(264)));
    }

    #[test]
    fn bounds_overlap_and_duplicates() {
        // `b` moved before the data region (into the table) and past the end.
        assert_eq!(
            parse_edited(1, |e| e[56..60].copy_from_slice(&208u32.to_le_bytes())),
            Err(WeightsError::TensorOutOfBounds { index: 1, offset: 208, len_bytes: 8 })
        );
        assert_eq!(
            parse_edited(1, |e| e[56..60].copy_from_slice(&288u32.to_le_bytes())),
            Err(WeightsError::TensorOutOfBounds { index: 1, offset: 288, len_bytes: 8 })
        );
        // `b` (8 bytes) moved onto `w` (224..248).
        assert_eq!(
            parse_edited(1, |e| e[56..60].copy_from_slice(&240u32.to_le_bytes())),
            Err(WeightsError::Overlap { first: 0, second: 1 })
        );
        assert_eq!(
            parse_edited(2, |e| e[0] = b'w'),
            Err(WeightsError::Duplicate { name: TensorName::new("w") })
        );
    }

    #[test]
    fn names_are_validated() {
        let bad = Err(WeightsError::BadName { index: 1 });
        assert_eq!(parse_edited(1, |e| e[0] = 0), bad); // empty
        assert_eq!(parse_edited(1, |e| e[0] = b' '), bad); // space
        assert_eq!(parse_edited(1, |e| e[0] = 0xC3), bad); // not ASCII
        assert_eq!(parse_edited(1, |e| e[5] = b'x'), bad); // interior NUL
        assert_eq!(parse_edited(1, |e| e[1] = 0x7F), bad); // DEL
        // A full 36-byte name without NUL is valid.
        assert_eq!(parse_edited(1, |e| e[..36].fill(b'n')), Ok(()));
    }

    #[test]
    fn f32_tensor_checks_name_dtype_and_shape() {
        use crate::arch::TensorDesc;
        let (buf, len) = sample();
        let blob = Blob::parse(&buf.0[..len]).unwrap();
        let desc = |name, shape: [usize; 4], ndim| TensorDesc { name, shape, ndim };
        assert_eq!(blob.f32_tensor(&desc("b", [2, 0, 0, 0], 1)).unwrap(), &[0.5, -0.5]);
        assert_eq!(
            blob.f32_tensor(&desc("nope", [2, 0, 0, 0], 1)).unwrap_err(),
            WeightsError::MissingTensor { name: TensorName::new("nope") }
        );
        assert!(matches!(
            blob.f32_tensor(&desc("q", [3, 0, 0, 0], 1)),
            Err(WeightsError::WrongDType { found: DType::I8, .. })
        ));
        assert_eq!(
            blob.f32_tensor(&desc("w", [3, 2, 0, 0], 2)).unwrap_err(),
            WeightsError::ShapeMismatch {
                name: TensorName::new("w"),
                expected: [3, 2, 0, 0],
                found: [2, 3, 0, 0]
            }
        );
        assert!(matches!(
            blob.f32_tensor(&desc("w", [2, 3, 1, 0], 3)),
            Err(WeightsError::ShapeMismatch { expected: [2, 3, 1, 0], .. })
        ));
    }

    #[test]
    fn spec_checks() {
        let spec = NAV_TEACHER_CPU;
        let (t, n) = spec.tensors();
        let len = f32_blob_len(&spec);
        let mut store = [0u128; 48 * 1024];
        let buf = &mut bytemuck::cast_slice_mut::<u128, u8>(&mut store)[..];
        assert!(buf.len() >= len);
        let zeros = [0.0f32; 64 * 1024];
        let mut w = BlobWriter::new(buf, spec.fingerprint(), n).unwrap();
        for d in t.iter().take(n) {
            w.add_tensor(d, &zeros[..d.numel()]).unwrap();
        }
        assert_eq!(w.finish().unwrap(), len);
        let blob = Blob::parse(&buf[..len]).unwrap();
        blob.check_spec(&spec).unwrap();
        let other = crate::arch::NAV_STUDENT_CPU;
        assert_eq!(
            blob.check_arch(&other).unwrap_err(),
            WeightsError::WrongArchitecture {
                expected: other.fingerprint(),
                found: spec.fingerprint()
            }
        );
    }

    #[test]
    fn errors_display() {
        use core::fmt::Write;
        let mut s = heapless::String::<128>::new();
        write!(s, "{}", WeightsError::Truncated { needed: 32, have: 3 }).unwrap();
        assert_eq!(s.as_str(), "weights blob truncated: 3 bytes, 32 needed");
        s.clear();
        write!(s, "{}", WeightsError::MissingTensor { name: TensorName::new("lstm.bias_hh") })
            .unwrap();
        assert_eq!(s.as_str(), "no tensor \"lstm.bias_hh\" in the weights blob");
        let long = TensorName::new("a.very.long.tensor.name.beyond.36.bytes");
        assert!(long.is_truncated());
        assert_eq!(long.as_str().len(), NAME_LEN);
    }
}
