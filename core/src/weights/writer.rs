//! Writing blobs into caller-owned buffers, without allocation.

use super::blob::{
    CRC_OFFSET, DType, ENTRY_LEN, HEADER_LEN, Header, NAME_LEN, VERSION, align_up, checksum,
    encode_entry, is_valid_name, put,
};
use super::error::{TensorName, WeightsError};
use super::{ALIGN, MAX_TENSOR_COUNT};
use crate::arch::{PolicySpec, TensorDesc};

/// Offset of the data region of a blob of `tensor_count` tensors (already a multiple of 16).
const fn data_offset(tensor_count: usize) -> usize {
    HEADER_LEN + ENTRY_LEN * tensor_count
}

/// The exact length of the blob [`BlobWriter`] writes for all of `spec.tensors()` as f32:
/// header, table, and every tensor padded to [`ALIGN`] bytes.
///
/// A `const fn`, so firmware can size a static (`Aligned<[u8; f32_blob_len(&SPEC)]>`) and host
/// code a `Vec` (16-aligned, e.g. `vec![0u128; len.div_ceil(16)]` viewed with
/// `bytemuck::cast_slice_mut`, to parse it in place afterwards).
pub const fn f32_blob_len(spec: &PolicySpec) -> usize {
    let (descs, n) = spec.tensors();
    let mut len = data_offset(n);
    let mut rest: &[TensorDesc] = &descs;
    let mut i = 0;
    while let [d, tail @ ..] = rest {
        if i == n {
            break;
        }
        // `numel · 4` rounded up to 16, saturating (only an absurd, hand-made spec gets there).
        let bytes = d.numel().saturating_mul(DType::F32.size());
        let padded = match bytes.checked_next_multiple_of(ALIGN) {
            Some(p) => p,
            None => usize::MAX,
        };
        len = len.saturating_add(padded);
        rest = tail;
        i += 1;
    }
    len
}

/// Writes a blob into a caller buffer: [`BlobWriter::new`], one `add_*` per tensor (in table
/// order), then [`BlobWriter::finish`].
///
/// Tensors are laid out in the order they are added, each at the next 16-aligned offset, with
/// zero padding; `total_len` is padded to 16 as well, so blobs can be concatenated and stay
/// aligned. The buffer itself need not be aligned to write; to [`parse`](super::Blob::parse) it
/// in place it must be (see [`Aligned`](super::Aligned)).
#[derive(Debug)]
pub struct BlobWriter<'b> {
    buf: &'b mut [u8],
    arch_id: u32,
    declared: usize,
    written: usize,
    data_end: usize,
}

impl<'b> BlobWriter<'b> {
    /// A writer of a blob of exactly `tensor_count` tensors for architecture `arch_id`
    /// (normally [`PolicySpec::fingerprint`]) into `buf`.
    ///
    /// # Errors
    ///
    /// [`WeightsError::TooManyTensors`] above [`MAX_TENSOR_COUNT`];
    /// [`WeightsError::BufferTooSmall`] if the header and table do not fit `buf`.
    pub fn new(buf: &'b mut [u8], arch_id: u32, tensor_count: usize) -> Result<Self, WeightsError> {
        if tensor_count > MAX_TENSOR_COUNT {
            return Err(WeightsError::TooManyTensors { count: tensor_count });
        }
        let start = data_offset(tensor_count);
        let have = buf.len();
        let head =
            buf.get_mut(..start).ok_or(WeightsError::BufferTooSmall { needed: start, have })?;
        head.fill(0);
        Ok(Self { buf, arch_id, declared: tensor_count, written: 0, data_end: start })
    }

    /// Adds a tensor of `dtype` and `shape` whose little-endian data is `bytes`.
    ///
    /// # Errors
    ///
    /// [`WeightsError::WrongTensorCount`] if all declared tensors were added;
    /// [`WeightsError::InvalidName`]; [`WeightsError::Duplicate`];
    /// [`WeightsError::InvalidShape`] (1 to 4 non-zero dims, sizes within `u32`);
    /// [`WeightsError::DataLength`] unless `bytes.len() == numel · dtype.size()`;
    /// [`WeightsError::BufferTooSmall`]. On error nothing is written.
    pub fn add_raw(
        &mut self,
        name: &str,
        dtype: DType,
        shape: &[usize],
        bytes: &[u8],
    ) -> Result<(), WeightsError> {
        if self.written >= self.declared {
            return Err(WeightsError::WrongTensorCount {
                expected: self.declared,
                found: self.written + 1,
            });
        }
        if !is_valid_name(name) {
            return Err(WeightsError::InvalidName { name: TensorName::new(name) });
        }
        if shape.is_empty() || shape.len() > 4 || shape.contains(&0) {
            return Err(WeightsError::InvalidShape);
        }
        let mut dims = [0u32; 4];
        for (d, &s) in dims.iter_mut().zip(shape) {
            *d = u32::try_from(s).map_err(|_| WeightsError::InvalidShape)?;
        }
        let expected = shape
            .iter()
            .try_fold(dtype.size(), |n, &d| n.checked_mul(d))
            .ok_or(WeightsError::InvalidShape)?;
        if bytes.len() != expected {
            return Err(WeightsError::DataLength { expected, found: bytes.len() });
        }
        let len_bytes = u32::try_from(expected).map_err(|_| WeightsError::InvalidShape)?;
        if self.table_names().any(|n| n == name.as_bytes()) {
            return Err(WeightsError::Duplicate { name: TensorName::new(name) });
        }

        let offset = self.data_end;
        let end = offset.checked_add(expected).ok_or(WeightsError::InvalidShape)?;
        let padded = align_up(end).ok_or(WeightsError::InvalidShape)?;
        let offset32 = u32::try_from(offset).map_err(|_| WeightsError::InvalidShape)?;
        if u32::try_from(padded).is_err() {
            return Err(WeightsError::InvalidShape);
        }
        let have = self.buf.len();
        let region = self
            .buf
            .get_mut(offset..padded)
            .ok_or(WeightsError::BufferTooSmall { needed: padded, have })?;
        let (data, pad) =
            region.split_at_mut_checked(expected).ok_or(WeightsError::InvalidShape)?;
        data.copy_from_slice(bytes);
        pad.fill(0);

        let entry = encode_entry(name, dtype, shape.len(), dims, offset32, len_bytes);
        put(self.buf, HEADER_LEN + ENTRY_LEN * self.written, &entry);
        self.written += 1;
        self.data_end = padded;
        Ok(())
    }

    /// Adds an f32 tensor.
    ///
    /// # Errors
    ///
    /// As [`BlobWriter::add_raw`].
    pub fn add_f32(
        &mut self,
        name: &str,
        shape: &[usize],
        data: &[f32],
    ) -> Result<(), WeightsError> {
        let bytes: &[u8] = bytemuck::try_cast_slice(data)
            .map_err(|_| WeightsError::DataLength { expected: 0, found: data.len() })?;
        self.add_raw(name, DType::F32, shape, bytes)
    }

    /// Adds the f32 tensor `desc` describes (name and shape from the architecture).
    ///
    /// # Errors
    ///
    /// As [`BlobWriter::add_raw`].
    pub fn add_tensor(&mut self, desc: &TensorDesc, data: &[f32]) -> Result<(), WeightsError> {
        let shape = desc.shape.get(..desc.ndim).ok_or(WeightsError::InvalidShape)?;
        self.add_f32(desc.name, shape, data)
    }

    /// Names of the entries written so far.
    fn table_names(&self) -> impl Iterator<Item = &[u8]> {
        let table = self.buf.get(HEADER_LEN..data_offset(self.written)).unwrap_or_default();
        table.chunks_exact(ENTRY_LEN).map(|e| {
            let raw = e.get(..NAME_LEN).unwrap_or_default();
            let n = raw.iter().position(|&b| b == 0).unwrap_or(raw.len());
            raw.get(..n).unwrap_or_default()
        })
    }

    /// Writes the header and checksum; returns the blob's length (`buf[..len]` is the blob).
    ///
    /// # Errors
    ///
    /// [`WeightsError::WrongTensorCount`] unless exactly the declared number of tensors was
    /// added.
    pub fn finish(self) -> Result<usize, WeightsError> {
        if self.written != self.declared {
            return Err(WeightsError::WrongTensorCount {
                expected: self.declared,
                found: self.written,
            });
        }
        let total = self.data_end;
        let as_u32 = |n: usize| u32::try_from(n).map_err(|_| WeightsError::InvalidShape);
        let mut header = Header {
            version: VERSION,
            header_len: HEADER_LEN as u16,
            arch_id: self.arch_id,
            tensor_count: as_u32(self.declared)?,
            table_offset: HEADER_LEN as u32,
            data_offset: as_u32(data_offset(self.declared))?,
            total_len: as_u32(total)?,
            crc32: 0,
        };
        put(self.buf, 0, &header.encode());
        let have = self.buf.len();
        let blob = self
            .buf
            .get_mut(..total)
            .ok_or(WeightsError::BufferTooSmall { needed: total, have })?;
        header.crc32 = checksum(blob);
        put(blob, CRC_OFFSET, &header.crc32.to_le_bytes());
        Ok(total)
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used, clippy::indexing_slicing, clippy::panic)]
mod tests {
    use super::super::{Aligned, Blob};
    use super::*;
    use crate::arch;

    #[test]
    fn f32_blob_len_counts_header_table_and_padded_tensors() {
        let spec = arch::NAV_TEACHER_CPU;
        let (t, n) = spec.tensors();
        let data: usize = t.iter().take(n).map(|d| (d.numel() * 4).next_multiple_of(16)).sum();
        assert_eq!(f32_blob_len(&spec), 32 + 64 * n + data);
        // Usable in a const context, e.g. to size a static.
        const LEN: usize = f32_blob_len(&arch::NAV_STUDENT_CPU);
        assert!(LEN > 4 * arch::NAV_STUDENT_CPU.param_count());
    }

    #[test]
    fn refuses_bad_arguments_and_writes_nothing() {
        let mut buf = Aligned([0u8; 256]);
        let mut w = BlobWriter::new(&mut buf.0, 1, 1).unwrap();
        let e = |r: Result<(), WeightsError>| r.unwrap_err();
        assert!(matches!(e(w.add_f32("", &[1], &[0.0])), WeightsError::InvalidName { .. }));
        assert!(matches!(e(w.add_f32("a b", &[1], &[0.0])), WeightsError::InvalidName { .. }));
        let long = "abcdefghij.abcdefghij.abcdefghij.abcde"; // 37 bytes
        assert!(matches!(e(w.add_f32(long, &[1], &[0.0])), WeightsError::InvalidName { .. }));
        assert_eq!(e(w.add_f32("a", &[], &[])), WeightsError::InvalidShape);
        assert_eq!(e(w.add_f32("a", &[1, 1, 1, 1, 1], &[0.0])), WeightsError::InvalidShape);
        assert_eq!(e(w.add_f32("a", &[0], &[])), WeightsError::InvalidShape);
        assert_eq!(e(w.add_f32("a", &[1 << 40], &[])), WeightsError::InvalidShape);
        assert_eq!(
            e(w.add_f32("a", &[3], &[0.0, 1.0])),
            WeightsError::DataLength { expected: 12, found: 8 }
        );
        assert_eq!(
            e(w.add_f32("a", &[64], &[0.0; 64])),
            WeightsError::BufferTooSmall { needed: 96 + 256, have: 256 }
        );
        w.add_f32("a", &[2], &[1.0, 2.0]).unwrap();
        assert_eq!(
            e(w.add_f32("b", &[1], &[0.0])),
            WeightsError::WrongTensorCount { expected: 1, found: 2 }
        );
        let len = w.finish().unwrap();
        let blob = Blob::parse(&buf.0[..len]).unwrap();
        assert_eq!(blob.tensor("a").unwrap().as_f32().unwrap(), &[1.0, 2.0]);
    }

    #[test]
    fn duplicates_and_missing_tensors() {
        let mut buf = [0u8; 512];
        let mut w = BlobWriter::new(&mut buf, 1, 3).unwrap();
        w.add_f32("a", &[1], &[0.0]).unwrap();
        assert_eq!(
            w.add_f32("a", &[1], &[0.0]).unwrap_err(),
            WeightsError::Duplicate { name: TensorName::new("a") }
        );
        w.add_f32("ab", &[1], &[0.0]).unwrap();
        assert_eq!(
            w.finish().unwrap_err(),
            WeightsError::WrongTensorCount { expected: 3, found: 2 }
        );
    }

    #[test]
    fn buffer_for_the_table_is_checked() {
        let mut buf = [0u8; 95];
        assert_eq!(
            BlobWriter::new(&mut buf, 1, 1).unwrap_err(),
            WeightsError::BufferTooSmall { needed: 96, have: 95 }
        );
        assert_eq!(
            BlobWriter::new(&mut buf, 1, MAX_TENSOR_COUNT + 1).unwrap_err(),
            WeightsError::TooManyTensors { count: MAX_TENSOR_COUNT + 1 }
        );
    }

    /// Golden checksums from the independent Python writer `core/fuzz/make_seeds.py` (zlib's
    /// CRC-32): the same tensors give the same bytes.
    #[test]
    fn matches_the_python_reference_writer() {
        let mut buf = Aligned([0u8; 512]);
        let mut w = BlobWriter::new(&mut buf.0, 0x1234, 1).unwrap();
        w.add_f32("w", &[2, 3], &[0.0, 1.0, 2.0, 3.0, 4.0, 5.0]).unwrap();
        let len = w.finish().unwrap();
        assert_eq!((len, Blob::parse(&buf.0[..len]).unwrap().crc32()), (128, 0xDADE_674E));

        let mut w = BlobWriter::new(&mut buf.0, 0xABCD_0123, 5).unwrap();
        w.add_f32("encoder.fc.weight", &[2, 2], &[1.5, -2.0, 0.25, 8.0]).unwrap();
        w.add_f32("encoder.fc.bias", &[2], &[0.5, -0.5]).unwrap();
        w.add_raw("q", DType::I8, &[3], &[1, 0xFF, 0x80]).unwrap();
        w.add_raw("s", DType::I16, &[1, 2], bytemuck::cast_slice(&[-2i16, 300])).unwrap();
        w.add_raw("l", DType::I32, &[1, 1, 1, 1], bytemuck::cast_slice(&[-70_000i32])).unwrap();
        let len = w.finish().unwrap();
        assert_eq!((len, Blob::parse(&buf.0[..len]).unwrap().crc32()), (432, 0xDAD3_2851));

        let len = BlobWriter::new(&mut buf.0, 7, 0).unwrap().finish().unwrap();
        assert_eq!((len, Blob::parse(&buf.0[..len]).unwrap().crc32()), (32, 0x424C_6BD6));
    }

    #[test]
    fn stale_buffer_contents_do_not_leak_into_the_blob() {
        let mut a = Aligned([0xAAu8; 256]);
        let mut b = Aligned([0x00u8; 256]);
        for buf in [&mut a.0, &mut b.0] {
            let mut w = BlobWriter::new(buf, 9, 1).unwrap();
            w.add_f32("x", &[3], &[1.0, 2.0, 3.0]).unwrap();
            assert_eq!(w.finish().unwrap(), 112);
        }
        assert_eq!(a.0[..112], b.0[..112]);
    }
}
