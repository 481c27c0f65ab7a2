//! Shared test helpers: named tolerance tiers and a small blob builder.
#![allow(dead_code)]

use ramm_core::arch::PolicySpec;
use ramm_core::weights::{BlobWriter, f32_blob_len};

/// How close two results must be. Never a bare `1e-3` in a test: pick the tier that states the
/// contract.
#[derive(Clone, Copy, Debug)]
pub enum Tol {
    /// Bit-identical (determinism contracts).
    Exact,
    /// Within `n` units in the last place, relative to the larger magnitude.
    Ulp(u32),
    /// `|a − b| ≤ abs + rel·max(|a|, |b|)`: accumulated rounding of reordered sums.
    Mixed { abs: f32, rel: f32 },
}

impl Tol {
    /// Reordered f32 dot products of length `n` with |terms| ≤ `scale`: the classic bound
    /// `n·ε·Σ|xᵢyᵢ|`, loosened by 2 for the activations downstream.
    pub fn reordered_sum(n: usize, scale: f32) -> Tol {
        Tol::Mixed { abs: 2.0 * n as f32 * f32::EPSILON * scale, rel: 8.0 * f32::EPSILON }
    }

    pub fn check(self, got: &[f32], want: &[f32]) -> Result<(), String> {
        if got.len() != want.len() {
            return Err(format!("length {} vs {}", got.len(), want.len()));
        }
        for (i, (&g, &w)) in got.iter().zip(want).enumerate() {
            let ok = match self {
                Tol::Exact => g.to_bits() == w.to_bits(),
                Tol::Ulp(n) => {
                    let m = g.abs().max(w.abs()).max(f32::MIN_POSITIVE);
                    (g - w).abs() <= n as f32 * f32::EPSILON * m
                }
                Tol::Mixed { abs, rel } => (g - w).abs() <= abs + rel * g.abs().max(w.abs()),
            };
            if !ok {
                return Err(format!("index {i}: got {g:e}, want {w:e} ({self:?})"));
            }
        }
        Ok(())
    }
}

/// A 16-aligned byte buffer.
pub struct AlignedBuf(Vec<u128>, usize);

impl AlignedBuf {
    pub fn new(len: usize) -> Self {
        Self(vec![0; len.div_ceil(16)], len)
    }
    pub fn bytes(&self) -> &[u8] {
        &bytemuck::cast_slice(&self.0)[..self.1]
    }
    pub fn bytes_mut(&mut self) -> &mut [u8] {
        let n = self.1;
        &mut bytemuck::cast_slice_mut(&mut self.0)[..n]
    }
}

/// A blob for `spec` whose tensor `i` is produced by `fill(i, name, numel)`.
pub fn blob_for(spec: &PolicySpec, mut fill: impl FnMut(usize, &str, usize) -> Vec<f32>) -> AlignedBuf {
    let (table, n) = spec.tensors();
    let mut buf = AlignedBuf::new(f32_blob_len(spec));
    let mut w = BlobWriter::new(buf.bytes_mut(), spec.fingerprint(), n).unwrap();
    for (i, d) in table.iter().take(n).enumerate() {
        let data = fill(i, d.name, d.numel());
        w.add_tensor(d, &data).unwrap();
    }
    let len = w.finish().unwrap();
    buf.1 = len;
    buf
}

/// Deterministic pseudo-random values in `[-scale, scale)`.
pub fn values(seed: u64, n: usize, scale: f32) -> Vec<f32> {
    let mut s = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
    (0..n)
        .map(|_| {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            ((s >> 40) as f32 / 16_777_216.0 * 2.0 - 1.0) * scale
        })
        .collect()
}

/// A blob with random weights scaled by `1/√fan_in` and a non-trivial normaliser.
pub fn random_blob(spec: &PolicySpec, seed: u64) -> AlignedBuf {
    let (table, _) = spec.tensors();
    blob_for(spec, |i, name, n| match name {
        "obs_norm.mean" => values(seed + i as u64, n, 0.5),
        "obs_norm.std" => values(seed + i as u64, n, 0.5).into_iter().map(|v| v.abs() + 0.5).collect(),
        _ => {
            let d = &table[i];
            let fan_in = if d.ndim == 1 { 64 } else { d.numel() / d.shape[0] };
            values(seed + i as u64, n, 1.5 / (fan_in as f32).sqrt())
        }
    })
}
