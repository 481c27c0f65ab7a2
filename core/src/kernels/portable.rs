//! The portable kernels: what a Cortex-M (and any target without a vector family here) runs,
//! and on x86-64 the reference its vector kernels ([`super::x86`]) are tested against bit for
//! bit. Plain loops written in the shape LLVM vectorises or maps onto the DSP instructions.

use crate::arch::CONV_BLOCK;
use crate::nn::{F32_LANES as LANES, GEMV_ROWS as ROWS};
use crate::phase::Taps;
use crate::qnn::dot::LANES as I16_LANES;

/// The lane accumulators of four rows of [`crate::nn::gemv_acc`]:
/// `acc[r][j] = Σ_i W[r][8i + j] · x[8i + j]`, `i` ascending.
#[cfg_attr(all(target_arch = "x86_64", target_feature = "sse"), allow(dead_code))]
#[inline(always)]
pub(crate) fn block4(rows: [&[[f32; LANES]]; ROWS], xc: &[[f32; LANES]]) -> [[f32; LANES]; ROWS] {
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

/// `a += w ⊙ x` lane-wise: one SIMD multiply and add per 4 (SSE) or 8 (AVX) lanes.
#[inline(always)]
#[allow(clippy::indexing_slicing)] // `j < LANES`: in bounds by construction.
pub(crate) fn mac(a: &mut [f32; LANES], w: &[f32; LANES], x: &[f32; LANES]) {
    for j in 0..LANES {
        a[j] += w[j] * x[j];
    }
}

/// The portable [`dot_i16`](crate::qnn::dot::dot_i16) and
/// [`dot_i8_i16`](crate::qnn::dot::dot_i8_i16) (what a Cortex-M runs): adjacent products summed
/// in pairs, the shape LLVM's ARM parallel-DSP pass turns into one `SMLAD` (two 16-bit
/// multiply-accumulates) per pair on a Cortex-M4/M7; four lane sums, then their total.
#[cfg_attr(all(target_arch = "x86_64", target_feature = "sse2"), allow(dead_code))]
#[inline(always)]
pub(crate) fn dot_pairs<A: Copy + Into<i32>>(a: &[[A; I16_LANES]], b: &[[i16; I16_LANES]]) -> i32 {
    let mut acc = [0i32; I16_LANES / 2];
    for (x, y) in a.iter().zip(b) {
        let (xp, _) = x.as_chunks::<2>();
        let (yp, _) = y.as_chunks::<2>();
        for ((s, &[x0, x1]), &[y0, y1]) in acc.iter_mut().zip(xp).zip(yp) {
            let pair = x0.into() * i32::from(y0) + x1.into() * i32::from(y1);
            *s = s.wrapping_add(pair);
        }
    }
    acc.iter().fold(0i32, |t, &v| t.wrapping_add(v))
}
/// One block of the f32 convolution ([`crate::nn::Conv2d`]) for `F` filters:
/// `acc[f][j] = b_f + Σ_k W_f[k] · planes[offset_k + p0 + j]`, `k` ascending.
#[inline(always)]
pub(crate) fn conv_block<const F: usize>(
    w: [&[f32]; F],
    b: [f32; F],
    planes: &[f32],
    taps: &Taps<'_>,
    p0: usize,
) -> [[f32; CONV_BLOCK]; F] {
    let mut acc = b.map(|b| [b; CONV_BLOCK]);
    taps.for_each(|k, off| {
        let Some(src) = planes.get(off + p0..).and_then(<[f32]>::first_chunk::<CONV_BLOCK>) else {
            return;
        };
        for (a, f) in acc.iter_mut().zip(w) {
            let wk = f.get(k).copied().unwrap_or(0.0);
            for (x, &v) in a.iter_mut().zip(src) {
                *x += wk * v;
            }
        }
    });
    acc
}
