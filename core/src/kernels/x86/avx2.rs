//! The AVX2 kernels (x86-64, run where [`crate::kernels::Kernels`] allows AVX2): the int8 ones
//! and, at the end, the two f32 ones (the matrix–vector block and the convolution block).
//!
//! Integer arithmetic is exact, so these equal the portable kernels and the reference element
//! for element whatever order they sum in (`core/tests/quant.rs`, and the unit tests below).
//!
//! - [`dot4_i8_i16`]: four int8 rows against one widened input, 16 products per `vpmaddwd`.
//! - [`conv_block4`]: a block of 16 output pixels of 4 filters over the int16 phase planes
//!   ([`crate::arch::PhaseGrid`]), two taps per `vpmaddwd` (the taps' runs interleaved in
//!   registers, the filters' weights pre-paired).
//! - [`requantize8`]: [`crate::qnn::requantize`] for 8 accumulators of one output channel, with the
//!   64-bit rounding shift done on a biased unsigned value (AVX2 has no 64-bit arithmetic
//!   shift).
#![allow(unsafe_code)]

use core::arch::x86_64::{
    __m128i, __m256i, _mm_add_epi32, _mm_cvtsi32_si128, _mm_unpackhi_epi32, _mm_unpackhi_epi64,
    _mm_unpacklo_epi32, _mm_unpacklo_epi64, _mm256_add_epi32, _mm256_add_epi64, _mm256_and_si256,
    _mm256_blend_epi32, _mm256_blendv_epi8, _mm256_castsi256_si128, _mm256_cmpgt_epi16,
    _mm256_cmpgt_epi64, _mm256_cvtepi8_epi16, _mm256_extracti128_si256, _mm256_loadu_si256,
    _mm256_madd_epi16, _mm256_mul_epi32, _mm256_packs_epi32, _mm256_set1_epi16, _mm256_set1_epi32,
    _mm256_set1_epi64x, _mm256_setzero_si256, _mm256_slli_epi64, _mm256_srl_epi64,
    _mm256_srli_epi64, _mm256_sub_epi64, _mm256_unpackhi_epi16, _mm256_unpacklo_epi16,
};

use crate::arch::CONV_BLOCK;
use crate::nn::{F32_LANES, GEMV_ROWS};
use crate::phase::Taps;
use core::arch::x86_64::{
    __m256, _mm256_add_ps, _mm256_broadcast_ss, _mm256_loadu_ps, _mm256_mul_ps, _mm256_set1_ps,
    _mm256_setzero_ps,
};

/// Totals of four accumulators, lane `j` of the result the sum of `acc[j]`'s lanes.
#[target_feature(enable = "avx2")]
fn totals4(acc: [__m256i; 4]) -> [i32; 4] {
    let fold = |a: __m256i| -> __m128i {
        _mm_add_epi32(_mm256_castsi256_si128(a), _mm256_extracti128_si256::<1>(a))
    };
    let [a0, a1, a2, a3] = acc.map(fold);
    let t0 = _mm_add_epi32(_mm_unpacklo_epi32(a0, a1), _mm_unpackhi_epi32(a0, a1));
    let t1 = _mm_add_epi32(_mm_unpacklo_epi32(a2, a3), _mm_unpackhi_epi32(a2, a3));
    bytemuck::cast(_mm_add_epi32(_mm_unpacklo_epi64(t0, t1), _mm_unpackhi_epi64(t0, t1)))
}

/// `Σ_i rows[r][i]·x[i]` for four rows over `min(len)` elements: whole chunks of 16 with AVX2,
/// the rest with the baseline kernel.
#[target_feature(enable = "avx2")]
pub(crate) fn dot4_i8_i16(rows: [&[i8]; 4], x: &[i16]) -> [i32; 4] {
    let n = rows.iter().fold(x.len(), |n, r| n.min(r.len()));
    let body = n / 16 * 16;
    let (xc, _) = x.get(..body).unwrap_or_default().as_chunks::<16>();
    let [r0, r1, r2, r3] = rows.map(|r| r.get(..body).unwrap_or_default().as_chunks::<16>().0);
    let z = _mm256_setzero_si256();
    let mut acc = [z; 4];
    for ((((xv, w0), w1), w2), w3) in xc.iter().zip(r0).zip(r1).zip(r2).zip(r3) {
        let xv: __m256i = bytemuck::cast(*xv);
        for (a, w) in acc.iter_mut().zip([w0, w1, w2, w3]) {
            let w = _mm256_cvtepi8_epi16(bytemuck::cast::<[i8; 16], __m128i>(*w));
            *a = _mm256_add_epi32(*a, _mm256_madd_epi16(w, xv));
        }
    }
    let tail = n - body;
    if tail > 0 && n >= 16 {
        // The last 16 elements of every row, the lanes already summed masked off in `x`.
        let start = n - 16;
        let xw: __m256i =
            x.get(start..n).and_then(|v| v.first_chunk::<16>()).map_or(z, |v| bytemuck::cast(*v));
        let lane: __m256i = bytemuck::cast(core::array::from_fn::<i16, 16, _>(|j| j as i16));
        let keep = _mm256_cmpgt_epi16(lane, _mm256_set1_epi16(15 - tail as i16));
        let xm = _mm256_and_si256(xw, keep);
        for (a, r) in acc.iter_mut().zip(rows) {
            let Some(w) = r.get(start..n).and_then(|v| v.first_chunk::<16>()) else { continue };
            let w = _mm256_cvtepi8_epi16(bytemuck::cast::<[i8; 16], __m128i>(*w));
            *a = _mm256_add_epi32(*a, _mm256_madd_epi16(w, xm));
        }
        return totals4(acc);
    }
    let mut out = totals4(acc);
    let xt = x.get(body..n).unwrap_or_default();
    for (o, r) in out.iter_mut().zip(rows) {
        *o = o.wrapping_add(crate::qnn::dot::dot_i8_i16(r.get(body..n).unwrap_or_default(), xt));
    }
    out
}

/// [`crate::qnn::requantize`] of `acc + bias` for 8 accumulators of one channel, as int32 lanes in
/// `−128..=127`. `zero_point` must be in `−128..=127` (then saturating to int32 first, as the
/// scalar code does, cannot change the int8 result).
#[target_feature(enable = "avx2")]
#[inline]
pub(crate) fn requantize8(
    acc: __m256i,
    bias: i32,
    multiplier: i32,
    shift: i32,
    zero_point: i32,
) -> __m256i {
    let x = _mm256_add_epi32(acc, _mm256_set1_epi32(bias));
    let m = _mm256_set1_epi32(multiplier);
    // Products of the even and the odd lanes, 64-bit: |x·m| ≤ 2⁶².
    let even = _mm256_mul_epi32(x, m);
    let odd = _mm256_mul_epi32(_mm256_srli_epi64::<32>(x), m);
    // round(p / 2^e) half up = ((p + 2^(e−1) + 2⁶²) >>> e) − 2^(62−e): the biased value is
    // non-negative and below 2⁶⁴, and 2⁶² is a multiple of 2^e, so the logical shift is exact.
    let e = (31 - shift.clamp(-31, 30)).clamp(0, 62);
    let half = (1i64 << e) >> 1;
    let add = _mm256_set1_epi64x(half + (1i64 << 62));
    let sub = _mm256_set1_epi64x(1i64 << (62 - e));
    let count = _mm_cvtsi32_si128(e);
    let lo = _mm256_set1_epi64x(-128 - i64::from(zero_point));
    let hi = _mm256_set1_epi64x(127 - i64::from(zero_point));
    let round_clamp = |p: __m256i| -> __m256i {
        let r = _mm256_sub_epi64(_mm256_srl_epi64(_mm256_add_epi64(p, add), count), sub);
        let r = _mm256_blendv_epi8(r, lo, _mm256_cmpgt_epi64(lo, r));
        _mm256_blendv_epi8(r, hi, _mm256_cmpgt_epi64(r, hi))
    };
    let (even, odd) = (round_clamp(even), round_clamp(odd));
    let both = _mm256_blend_epi32::<0b1010_1010>(even, _mm256_slli_epi64::<32>(odd));
    _mm256_add_epi32(both, _mm256_set1_epi32(zero_point))
}

/// The accumulators of 16 output pixels (from `p0`) of 4 filters: `Σ_k W_f[k]·x_k`, taps in
/// pairs. `pairs[f][j]` is filter `f`'s weights `k = 2j` (low half) and `2j + 1` (high half;
/// 0 past the last tap). Returns per filter the pixels `0–3, 8–11` and `4–7, 12–15` (the
/// order `vpunpck*` leaves them in, which `vpackssdw` undoes).
///
/// # Safety
/// Every run read must be inside `planes`: `offset + p0 + 16 ≤ planes.len()` for each tap (what
/// [`Taps::fits`] checks), and every `pairs[f]` must hold `⌈taps / 2⌉` pairs.
#[target_feature(enable = "avx2")]
pub(crate) unsafe fn conv_block4(
    pairs: [&[[i16; 2]]; 4],
    planes: &[i16],
    taps: &Taps<'_>,
    p0: usize,
) -> [[__m256i; 2]; 4] {
    let z = _mm256_setzero_si256();
    let mut acc = [[z; 2]; 4];
    let base = planes.as_ptr();
    // Each pair is read as one (possibly unaligned) int32: low half 2j, high half 2j + 1.
    let [q0, q1, q2, q3] = pairs.map(|p| p.as_ptr().cast::<i32>());
    let mut step = |o0: usize, o1: usize, j: usize| {
        // SAFETY: both runs are inside `planes` and `j` is a valid pair, by the contract; the
        // pairs may be unaligned.
        let (a, b, w) = unsafe {
            (
                _mm256_loadu_si256(base.add(o0 + p0).cast()),
                _mm256_loadu_si256(base.add(o1 + p0).cast()),
                [
                    q0.add(j).read_unaligned(),
                    q1.add(j).read_unaligned(),
                    q2.add(j).read_unaligned(),
                    q3.add(j).read_unaligned(),
                ],
            )
        };
        let (lo, hi) = (_mm256_unpacklo_epi16(a, b), _mm256_unpackhi_epi16(a, b));
        for (acc, w) in acc.iter_mut().zip(w) {
            let w = _mm256_set1_epi32(w);
            acc[0] = _mm256_add_epi32(acc[0], _mm256_madd_epi16(lo, w));
            acc[1] = _mm256_add_epi32(acc[1], _mm256_madd_epi16(hi, w));
        }
    };
    // An odd last tap comes paired with itself; its pair's high weight is 0.
    taps.for_each_pair(|j, o0, o1| step(o0, o1, j));
    acc
}

/// 16 requantised outputs of one filter from [`conv_block4`]'s two accumulators, in pixel
/// order, as int16.
#[target_feature(enable = "avx2")]
pub(crate) fn requantize16(
    acc: [__m256i; 2],
    bias: i32,
    multiplier: i32,
    shift: i32,
    zero_point: i32,
) -> [i16; 16] {
    let [a, b] = acc;
    let a = requantize8(a, bias, multiplier, shift, zero_point);
    let b = requantize8(b, bias, multiplier, shift, zero_point);
    bytemuck::cast(_mm256_packs_epi32(a, b))
}

/// [`crate::qnn::quantize_slice`]: [`crate::qnn::quantize_f32`]'s steps on 8 lanes (NaN → 0, clamp to
/// ±1024, `+ 0.5`, truncate and correct to the floor, add the zero point, saturate), then the
/// tail one by one.
#[target_feature(enable = "avx2")]
pub(crate) fn quantize_slice(xs: &[f32], out: &mut [i8], inv_scale: f32, zero_point: i32) {
    use core::arch::x86_64::{
        __m256, _CMP_GT_OQ, _CMP_ORD_Q, _mm256_add_epi32, _mm256_add_ps, _mm256_and_ps,
        _mm256_castps_si256, _mm256_cmp_ps, _mm256_cvtepi32_ps, _mm256_cvttps_epi32,
        _mm256_max_epi32, _mm256_max_ps, _mm256_min_epi32, _mm256_min_ps, _mm256_mul_ps,
        _mm256_set1_ps,
    };
    let (xc, xt) = xs.as_chunks::<8>();
    let (oc, ot) = out.as_chunks_mut::<8>();
    let (inv, lo, hi, half) = (
        _mm256_set1_ps(inv_scale),
        _mm256_set1_ps(-1024.0),
        _mm256_set1_ps(1024.0),
        _mm256_set1_ps(0.5),
    );
    let (zp, qlo, qhi) =
        (_mm256_set1_epi32(zero_point), _mm256_set1_epi32(-128), _mm256_set1_epi32(127));
    for (x, o) in xc.iter().zip(oc.iter_mut()) {
        let x: __m256 = bytemuck::cast(*x);
        let v = _mm256_mul_ps(x, inv);
        let v = _mm256_and_ps(v, _mm256_cmp_ps::<_CMP_ORD_Q>(v, v)); // NaN → +0
        let t = _mm256_add_ps(_mm256_min_ps(_mm256_max_ps(v, lo), hi), half);
        let i = _mm256_cvttps_epi32(t);
        // `(i as f32) > t` is all ones (−1) where the truncation went up: add it.
        let up = _mm256_castps_si256(_mm256_cmp_ps::<_CMP_GT_OQ>(_mm256_cvtepi32_ps(i), t));
        let q = _mm256_add_epi32(_mm256_add_epi32(i, up), zp);
        let q: [i32; 8] = bytemuck::cast(_mm256_min_epi32(_mm256_max_epi32(q, qlo), qhi));
        *o = q.map(|v| v as i8);
    }
    for (q, &x) in ot.iter_mut().zip(xt) {
        *q = crate::qnn::quantize_f32(x, inv_scale, zero_point);
    }
}

// --- f32 ------------------------------------------------------------------------------------

/// [`crate::kernels::portable::block4`] with one 256-bit register per row: the same multiplies
/// and adds.
#[target_feature(enable = "avx")]
pub(crate) fn block4_f32(
    rows: [&[[f32; F32_LANES]]; GEMV_ROWS],
    xc: &[[f32; F32_LANES]],
) -> [[f32; F32_LANES]; GEMV_ROWS] {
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

/// [`crate::kernels::portable::conv_block`] for 4 filters with 256-bit registers: the same multiplies and
/// adds per output, in the same order.
///
/// # Safety
/// AVX must be available, every filter at least `taps.len()` long, and `planes` must hold
/// every run the taps read from `p0`: `offset + p0 + CONV_BLOCK ≤ planes.len()` for each tap
/// offset (what [`crate::arch::PhaseGrid`] sizes the planes for; [`crate::nn::Conv2d`] checks
/// it before the call).
#[target_feature(enable = "avx")]
pub(crate) unsafe fn conv_block4_f32(
    w: [&[f32]; 4],
    b: [f32; 4],
    planes: &[f32],
    taps: &Taps<'_>,
    p0: usize,
) -> [[f32; CONV_BLOCK]; 4] {
    let mut acc: [[__m256; 2]; 4] = b.map(|b| [_mm256_set1_ps(b); 2]);
    let base = planes.as_ptr();
    let wp = w.map(<[f32]>::as_ptr);
    taps.for_each(|k, off| {
        // SAFETY: in bounds by this function's contract.
        let (x0, x1) = unsafe {
            let src = base.add(off + p0);
            (_mm256_loadu_ps(src), _mm256_loadu_ps(src.add(8)))
        };
        for (a, f) in acc.iter_mut().zip(wp) {
            // SAFETY: `k < taps.len()` ≤ the filter's length, by this function's contract.
            let wk = unsafe { _mm256_broadcast_ss(&*f.add(k)) };
            a[0] = _mm256_add_ps(a[0], _mm256_mul_ps(wk, x0));
            a[1] = _mm256_add_ps(a[1], _mm256_mul_ps(wk, x1));
        }
    });
    acc.map(bytemuck::cast)
}

#[cfg(test)]
#[allow(clippy::indexing_slicing)]
mod tests {
    use super::*;
    use crate::qnn::requantize;

    use crate::qnn::cases::{QUANT_PARAMS, quantisation_inputs, requant_cases, rng};

    #[test]
    fn vector_requantisation_equals_the_scalar_one() {
        if crate::kernels::skip_test(
            crate::kernels::Level::Avx2,
            concat!(module_path!(), "::vector_requantisation_equals_the_scalar_one"),
        ) {
            return;
        }
        for (acc, bias, multiplier, shift, zp) in requant_cases::<8>() {
            #[allow(unsafe_code)]
            // SAFETY: AVX2 detected above.
            let got: [i32; 8] = bytemuck::cast(unsafe {
                requantize8(bytemuck::cast(acc), bias, multiplier, shift, zp)
            });
            let want =
                acc.map(|a| i32::from(requantize(a.wrapping_add(bias), multiplier, shift, zp)));
            assert_eq!(got, want, "acc {acc:?} bias {bias} m {multiplier} s {shift} zp {zp}");
        }
    }

    #[test]
    fn vector_input_quantisation_equals_the_scalar_one() {
        if crate::kernels::skip_test(
            crate::kernels::Level::Avx2,
            concat!(module_path!(), "::vector_input_quantisation_equals_the_scalar_one"),
        ) {
            return;
        }
        let xs = quantisation_inputs();
        for (inv, zp) in QUANT_PARAMS {
            let mut got = [0i8; 203];
            #[allow(unsafe_code)]
            // SAFETY: AVX2 detected above.
            unsafe {
                quantize_slice(&xs, &mut got, inv, zp)
            };
            let want = xs.map(|x| crate::qnn::quantize_f32(x, inv, zp));
            assert_eq!(got, want, "inv {inv} zp {zp}");
        }
    }

    #[test]
    fn four_row_dot_equals_the_baseline() {
        if crate::kernels::skip_test(
            crate::kernels::Level::Avx2,
            concat!(module_path!(), "::four_row_dot_equals_the_baseline"),
        ) {
            return;
        }
        let mut next = rng(0x2468_1357);
        for n in [0usize, 1, 15, 16, 17, 40, 109, 128] {
            let rows: [[i8; 128]; 4] =
                core::array::from_fn(|_| core::array::from_fn(|_| next() as i8));
            let x: [i16; 128] = core::array::from_fn(|_| next() as i16);
            let r = rows.each_ref().map(|r| &r[..n]);
            #[allow(unsafe_code)]
            // SAFETY: AVX2 detected above.
            let got = unsafe { dot4_i8_i16(r, &x[..n]) };
            let want = r.map(|r| crate::qnn::dot::dot_i8_i16(r, &x[..n]));
            assert_eq!(got, want, "n = {n}");
        }
    }
}
