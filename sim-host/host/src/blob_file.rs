//! Weights blobs read from files: the core parses blobs in place and needs them 16-byte
//! aligned, which a `Vec<u8>` does not promise.

/// A blob file's bytes in 16-byte-aligned storage (the core parses blobs in place).
#[derive(Debug)]
pub struct AlignedBlob {
    store: Vec<u128>,
    len: usize,
}

impl AlignedBlob {
    /// Copies `bytes`.
    pub fn new(bytes: &[u8]) -> Self {
        let mut store = vec![0u128; bytes.len().div_ceil(16)];
        let dst: &mut [u8] = bytemuck::cast_slice_mut(&mut store);
        dst[..bytes.len()].copy_from_slice(bytes);
        Self { store, len: bytes.len() }
    }
    /// The bytes, 16-byte aligned.
    pub fn bytes(&self) -> &[u8] {
        &bytemuck::cast_slice::<u128, u8>(&self.store)[..self.len]
    }
}
