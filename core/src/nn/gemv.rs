//! Matrix–vector product with row blocking.

// `j < LANES` indexes `[f32; LANES]` arrays: in bounds by construction, checked by the compiler.
#![allow(clippy::indexing_slicing)]

use super::dot::LANES;
use crate::kernels::Kernels;
#[cfg(not(all(target_arch = "x86_64", target_feature = "sse")))]
use crate::kernels::portable;
#[cfg(all(target_arch = "x86_64", target_feature = "sse"))]
use crate::kernels::x86;

/// Rows processed together: 4 rows × 8 lanes = 32 independent accumulators, enough to hide the
/// floating-point add latency, and each chunk of `x` is loaded once for 4 rows.
pub(crate) const ROWS: usize = 4;

/// `y[r] += dot(W[r], x)` for every row `r` of the row-major `W [y.len(), cols]`.
///
/// Per row the arithmetic is exactly [`super::dot`]'s (same lanes, same reduction tree, same
/// tail order), so a blocked row and a lone row give bit-identical results, whichever of the
/// `kernels` runs.
pub fn gemv_acc(kernels: Kernels, w: &[f32], cols: usize, x: &[f32], y: &mut [f32]) {
    if cols == 0 {
        return;
    }
    let x = x.get(..cols).unwrap_or(x);
    let (xc, xt) = x.as_chunks::<LANES>();
    let mut rows = w.chunks_exact(cols);
    let mut ys = y.chunks_exact_mut(ROWS);
    for yb in ys.by_ref() {
        let (Some(r0), Some(r1), Some(r2), Some(r3)) =
            (rows.next(), rows.next(), rows.next(), rows.next())
        else {
            return;
        };
        let (c0, t0) = r0.as_chunks::<LANES>();
        let (c1, t1) = r1.as_chunks::<LANES>();
        let (c2, t2) = r2.as_chunks::<LANES>();
        let (c3, t3) = r3.as_chunks::<LANES>();
        let [a0, a1, a2, a3] = block4(kernels, [c0, c1, c2, c3], xc);
        if let [y0, y1, y2, y3] = yb {
            *y0 += reduce(a0, t0, xt);
            *y1 += reduce(a1, t1, xt);
            *y2 += reduce(a2, t2, xt);
            *y3 += reduce(a3, t3, xt);
        }
    }
    for (out, row) in ys.into_remainder().iter_mut().zip(rows) {
        *out += super::dot(row, x);
    }
}

/// Lane accumulators of four rows: `acc[r][j] = Σ_i W[r][8i + j] · x[8i + j]`, `i` ascending:
/// AVX where `kernels` allows it, SSE on any other x86-64 (LLVM's auto-vectoriser transposes
/// the portable loop across rows and spills), the portable loop elsewhere — the same lane-wise
/// multiplies and adds, so the same bits.
#[inline(always)]
fn block4(
    kernels: Kernels,
    rows: [&[[f32; LANES]]; ROWS],
    xc: &[[f32; LANES]],
) -> [[f32; LANES]; ROWS] {
    #[cfg(all(target_arch = "x86_64", target_feature = "sse"))]
    {
        if kernels.avx2() {
            #[allow(unsafe_code)]
            // SAFETY: `kernels` allows AVX2 only where the processor and OS support it (AVX
            // is implied).
            return unsafe { x86::avx2::block4_f32(rows, xc) };
        }
        #[allow(unsafe_code)]
        // SAFETY: `sse::block4` only requires SSE, which this cfg guarantees at compile time.
        unsafe {
            x86::sse::block4(rows, xc)
        }
    }
    #[cfg(not(all(target_arch = "x86_64", target_feature = "sse")))]
    {
        let _ = kernels;
        portable::block4(rows, xc)
    }
}

/// The lane reduction and tail of [`super::dot`].
#[inline(always)]
pub(super) fn reduce(acc: [f32; LANES], wt: &[f32], xt: &[f32]) -> f32 {
    let [a0, a1, a2, a3, a4, a5, a6, a7] = acc;
    let mut sum = ((a0 + a1) + (a2 + a3)) + ((a4 + a5) + (a6 + a7));
    for (&w, &x) in wt.iter().zip(xt) {
        sum += w * x;
    }
    sum
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kernels::{Level, portable};

    /// Every kernel family this processor offers (on x86-64 SSE and AVX where the CPU has it)
    /// and the portable one (what a Cortex-M runs) give the same bits.
    #[test]
    fn simd_and_portable_blocks_are_bit_identical() {
        let mut seed = 0x1234_5678u32;
        let mut next = || {
            seed ^= seed << 13;
            seed ^= seed >> 17;
            seed ^= seed << 5;
            (seed as f32 / u32::MAX as f32 - 0.5) * 3.0
        };
        for n in [0usize, 1, 3, 17] {
            let rows: [[[f32; LANES]; 17]; ROWS] = core::array::from_fn(|_| {
                core::array::from_fn(|_| core::array::from_fn(|_| next()))
            });
            let x: [[f32; LANES]; 17] = core::array::from_fn(|_| core::array::from_fn(|_| next()));
            let r = [&rows[0][..n], &rows[1][..n], &rows[2][..n], &rows[3][..n]];
            let b = portable::block4(r, &x[..n]);
            for level in Level::ALL {
                let a = block4(Kernels::at_most(level), r, &x[..n]);
                let (a, b) = (a.map(|r| r.map(f32::to_bits)), b.map(|r| r.map(f32::to_bits)));
                assert_eq!(a, b, "n = {n}, {}", level.name());
            }
        }
    }
}
