//! AVX-512 versions of the int8 kernels with the VNNI dot product `vpdpbusd` (four u8 × i8
//! products summed into each int32 lane) and the VBMI byte permutes (x86-64, chosen at run time
//! by [`crate::kernels::Kernels::vnni`]).
//!
//! `vpdpbusd` multiplies an *unsigned* byte by a signed one, so one operand is moved to u8 by
//! flipping its sign bit (`q ⊕ 0x80 = q + 128`) and the surplus `128·Σ` of the other operand
//! subtracted: for the dense layers the weights are flipped (the surplus `128·Σx` is one sum per
//! input vector), for the convolutions the activations (the surplus `128·Σ_k W_f[k]` is one sum
//! per filter). Integer arithmetic is exact, so these equal the portable kernels and the
//! reference element for element (`core/tests/quant.rs`, and the unit tests below).
//!
//! - [`row_blocks`]: the rows of an int8 matrix against one int8 input, 16 rows per kernel
//!   call, 64 products per instruction, one transposed reduction.
//! - [`conv2d`]: the convolution straight from the CHW input: every group of four consecutive
//!   taps (weight order) of 16 output pixels gathered by one `vpermt2b` from the two input
//!   rows it touches, then one `vpdpbusd` per filter with the group's weights broadcast; the
//!   outputs requantised in registers and stored in CHW. No im2col, phase planes or staging.
//! - [`table_apply`]: a 256-entry int8 table, 64 bytes per pair of `vpermt2b`.
//!
//! Every loop bound and branch depends on shapes only.
#![allow(unsafe_code)]

use core::arch::x86_64::{
    __m128i, __m512i, _mm_cvtsi32_si128, _mm_mask_storeu_epi8, _mm512_add_epi8, _mm512_add_epi32,
    _mm512_add_epi64, _mm512_cvtepi32_epi8, _mm512_dpbusd_epi32, _mm512_loadu_si512,
    _mm512_mask_blend_epi8, _mm512_mask_blend_epi32, _mm512_mask_storeu_epi8,
    _mm512_maskz_loadu_epi8, _mm512_max_epi64, _mm512_min_epi64, _mm512_movepi8_mask,
    _mm512_mul_epi32, _mm512_permutex2var_epi8, _mm512_reduce_add_epi32, _mm512_set1_epi8,
    _mm512_set1_epi32, _mm512_set1_epi64, _mm512_setzero_si512, _mm512_slli_epi64,
    _mm512_sra_epi64, _mm512_srli_epi64, _mm512_storeu_si512, _mm512_sub_epi32, _mm512_xor_si512,
};

/// The mask of the first `n` of 64 bytes.
#[inline(always)]
fn first(n: usize) -> u64 {
    if n >= 64 { u64::MAX } else { (1u64 << n) - 1 }
}

/// `s[off..off + 64]`, the bytes past `min(end, s.len())` read as 0.
#[target_feature(enable = "avx512f,avx512bw")]
#[inline]
fn load(s: &[i8], off: usize, end: usize) -> __m512i {
    let n = end.min(s.len()).saturating_sub(off);
    if n == 0 {
        return _mm512_setzero_si512();
    }
    // SAFETY: `off < s.len()`, and the mask lets the load touch only the `n ≤ len − off`
    // bytes from `off`.
    unsafe { _mm512_maskz_loadu_epi8(first(n), s.as_ptr().add(off).cast()) }
}

/// The 16 totals of 16 accumulators: lane `j` the sum of `a[j]`'s lanes.
#[target_feature(enable = "avx512f")]
#[inline]
fn totals16(a: [__m512i; 16]) -> __m512i {
    use core::arch::x86_64::{
        _mm512_shuffle_i32x4, _mm512_unpackhi_epi32, _mm512_unpackhi_epi64, _mm512_unpacklo_epi32,
        _mm512_unpacklo_epi64,
    };
    let z = _mm512_setzero_si512();
    // Per 128-bit lane L: [a₂ᵢ(0+2), a₂ᵢ₊₁(0+2), a₂ᵢ(1+3), a₂ᵢ₊₁(1+3)].
    let (pairs, _) = a.as_chunks::<2>();
    let l1: [__m512i; 8] = core::array::from_fn(|i| {
        pairs.get(i).map_or(z, |&[p, q]| {
            _mm512_add_epi32(_mm512_unpacklo_epi32(p, q), _mm512_unpackhi_epi32(p, q))
        })
    });
    // Per lane L, dword j: row 4i + j's sum over lane L.
    let (pairs, _) = l1.as_chunks::<2>();
    let [t0, t1, t2, t3]: [__m512i; 4] = core::array::from_fn(|i| {
        pairs.get(i).map_or(z, |&[p, q]| {
            _mm512_add_epi32(_mm512_unpacklo_epi64(p, q), _mm512_unpackhi_epi64(p, q))
        })
    });
    // Lanes (0, 2 | 0, 2) and (1, 3 | 1, 3) of two vectors, added: halves of the lane sums.
    let fold = |p: __m512i, q: __m512i| {
        _mm512_add_epi32(_mm512_shuffle_i32x4::<0x88>(p, q), _mm512_shuffle_i32x4::<0xdd>(p, q))
    };
    // Lane k of the result: l2[k]'s four lanes summed, rows 4k..4k + 4.
    fold(fold(t0, t1), fold(t2, t3))
}

/// `Σ_i W[j][i]·x[i]` for the rows `j` of the row-major block `w` (`r × cols`, `1 ≤ r ≤ 16`,
/// else `None`; lanes past `r` repeat row `r − 1`), `x` at least `cols` long; `surplus` is
/// `128·Σ_{i<cols} x[i]` ([`surplus`]).
#[target_feature(enable = "avx512f,avx512bw,avx512vnni")]
fn dot16_i8(w: &[i8], cols: usize, x: &[i8], surplus: i32) -> Option<[i32; 16]> {
    let r = w.len() / cols.max(1);
    if cols == 0 || r == 0 || r > 16 || w.len() != r * cols || x.len() < cols {
        return None;
    }
    // A whole block reads row j in lane j; a last, shorter one repeats its last row.
    let acc = if r == 16 { dots16::<true>(w, cols, x, r) } else { dots16::<false>(w, cols, x, r) };
    let t = _mm512_sub_epi32(totals16(acc), _mm512_set1_epi32(surplus));
    let mut out = [0i32; 16];
    // SAFETY: 64 bytes into a 64-byte array.
    unsafe { _mm512_storeu_si512(out.as_mut_ptr().cast(), t) };
    Some(out)
}

/// The 16 accumulators of [`dot16_i8`] (its checks done): lane j reads row `j` (`FULL`) or
/// `min(j, r − 1)`.
#[target_feature(enable = "avx512f,avx512bw,avx512vnni")]
#[inline]
fn dots16<const FULL: bool>(w: &[i8], cols: usize, x: &[i8], r: usize) -> [__m512i; 16] {
    let flip = _mm512_set1_epi8(-128);
    let mut acc = [_mm512_setzero_si512(); 16];
    for off in (0..cols).step_by(64) {
        let m = first(cols - off);
        // SAFETY: `off < cols ≤ x.len()` (checked by `dot16_i8`), and the mask reads the
        // `min(64, cols − off)` bytes from `off`; for row `j < r` the same bytes from
        // `j·cols + off`, inside `w` (`r·cols` long).
        let xv = unsafe { _mm512_maskz_loadu_epi8(m, x.as_ptr().add(off).cast()) };
        for (j, a) in acc.iter_mut().enumerate() {
            let j = if FULL { j } else { j.min(r - 1) };
            // SAFETY: as above.
            let wv = unsafe { _mm512_maskz_loadu_epi8(m, w.as_ptr().add(j * cols + off).cast()) };
            // Σ (w + 128)·x = Σ w·x + 128·Σ x; the masked zeros add 128·0.
            *a = _mm512_dpbusd_epi32(*a, _mm512_xor_si512(wv, flip), xv);
        }
    }
    acc
}

/// `W[r]·x` for the whole rows `r` of the row-major `w` (`cols` wide), in row order, by
/// blocks of 16 rows ([`dot16_i8`]): each item is a block's dots and how many of them are rows
/// (16, or fewer in the last block). Nothing if `x` is shorter than a row.
///
/// # Safety
/// The processor must have AVX-512 F, BW and VNNI ([`crate::kernels::Kernels::vnni`]).
pub(crate) unsafe fn row_blocks<'a>(
    w: &'a [i8],
    cols: usize,
    x: &'a [i8],
) -> impl Iterator<Item = ([i32; 16], usize)> + 'a {
    let rows = if cols == 0 || x.len() < cols { 0 } else { w.len() / cols };
    let (w, x) = (w.get(..rows * cols).unwrap_or_default(), x.get(..cols).unwrap_or_default());
    // SAFETY: the caller guarantees the features.
    let surplus = unsafe { surplus(x) };
    w.chunks(16 * cols.max(1)).map_while(move |block| {
        // SAFETY: as above.
        let dots = unsafe { dot16_i8(block, cols, x, surplus) }?;
        Some((dots, block.len() / cols.max(1)))
    })
}

/// `128·Σ x[i]`: what flipping one operand of `vpdpbusd` adds to every dot with `x`.
#[target_feature(enable = "avx512f,avx512bw,avx512vnni")]
fn surplus(x: &[i8]) -> i32 {
    sum_i8(x).wrapping_mul(128)
}

/// `Σ s[i]` of an int8 slice.
#[target_feature(enable = "avx512f,avx512bw,avx512vnni")]
fn sum_i8(s: &[i8]) -> i32 {
    let mut acc = _mm512_setzero_si512();
    for off in (0..s.len()).step_by(64) {
        acc = _mm512_dpbusd_epi32(acc, _mm512_set1_epi8(1), load(s, off, s.len()));
    }
    _mm512_reduce_add_epi32(acc)
}

/// [`crate::qnn::requantize`] of `acc + bias` for 16 accumulators of one channel, as bytes.
/// `zero_point` must be in `−128..=127` (then saturating to int32 first, as the scalar code
/// does, cannot change the int8 result).
#[target_feature(enable = "avx512f,avx512bw,avx512vl")]
#[inline]
pub(crate) fn requantize16(
    acc: __m512i,
    bias: i32,
    multiplier: i32,
    shift: i32,
    zero_point: i32,
) -> __m128i {
    let x = _mm512_add_epi32(acc, _mm512_set1_epi32(bias));
    let m = _mm512_set1_epi32(multiplier);
    // Products of the even and the odd lanes, 64-bit: |x·m| ≤ 2⁶².
    let even = _mm512_mul_epi32(x, m);
    let odd = _mm512_mul_epi32(_mm512_srli_epi64::<32>(x), m);
    let e = (31 - shift.clamp(-31, 30)).clamp(0, 62);
    let half = _mm512_set1_epi64((1i64 << e) >> 1);
    let count = _mm_cvtsi32_si128(e);
    let lo = _mm512_set1_epi64(-128 - i64::from(zero_point));
    let hi = _mm512_set1_epi64(127 - i64::from(zero_point));
    let round_clamp = |p: __m512i| -> __m512i {
        let r = _mm512_sra_epi64(_mm512_add_epi64(p, half), count);
        _mm512_min_epi64(_mm512_max_epi64(r, lo), hi)
    };
    let (even, odd) = (round_clamp(even), round_clamp(odd));
    let both = _mm512_mask_blend_epi32(0xaaaa, even, _mm512_slli_epi64::<32>(odd));
    _mm512_cvtepi32_epi8(_mm512_add_epi32(both, _mm512_set1_epi32(zero_point)))
}

/// Most groups of four taps per filter [`conv2d`] takes (`in·kh·kw ≤ 1024`).
const MAX_GROUPS: usize = 256;

/// The geometry of a convolution [`conv2d`] runs: CHW input `(c, h, w)`, `co` filters of
/// `kh × kw`, stride `s`, no padding, output `(ho, wo)`.
#[derive(Clone, Copy, Debug)]
pub(crate) struct ConvGeom {
    pub c: usize,
    pub h: usize,
    pub w: usize,
    pub co: usize,
    pub kh: usize,
    pub kw: usize,
    pub s: usize,
    pub ho: usize,
    pub wo: usize,
}

impl ConvGeom {
    /// Whether [`conv2d`] handles it: every group of four taps within two kernel rows
    /// (`kw ≥ 2`), 16 pixels' taps of a row within 64 bytes (`15·s + kw ≤ 64`), whole tiles of
    /// four filters, at most [`MAX_GROUPS`] groups, and the output inside the input.
    pub fn fits(&self) -> bool {
        self.kw >= 2
            && (1..=4).contains(&self.s)
            && 15 * self.s + self.kw <= 64
            && self.co.is_multiple_of(4)
            && self.taps() <= 4 * MAX_GROUPS
            && self.ho > 0
            && self.wo > 0
            && (self.ho - 1) * self.s + self.kh <= self.h
            && (self.wo - 1) * self.s + self.kw <= self.w
    }
    fn taps(&self) -> usize {
        self.c * self.kh * self.kw
    }
}

/// The requantisation of one convolution: per filter bias (input zero point folded in), Q31
/// multiplier and shift; the output zero point.
#[derive(Clone, Copy, Debug)]
pub(crate) struct ConvRequant<'a> {
    pub bias: &'a [i32],
    pub multiplier: &'a [i32],
    pub shift: &'a [i32],
    pub zero_point: i32,
}

/// `y = requant(b' + conv(x))`, CHW in and out, for a geometry that [`ConvGeom::fits`]
/// (`false`, nothing written, otherwise or on a length mismatch).
#[target_feature(enable = "avx512f,avx512bw,avx512vl,avx512vbmi,avx512vnni")]
pub(crate) fn conv2d(
    x: &[i8],
    y: &mut [i8],
    weight: &[i8],
    rq: ConvRequant<'_>,
    g: &ConvGeom,
) -> bool {
    let k = g.taps();
    let co = g.co;
    if !g.fits()
        || x.len() != g.c * g.h * g.w
        || y.len() != co * g.ho * g.wo
        || weight.len() != co * k
        || rq.bias.len() != co
        || rq.multiplier.len() != co
        || rq.shift.len() != co
        || !(-128..=127).contains(&rq.zero_point)
    {
        return false;
    }
    // Lane 4p + j reads byte `p·s` of its rows' window (plus the tap's column, added per group).
    let pixel: [u8; 64] = core::array::from_fn(|l| ((l / 4) * g.s) as u8);
    // SAFETY: 64 bytes read from a 64-byte array.
    let pixel = unsafe { _mm512_loadu_si512(pixel.as_ptr().cast()) };
    let mut f0 = 0;
    while f0 < co {
        let left = co - f0;
        if left >= 16 {
            tile::<16>(x, y, weight, rq, g, pixel, f0);
            f0 += 16;
        } else if left >= 8 {
            tile::<8>(x, y, weight, rq, g, pixel, f0);
            f0 += 8;
        } else {
            tile::<4>(x, y, weight, rq, g, pixel, f0);
            f0 += 4;
        }
    }
    true
}

/// Filters `f0..f0 + T` of [`conv2d`].
#[target_feature(enable = "avx512f,avx512bw,avx512vl,avx512vbmi,avx512vnni")]
fn tile<const T: usize>(
    x: &[i8],
    y: &mut [i8],
    weight: &[i8],
    rq: ConvRequant<'_>,
    g: &ConvGeom,
    pixel: __m512i,
    f0: usize,
) {
    let k = g.taps();
    let groups = k.div_ceil(4);
    // The tile's weights by group of four taps, one int32 per filter (zeros past the last
    // tap), and the surplus 128·Σ_k W_f[k] of the flipped inputs.
    let mut words = [[0i32; T]; MAX_GROUPS];
    let mut bias = [0i32; T];
    for (f, b) in bias.iter_mut().enumerate() {
        let w = weight.get((f0 + f) * k..(f0 + f + 1) * k).unwrap_or_default();
        let (quads, rest) = w.as_chunks::<4>();
        for (word, quad) in words.iter_mut().zip(quads) {
            if let Some(d) = word.get_mut(f) {
                *d = i32::from_le_bytes(quad.map(|v| v as u8));
            }
        }
        if let Some(d) = words.get_mut(quads.len()).and_then(|w| w.get_mut(f)) {
            let last: [u8; 4] = core::array::from_fn(|j| rest.get(j).map_or(0, |&v| v as u8));
            *d = if rest.is_empty() { 0 } else { i32::from_le_bytes(last) };
        }
        *b = rq.bias.get(f0 + f).copied().unwrap_or(0).wrapping_sub(surplus(w));
    }
    let words = words.get(..groups).unwrap_or_default();
    let flip = _mm512_set1_epi8(-128);
    let plane = g.h * g.w;
    for oy in 0..g.ho {
        for ox0 in (0..g.wo).step_by(16) {
            let mut acc = [_mm512_setzero_si512(); T];
            // Group q covers taps 4q..4q + 4: they start at column `col` of kernel row
            // (ic, ky) and end in it or in the next one. Tracked incrementally (no division).
            let base = oy * g.s * g.w + ox0 * g.s;
            let at = |(ic, ky): (usize, usize)| ic * plane + ky * g.w + base;
            let next = |(ic, ky): (usize, usize)| {
                if ky + 1 == g.kh { (ic + 1, 0) } else { (ic, ky + 1) }
            };
            let (mut row, mut col) = ((0usize, 0usize), 0usize);
            for wq in words {
                let (a, b) = (at(row), at(next(row)));
                let (wa, wb) = (load(x, a, x.len()), load(x, b, x.len()));
                // Tap j of the group: column col + j of row r (bytes 0..64), or past the row's
                // end, column col + j − kw of row r + 1 (bytes 64..128).
                let cols: [u8; 4] = core::array::from_fn(|j| {
                    let t = col + j;
                    if t < g.kw { t as u8 } else { (64 + t - g.kw) as u8 }
                });
                let idx = _mm512_add_epi8(pixel, _mm512_set1_epi32(i32::from_le_bytes(cols)));
                let u = _mm512_xor_si512(_mm512_permutex2var_epi8(wa, idx, wb), flip);
                for (acc, &w) in acc.iter_mut().zip(wq) {
                    *acc = _mm512_dpbusd_epi32(*acc, u, _mm512_set1_epi32(w));
                }
                col += 4;
                while col >= g.kw {
                    col -= g.kw;
                    row = next(row);
                }
            }
            let n = (g.wo - ox0).min(16);
            for (f, (a, b)) in acc.into_iter().zip(bias).enumerate() {
                let c = f0 + f;
                let (m, s) = (
                    rq.multiplier.get(c).copied().unwrap_or(0),
                    rq.shift.get(c).copied().unwrap_or(0),
                );
                let v = requantize16(a, b, m, s, rq.zero_point);
                let at = (c * g.ho + oy) * g.wo + ox0;
                if let Some(dst) = y.get_mut(at..at + n) {
                    // SAFETY: the mask stores only the `n = dst.len()` bytes of `dst`.
                    unsafe { _mm_mask_storeu_epi8(dst.as_mut_ptr().cast(), first(n) as u16, v) };
                }
            }
        }
    }
}

/// `x ← table[x + 128]` for every byte (the ELU tables).
#[target_feature(enable = "avx512f,avx512bw,avx512vbmi")]
pub(crate) fn table_apply(table: &[i8; 256], xs: &mut [i8]) {
    let part = |o: usize| load(table, o, 256);
    let (t0, t1, t2, t3) = (part(0), part(64), part(128), part(192));
    let flip = _mm512_set1_epi8(-128);
    for chunk in xs.chunks_mut(64) {
        let v = load(chunk, 0, 64);
        let u = _mm512_xor_si512(v, flip); // the index x + 128
        let lo = _mm512_permutex2var_epi8(t0, u, t1);
        let hi = _mm512_permutex2var_epi8(t2, u, t3);
        let r = _mm512_mask_blend_epi8(_mm512_movepi8_mask(u), lo, hi);
        // SAFETY: the mask stores only the `chunk.len()` bytes of `chunk`.
        unsafe { _mm512_mask_storeu_epi8(chunk.as_mut_ptr().cast(), first(chunk.len()), r) };
    }
}

/// [`crate::qnn::quantize_slice`]: [`crate::qnn::quantize_f32`]'s steps on 16 lanes (NaN → 0, clamp to
/// ±1024, `+ 0.5`, truncate and correct to the floor, add the zero point, saturate), the tail
/// masked.
#[target_feature(enable = "avx512f,avx512bw,avx512vl")]
pub(crate) fn quantize_slice(xs: &[f32], out: &mut [i8], inv_scale: f32, zero_point: i32) {
    use core::arch::x86_64::{
        _CMP_GT_OQ, _CMP_ORD_Q, _mm512_add_ps, _mm512_cmp_ps_mask, _mm512_cvtepi32_ps,
        _mm512_cvttps_epi32, _mm512_mask_sub_epi32, _mm512_maskz_loadu_ps, _mm512_maskz_mov_ps,
        _mm512_max_epi32, _mm512_max_ps, _mm512_min_epi32, _mm512_min_ps, _mm512_mul_ps,
        _mm512_set1_ps,
    };
    let n = xs.len().min(out.len());
    let (inv, lo, hi, half) = (
        _mm512_set1_ps(inv_scale),
        _mm512_set1_ps(-1024.0),
        _mm512_set1_ps(1024.0),
        _mm512_set1_ps(0.5),
    );
    let (zp, qlo, qhi, one) = (
        _mm512_set1_epi32(zero_point),
        _mm512_set1_epi32(-128),
        _mm512_set1_epi32(127),
        _mm512_set1_epi32(1),
    );
    for off in (0..n).step_by(16) {
        let m = first(n - off) as u16;
        // SAFETY: `off < n ≤ xs.len()`; the mask reads only the `min(16, n − off)` elements
        // from `off`.
        let x = unsafe { _mm512_maskz_loadu_ps(m, xs.as_ptr().add(off)) };
        let v = _mm512_mul_ps(x, inv);
        let v = _mm512_maskz_mov_ps(_mm512_cmp_ps_mask::<_CMP_ORD_Q>(v, v), v); // NaN → +0
        let t = _mm512_add_ps(_mm512_min_ps(_mm512_max_ps(v, lo), hi), half);
        let i = _mm512_cvttps_epi32(t);
        // Minus one where the truncation went up.
        let up = _mm512_cmp_ps_mask::<_CMP_GT_OQ>(_mm512_cvtepi32_ps(i), t);
        let q = _mm512_add_epi32(_mm512_mask_sub_epi32(i, up, i, one), zp);
        let q = _mm512_cvtepi32_epi8(_mm512_min_epi32(_mm512_max_epi32(q, qlo), qhi));
        if let Some(dst) = out.get_mut(off..n) {
            // SAFETY: the mask stores only the `min(16, n − off) ≤ dst.len()` bytes.
            unsafe { _mm_mask_storeu_epi8(dst.as_mut_ptr().cast(), m, q) };
        }
    }
}

#[cfg(test)]
#[allow(clippy::indexing_slicing, clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::qnn::requantize;
    extern crate std;
    use std::{vec, vec::Vec};

    use crate::qnn::cases::{QUANT_PARAMS, quantisation_inputs, requant_cases, rng};

    #[test]
    fn vector_requantisation_equals_the_scalar_one() {
        if crate::kernels::skip_test(
            crate::kernels::Level::Avx512Vnni,
            concat!(module_path!(), "::vector_requantisation_equals_the_scalar_one"),
        ) {
            return;
        }
        for (acc, bias, multiplier, shift, zp) in requant_cases::<16>() {
            // SAFETY: AVX-512 detected above.
            let got: [i8; 16] = bytemuck::cast(unsafe {
                requantize16(_mm512_loadu_si512(acc.as_ptr().cast()), bias, multiplier, shift, zp)
            });
            let want = acc.map(|a| requantize(a.wrapping_add(bias), multiplier, shift, zp));
            assert_eq!(got, want, "acc {acc:?} bias {bias} m {multiplier} s {shift} zp {zp}");
        }
    }

    /// The convolution kernel itself (no fallback) on the shipped student's three layers and
    /// on odd shapes: tails of 16 pixels, a last tap group past the filter, 16 + 8 + 4 tiles.
    #[test]
    fn convolution_equals_the_reference() {
        if crate::kernels::skip_test(
            crate::kernels::Level::Avx512Vnni,
            concat!(module_path!(), "::convolution_equals_the_reference"),
        ) {
            return;
        }
        let mut next = rng(0x5eed_0001);
        // (c, h, w, co, kh, kw, s)
        let shapes = [
            (1, 58, 87, 8, 5, 5, 3),
            (8, 18, 28, 16, 3, 3, 2),
            (16, 8, 13, 16, 3, 3, 2),
            (3, 9, 40, 28, 2, 2, 1),
            (2, 7, 33, 4, 4, 7, 3),
            (5, 6, 70, 12, 3, 3, 1),
        ];
        for (c, h, w, co, kh, kw, s) in shapes {
            let spec = crate::arch::ConvSpec {
                out_channels: co,
                kernel_h: kh,
                kernel_w: kw,
                stride: s,
                padding: 0,
            };
            let (ho, wo) = spec.out_dims(h, w);
            let g = ConvGeom { c, h, w, co, kh, kw, s, ho, wo };
            let k = c * kh * kw;
            let x: Vec<i8> = (0..c * h * w).map(|_| next() as i8).collect();
            let wt: Vec<i8> = (0..co * k).map(|_| next() as i8).collect();
            let bias: Vec<i32> = (0..co).map(|_| (next() as i32) >> 12).collect();
            let mult: Vec<i32> = (0..co).map(|_| (next() >> 1) as i32 | 1 << 30).collect();
            let shift: Vec<i32> = (0..co).map(|_| -((next() % 12) as i32)).collect();
            let zp = (next() % 256) as i32 - 128;
            let in_zp = (next() % 256) as i32 - 128;
            let rq = ConvRequant { bias: &bias, multiplier: &mult, shift: &shift, zero_point: zp };
            let mut got = vec![0i8; co * ho * wo];
            // SAFETY: AVX-512 VNNI and VBMI detected above.
            assert!(unsafe { conv2d(&x, &mut got, &wt, rq, &g) }, "{g:?} fits");
            let mut want = vec![0i8; co * ho * wo];
            crate::qnn::reference::conv2d(
                &wt,
                &bias,
                &mult,
                &shift,
                spec,
                (c, h, w),
                &x,
                in_zp as i8,
                zp,
                &mut want,
            );
            assert_eq!(got, want, "{g:?}");
        }
    }

    #[test]
    fn vector_input_quantisation_equals_the_scalar_one() {
        if crate::kernels::skip_test(
            crate::kernels::Level::Avx512Vnni,
            concat!(module_path!(), "::vector_input_quantisation_equals_the_scalar_one"),
        ) {
            return;
        }
        let xs = quantisation_inputs();
        for (inv, zp) in QUANT_PARAMS {
            for n in [0, 1, 16, 17, 203] {
                let mut got = [0i8; 203];
                // SAFETY: AVX-512 detected above.
                unsafe { quantize_slice(&xs[..n], &mut got[..n], inv, zp) };
                let want = xs.map(|x| crate::qnn::quantize_f32(x, inv, zp));
                assert_eq!(got[..n], want[..n], "inv {inv} zp {zp} n {n}");
                assert!(got[n..].iter().all(|&v| v == 0), "nothing past n written");
            }
        }
    }

    /// Whole blocks of 16 rows, a last partial block, and an input longer than the rows.
    #[test]
    fn row_blocks_equal_the_scalar_dots() {
        if crate::kernels::skip_test(
            crate::kernels::Level::Avx512Vnni,
            concat!(module_path!(), "::row_blocks_equal_the_scalar_dots"),
        ) {
            return;
        }
        let mut next = rng(0x7777_1234);
        for cols in [1usize, 15, 63, 64, 65, 109, 128, 288] {
            for rows in [1usize, 3, 15, 16, 17, 36, 64] {
                let w: Vec<i8> = (0..rows * cols).map(|_| next() as i8).collect();
                let mut x: Vec<i8> = (0..cols + 3).map(|_| next() as i8).collect();
                x[0] = -128;
                // SAFETY: AVX-512 VNNI detected above.
                let got: Vec<i32> = unsafe { row_blocks(&w, cols, &x) }
                    .flat_map(|(d, n)| d.into_iter().take(n))
                    .collect();
                let want: Vec<i32> = w
                    .chunks_exact(cols)
                    .map(|r| r.iter().zip(&x).map(|(&a, &b)| i32::from(a) * i32::from(b)).sum())
                    .collect();
                assert_eq!(got, want, "rows = {rows}, cols = {cols}");
            }
        }
        // An input shorter than the rows gives nothing.
        // SAFETY: as above.
        assert_eq!(unsafe { row_blocks(&[1i8; 8], 4, &[1i8; 3]) }.count(), 0);
    }

    #[test]
    fn table_lookup_equals_the_scalar_one() {
        if crate::kernels::skip_test(
            crate::kernels::Level::Avx512Vnni,
            concat!(module_path!(), "::table_lookup_equals_the_scalar_one"),
        ) {
            return;
        }
        let mut next = rng(0x0bad_cafe);
        let table: [i8; 256] = core::array::from_fn(|_| next() as i8);
        for n in [0usize, 1, 63, 64, 65, 300] {
            let xs: Vec<i8> =
                (0..n).map(|i| if i < 256 { (i as u8) as i8 } else { next() as i8 }).collect();
            let mut got = xs.clone();
            // SAFETY: AVX-512 VBMI detected above.
            unsafe { table_apply(&table, &mut got) };
            let want: Vec<i8> = xs.iter().map(|&x| table[usize::from((x as u8) ^ 0x80)]).collect();
            assert_eq!(got, want, "n = {n}");
        }
    }
}
