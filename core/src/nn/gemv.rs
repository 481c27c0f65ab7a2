//! Matrix–vector product with row blocking.

// `j < LANES` indexes `[f32; LANES]` arrays: in bounds by construction, checked by the compiler.
#![allow(clippy::indexing_slicing)]

use super::dot::LANES;

/// Rows processed together: 4 rows × 8 lanes = 32 independent accumulators, enough to hide the
/// floating-point add latency, and each chunk of `x` is loaded once for 4 rows.
const ROWS: usize = 4;

/// `y[r] += dot(W[r], x)` for every row `r` of the row-major `W [y.len(), cols]`.
///
/// Per row the arithmetic is exactly [`super::dot`]'s (same lanes, same reduction tree, same
/// tail order), so a blocked row and a lone row give bit-identical results.
pub fn gemv_acc(w: &[f32], cols: usize, x: &[f32], y: &mut [f32]) {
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
        let [a0, a1, a2, a3] = block4([c0, c1, c2, c3], xc);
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

/// Lane accumulators of four rows: `acc[r][j] = Σ_i W[r][8i + j] · x[8i + j]`, `i` ascending.
///
/// Portable version (Cortex-M, any target without SSE).
#[cfg(not(all(target_arch = "x86_64", target_feature = "sse")))]
#[inline(always)]
fn block4(rows: [&[[f32; LANES]]; ROWS], xc: &[[f32; LANES]]) -> [[f32; LANES]; ROWS] {
    block4_portable(rows, xc)
}

/// The portable lane accumulation; on x86-64 it is the reference the SSE version is tested
/// against bit for bit.
#[cfg_attr(all(target_arch = "x86_64", target_feature = "sse"), allow(dead_code))]
#[inline(always)]
fn block4_portable(rows: [&[[f32; LANES]]; ROWS], xc: &[[f32; LANES]]) -> [[f32; LANES]; ROWS] {
    let [c0, c1, c2, c3] = rows;
    let mut a = [[0.0f32; LANES]; ROWS];
    let [a0, a1, a2, a3] = &mut a;
    for ((((xv, w0), w1), w2), w3) in xc.iter().zip(c0).zip(c1).zip(c2).zip(c3) {
        mac(a0, w0, xv);
        mac(a1, w1, xv);
        mac(a2, w2, xv);
        mac(a3, w3, xv);
    }
    a
}

/// SSE version of the portable `block4`: the same lane-wise multiplies and adds, so the same
/// bits. (LLVM's auto-vectoriser transposes the portable loop across rows and spills.)
#[cfg(all(target_arch = "x86_64", target_feature = "sse"))]
#[inline(always)]
fn block4(rows: [&[[f32; LANES]]; ROWS], xc: &[[f32; LANES]]) -> [[f32; LANES]; ROWS] {
    if crate::cpu::avx2() {
        #[allow(unsafe_code)]
        // SAFETY: `avx2()` said the processor and OS support AVX (implied by AVX2).
        return unsafe { avx::block4(rows, xc) };
    }
    #[allow(unsafe_code)]
    // SAFETY: `sse::block4` only requires SSE, which this cfg guarantees is enabled at compile time.
    unsafe {
        sse::block4(rows, xc)
    }
}

/// AVX version: one 256-bit register holds a row's 8 lanes; the same multiplies and adds.
#[cfg(target_arch = "x86_64")]
mod avx {
    use super::{LANES, ROWS};
    use core::arch::x86_64::{__m256, _mm256_add_ps, _mm256_mul_ps, _mm256_setzero_ps};

    #[target_feature(enable = "avx")]
    pub(super) fn block4(
        rows: [&[[f32; LANES]]; ROWS],
        xc: &[[f32; LANES]],
    ) -> [[f32; LANES]; ROWS] {
        let z = _mm256_setzero_ps();
        let [c0, c1, c2, c3] = rows;
        let (mut a0, mut a1, mut a2, mut a3) = (z, z, z, z);
        for ((((xv, w0), w1), w2), w3) in xc.iter().zip(c0).zip(c1).zip(c2).zip(c3) {
            let x: __m256 = bytemuck::cast(*xv);
            a0 = _mm256_add_ps(a0, _mm256_mul_ps(bytemuck::cast(*w0), x));
            a1 = _mm256_add_ps(a1, _mm256_mul_ps(bytemuck::cast(*w1), x));
            a2 = _mm256_add_ps(a2, _mm256_mul_ps(bytemuck::cast(*w2), x));
            a3 = _mm256_add_ps(a3, _mm256_mul_ps(bytemuck::cast(*w3), x));
        }
        [bytemuck::cast(a0), bytemuck::cast(a1), bytemuck::cast(a2), bytemuck::cast(a3)]
    }
}

#[cfg(all(target_arch = "x86_64", target_feature = "sse"))]
mod sse {
    use super::{LANES, ROWS};
    use core::arch::x86_64::{__m128, _mm_add_ps, _mm_mul_ps, _mm_setzero_ps};

    #[target_feature(enable = "sse")]
    pub(super) fn block4(
        rows: [&[[f32; LANES]]; ROWS],
        xc: &[[f32; LANES]],
    ) -> [[f32; LANES]; ROWS] {
        let z = _mm_setzero_ps();
        let [c0, c1, c2, c3] = rows;
        let (mut a0, mut a1, mut a2, mut a3) = ([z; 2], [z; 2], [z; 2], [z; 2]);
        for ((((xv, w0), w1), w2), w3) in xc.iter().zip(c0).zip(c1).zip(c2).zip(c3) {
            let [x0, x1]: [__m128; 2] = bytemuck::cast(*xv);
            for (a, w) in [(&mut a0, w0), (&mut a1, w1), (&mut a2, w2), (&mut a3, w3)] {
                let [wl, wh]: [__m128; 2] = bytemuck::cast(*w);
                a[0] = _mm_add_ps(a[0], _mm_mul_ps(wl, x0));
                a[1] = _mm_add_ps(a[1], _mm_mul_ps(wh, x1));
            }
        }
        [bytemuck::cast(a0), bytemuck::cast(a1), bytemuck::cast(a2), bytemuck::cast(a3)]
    }
}

/// `a += w ⊙ x` lane-wise: one SIMD multiply and add per 4 (SSE) or 8 (AVX) lanes.
#[inline(always)]
pub(super) fn mac(a: &mut [f32; LANES], w: &[f32; LANES], x: &[f32; LANES]) {
    for j in 0..LANES {
        a[j] += w[j] * x[j];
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

    /// The SSE and AVX kernels (on x86-64, AVX where the CPU has it) and the portable one (what
    /// a Cortex-M runs) give the same bits.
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
            let a = block4(r, &x[..n]);
            let b = block4_portable(r, &x[..n]);
            assert_eq!(a.map(|r| r.map(f32::to_bits)), b.map(|r| r.map(f32::to_bits)), "n = {n}");
            #[cfg(all(target_arch = "x86_64", target_feature = "sse"))]
            {
                #[allow(unsafe_code)]
                // SAFETY: `sse::block4` needs SSE, which this cfg guarantees.
                let c = unsafe { sse::block4(r, &x[..n]) };
                assert_eq!(c.map(|r| r.map(f32::to_bits)), b.map(|r| r.map(f32::to_bits)));
            }
        }
    }
}
