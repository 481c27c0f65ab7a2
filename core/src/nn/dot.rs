//! The inner product every dense layer is built on.

/// Lanes of the accumulator: 8 independent partial sums, which LLVM keeps in SIMD registers
/// (2×SSE or 1×AVX on x86-64, scalar VFP registers on a Cortex-M4F).
pub(crate) const LANES: usize = 8;

/// `Σ aᵢ·bᵢ` over `min(a.len(), b.len())` elements, in a fixed order: lane `j` sums the products
/// at indices `≡ j (mod 8)`, the lanes are added as a balanced tree, then the tail sequentially.
///
/// The order is part of the determinism contract (host and Cortex-M agree bit for bit); it differs
/// from the naive left-to-right sum by rounding only (see `core/tests/kernels.rs`).
#[inline]
pub fn dot(a: &[f32], b: &[f32]) -> f32 {
    let n = a.len().min(b.len());
    let (a, b) = (a.get(..n).unwrap_or(&[]), b.get(..n).unwrap_or(&[]));
    let (ca, ta) = a.as_chunks::<LANES>();
    let (cb, tb) = b.as_chunks::<LANES>();
    let mut acc = [0.0f32; LANES];
    for (x, y) in ca.iter().zip(cb) {
        crate::kernels::portable::mac(&mut acc, x, y);
    }
    super::gemv::reduce(acc, ta, tb)
}
