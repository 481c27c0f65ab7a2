//! The weights blob: a flat, checksummed, little-endian container of named tensors that the
//! policies read in place (zero copy), its writer, and the JSON manifest shipped beside it.
//!
//! - [`Blob::parse`] validates a blob completely, once; then [`Blob::f32_tensor`] hands a policy
//!   loader `&[f32]` views straight into the (flash-resident) bytes.
//! - [`BlobWriter`] writes a blob into a caller buffer; [`f32_blob_len`] sizes that buffer at
//!   compile time.
//! - [`Manifest`] says which architecture, training run and risk settings a blob belongs to.
//!
//! No `unsafe`, no allocation, and no input makes any function here panic: every malformed blob
//! or manifest is a [`WeightsError`].
//!
//! # Blob format, version 1
//!
//! All integers are little-endian. Offsets are from the first byte of the blob.
//!
//! ## Header (32 bytes, at offset 0)
//!
//! | offset | size | field          | rule                                                       |
//! |-------:|-----:|----------------|------------------------------------------------------------|
//! |      0 |    4 | `magic`        | `b"RMMW"`                                                  |
//! |      4 |    2 | `version`      | `u16`, 1                                                   |
//! |      6 |    2 | `header_len`   | `u16`, 32                                                  |
//! |      8 |    4 | `arch_id`      | `u32`, [`PolicySpec::fingerprint`](crate::arch::PolicySpec::fingerprint) of the architecture |
//! |     12 |    4 | `tensor_count` | `u32`, entries in the table, at most [`MAX_TENSOR_COUNT`]  |
//! |     16 |    4 | `table_offset` | `u32`, ≥ 32                                                |
//! |     20 |    4 | `data_offset`  | `u32`, multiple of 16, ≥ `table_offset + 64 · tensor_count`, ≤ `total_len` |
//! |     24 |    4 | `total_len`    | `u32`, length of the whole blob (= the input's length)     |
//! |     28 |    4 | `crc32`        | `u32`, CRC-32/IEEE of every byte of the blob except these four |
//!
//! The checksum is CRC-32/IEEE (zlib's `crc32`): reflected polynomial `0xEDB8_8320`, initial
//! value and final XOR `0xFFFF_FFFF`, computed over `blob[0..28]` followed by
//! `blob[32..total_len]`.
//!
//! ## Tensor table (`tensor_count` entries of 64 bytes, at `table_offset`)
//!
//! | offset | size | field       | rule                                                          |
//! |-------:|-----:|-------------|---------------------------------------------------------------|
//! |      0 |   36 | `name`      | ASCII, NUL-padded: 1 to 36 bytes of `0x21..=0x7E` (no spaces), then only NULs |
//! |     36 |    1 | `dtype`     | `u8`: 1 = f32, 2 = i8, 3 = i16, 4 = i32 ([`DType`])           |
//! |     37 |    1 | `ndim`      | `u8`, 1 to 4                                                  |
//! |     38 |    2 | reserved    | 0                                                             |
//! |     40 |   16 | `shape`     | `[u32; 4]`, outermost first; used dims non-zero, unused dims 0 |
//! |     56 |    4 | `offset`    | `u32`, multiple of 16                                         |
//! |     60 |    4 | `len_bytes` | `u32`, `= numel · dtype size`                                 |
//!
//! Every tensor's data `offset..offset + len_bytes` lies inside `data_offset..total_len`; no two
//! tensors' data overlap; no two tensors share a name. Element data is little-endian, row-major
//! in the shape's order (PyTorch's contiguous layout). Bytes not covered by a tensor (padding)
//! are covered by the checksum but otherwise unconstrained; [`BlobWriter`] writes zeros, places
//! the table at 32, the data right after it, every tensor 16-aligned in the order added, and pads
//! `total_len` to 16.
//!
//! The architecture id is not checked by [`Blob::parse`] (a blob is well-formed on its own); a
//! loader calls [`Blob::check_arch`] or [`Blob::check_spec`].
//!
//! # Alignment
//!
//! [`Blob::parse`] refuses input that does not start on a 16-byte boundary
//! ([`WeightsError::Misaligned`]); with that and 16-aligned tensor offsets, every tensor is
//! aligned enough to be viewed as `&[f32]` (or `i16`, `i32`) without copying. Keep blobs in an
//! [`Aligned`] wrapper:
//!
//! ```ignore
//! use ramm_core::weights::{Aligned, Blob};
//! static BLOB: &Aligned<[u8]> = &Aligned(*include_bytes!("nav-student-cpu.rmw"));
//!
//! let blob = Blob::parse(&BLOB.0)?;
//! blob.check_spec(&ramm_core::arch::NAV_STUDENT_CPU)?;
//! ```
//!
//! # Endianness
//!
//! Tensor data is read in place as native numbers, so this module assumes a little-endian target
//! (x86_64, aarch64, ARM Cortex-M all are); building for a big-endian target is a compile error.
//!
//! # Example
//!
//! ```
//! use ramm_core::weights::{Aligned, Blob, BlobWriter, WeightsError};
//!
//! let mut buf = Aligned([0u8; 256]);
//! let mut w = BlobWriter::new(&mut buf.0, 0x1234_5678, 2)?;
//! w.add_f32("fc.weight", &[2, 3], &[1.0, 2.0, 3.0, 4.0, 5.0, 6.0])?;
//! w.add_f32("fc.bias", &[2], &[0.5, -0.5])?;
//! let len = w.finish()?;
//!
//! let blob = Blob::parse(&buf.0[..len])?;
//! assert_eq!(blob.arch_id(), 0x1234_5678);
//! let bias = blob.tensor("fc.bias")?.as_f32()?;
//! assert_eq!(bias.len(), 2);
//! assert!(matches!(blob.tensor("lstm.weight_ih"), Err(WeightsError::MissingTensor { .. })));
//! # Ok::<(), WeightsError>(())
//! ```
#![deny(missing_docs)]

#[cfg(target_endian = "big")]
compile_error!(
    "ramm_core::weights reads little-endian tensor data in place and supports little-endian \
     targets only"
);

mod blob;
pub mod crc32;
mod error;
mod manifest;
mod writer;

pub use blob::{
    Aligned, Blob, CRC_OFFSET, DType, ENTRY_LEN, HEADER_LEN, Header, MAGIC, NAME_LEN, TensorView,
    Tensors, VERSION, is_valid_name,
};
pub use error::{ManifestError, TableFault, TensorName, WeightsError};
pub use manifest::{
    BlobInfo, CameraInfo, Evaluation, MANIFEST_FORMAT, Manifest, NormaliserInfo, Provenance,
    Quantisation, RiskInfo,
};
pub use writer::{BlobWriter, f32_blob_len};

/// Alignment, in bytes, of a blob's start, its data region and every tensor's data.
pub const ALIGN: usize = 16;

/// Most tensors a blob may hold (bounds the parser's work on hostile input).
pub const MAX_TENSOR_COUNT: usize = 1024;
