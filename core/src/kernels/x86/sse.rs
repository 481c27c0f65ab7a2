//! The SSE2 kernels: the x86-64 baseline, compiled in unconditionally (every x86-64 processor
//! has SSE2), so they need no run-time check. Each performs the same operations as its
//! portable counterpart in [`super::super::portable`], so the same bits.
#![allow(unsafe_code)]

use crate::nn::{F32_LANES, GEMV_ROWS as ROWS};
use crate::qnn::dot::LANES as I16_LANES;
use core::arch::x86_64::{
    __m128, __m128i, _mm_add_epi32, _mm_add_ps, _mm_cvtsd_f64, _mm_cvtsi64_si128, _mm_madd_epi16,
    _mm_max_sd, _mm_min_sd, _mm_mul_ps, _mm_set_sd, _mm_setzero_ps, _mm_setzero_si128,
    _mm_srai_epi16, _mm_unpackhi_epi32, _mm_unpackhi_epi64, _mm_unpacklo_epi8, _mm_unpacklo_epi32,
    _mm_unpacklo_epi64,
};

/// `clamp(x, lo, hi)` with `maxsd`/`minsd` on the value as f64 (see
/// [`crate::qnn::clamp_i64`]: exact for bounds within ±2⁵³, and no branch).
#[target_feature(enable = "sse2")]
#[inline]
pub(crate) fn clamp_i64(x: i64, lo: i64, hi: i64) -> i64 {
    let v =
        _mm_min_sd(_mm_max_sd(_mm_set_sd(x as f64), _mm_set_sd(lo as f64)), _mm_set_sd(hi as f64));
    _mm_cvtsd_f64(v) as i64
}

/// The sum of the four int32 lanes.
fn total(acc: __m128i) -> i32 {
    let l: [i32; 4] = bytemuck::cast(acc);
    l.iter().fold(0i32, |t, &v| t.wrapping_add(v))
}

/// [`crate::qnn::dot::dot_i16`]: one `pmaddwd` per 8 products.
#[target_feature(enable = "sse2")]
pub(crate) fn dot_i16(a: &[[i16; I16_LANES]], b: &[[i16; I16_LANES]]) -> i32 {
    let mut acc = _mm_setzero_si128();
    for (x, y) in a.iter().zip(b) {
        let (x, y): (__m128i, __m128i) = (bytemuck::cast(*x), bytemuck::cast(*y));
        acc = _mm_add_epi32(acc, _mm_madd_epi16(x, y));
    }
    total(acc)
}

/// [`crate::qnn::dot::dot4_i16`]: one vector against four, the first loaded once.
#[target_feature(enable = "sse2")]
pub(crate) fn dot4_i16(f: &[[i16; I16_LANES]], cols: [&[[i16; I16_LANES]]; 4]) -> [i32; 4] {
    let z = _mm_setzero_si128();
    let (mut a0, mut a1, mut a2, mut a3) = (z, z, z, z);
    let [c0, c1, c2, c3] = cols;
    for ((((w, x0), x1), x2), x3) in f.iter().zip(c0).zip(c1).zip(c2).zip(c3) {
        let w: __m128i = bytemuck::cast(*w);
        a0 = _mm_add_epi32(a0, _mm_madd_epi16(w, bytemuck::cast(*x0)));
        a1 = _mm_add_epi32(a1, _mm_madd_epi16(w, bytemuck::cast(*x1)));
        a2 = _mm_add_epi32(a2, _mm_madd_epi16(w, bytemuck::cast(*x2)));
        a3 = _mm_add_epi32(a3, _mm_madd_epi16(w, bytemuck::cast(*x3)));
    }
    // Transpose-and-add: lane j of the result is the total of a_j.
    let t0 = _mm_add_epi32(_mm_unpacklo_epi32(a0, a1), _mm_unpackhi_epi32(a0, a1));
    let t1 = _mm_add_epi32(_mm_unpacklo_epi32(a2, a3), _mm_unpackhi_epi32(a2, a3));
    let s = _mm_add_epi32(_mm_unpacklo_epi64(t0, t1), _mm_unpackhi_epi64(t0, t1));
    bytemuck::cast(s)
}

/// [`crate::qnn::dot::dot_i8_i16`]: the int8 row sign-extended in registers.
#[target_feature(enable = "sse2")]
pub(crate) fn dot_i8_i16(w: &[[i8; I16_LANES]], x: &[[i16; I16_LANES]]) -> i32 {
    let mut acc = _mm_setzero_si128();
    for (a, b) in w.iter().zip(x) {
        let bytes = _mm_cvtsi64_si128(i64::from_le_bytes(bytemuck::cast(*a)));
        // Each byte into the high half of a 16-bit lane, then an arithmetic shift: sign
        // extension of 8 int8s.
        let wide = _mm_srai_epi16::<8>(_mm_unpacklo_epi8(bytes, bytes));
        let xv: __m128i = bytemuck::cast(*b);
        acc = _mm_add_epi32(acc, _mm_madd_epi16(wide, xv));
    }
    total(acc)
}

/// The f32 matrix–vector block of four rows ([`crate::nn::gemv_acc`]) in two 128-bit halves
/// per row: the portable lane-wise multiplies and adds.
#[target_feature(enable = "sse")]
pub(crate) fn block4(
    rows: [&[[f32; F32_LANES]]; ROWS],
    xc: &[[f32; F32_LANES]],
) -> [[f32; F32_LANES]; ROWS] {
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
