//! The inner product every layer is built on.

/// Lanes of the accumulator: 8 independent partial sums, which LLVM keeps in SIMD registers
/// (2×SSE on x86-64, scalar VFP registers on a Cortex-M4F).
const LANES: usize = 8;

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
        for ((s, &xi), &yi) in acc.iter_mut().zip(x).zip(y) {
            *s += xi * yi;
        }
    }
    let [a0, a1, a2, a3, a4, a5, a6, a7] = acc;
    let mut sum = ((a0 + a1) + (a2 + a3)) + ((a4 + a5) + (a6 + a7));
    for (&x, &y) in ta.iter().zip(tb) {
        sum += x * y;
    }
    sum
}
