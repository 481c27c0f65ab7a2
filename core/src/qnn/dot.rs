//! The integer inner products of the int8 layers: int16 and int8 × int16 dots over whole
//! [`LANES`], and the row loops of the dense and recurrent layers, each picking the widest
//! kernel family of the [`Kernels`] it is given.

use crate::kernels::Kernels;
#[cfg(not(all(target_arch = "x86_64", target_feature = "sse2")))]
use crate::kernels::portable::dot_pairs;
#[cfg(all(target_arch = "x86_64", target_feature = "sse2"))]
use crate::kernels::x86::sse;

/// Lanes of the widened kernels (every product is exact and integer addition associative, so
/// they may sum in any order and still equal the reference): 8 int16 products per step (one `pmaddwd` on x86-64, four
/// `SMLAD` on a Cortex-M4).
pub const LANES: usize = 8;

/// `n` rounded up to a multiple of [`LANES`]: the stride of widened, zero-padded rows.
pub const fn padded(n: usize) -> usize {
    n.div_ceil(LANES) * LANES
}

/// `Σ aᵢ·bᵢ` of two int16 vectors whose length is a multiple of [`LANES`] (zero-padded), in
/// int32 (`pmaddwd` on x86-64, the portable loop elsewhere: equal by integer associativity).
#[inline(always)]
pub fn dot_i16(a: &[i16], b: &[i16]) -> i32 {
    let (ac, _) = a.as_chunks::<LANES>();
    let (bc, _) = b.as_chunks::<LANES>();
    #[cfg(all(target_arch = "x86_64", target_feature = "sse2"))]
    {
        #[allow(unsafe_code)]
        // SAFETY: `sse::dot_i16` only requires SSE2, which this cfg guarantees at compile time.
        unsafe {
            sse::dot_i16(ac, bc)
        }
    }
    #[cfg(not(all(target_arch = "x86_64", target_feature = "sse2")))]
    {
        dot_pairs(ac, bc)
    }
}

/// [`dot_i16`] of one vector `f` with four others at once (`f` is loaded once for all four).
#[inline(always)]
pub fn dot4_i16(f: &[i16], cols: [&[i16]; 4]) -> [i32; 4] {
    let (fc, _) = f.as_chunks::<LANES>();
    let [c0, c1, c2, c3] = cols.map(|c| c.as_chunks::<LANES>().0);
    #[cfg(all(target_arch = "x86_64", target_feature = "sse2"))]
    {
        #[allow(unsafe_code)]
        // SAFETY: `sse::dot4_i16` only requires SSE2, which this cfg guarantees at compile time.
        unsafe {
            sse::dot4_i16(fc, [c0, c1, c2, c3])
        }
    }
    #[cfg(not(all(target_arch = "x86_64", target_feature = "sse2")))]
    {
        [c0, c1, c2, c3].map(|c| dot_pairs(fc, c))
    }
}

/// `Σ wᵢ·xᵢ` of an int8 row and an int16 vector (the widened input): whole chunks of
/// [`LANES`] (sign-extended in registers and `pmaddwd` on x86-64), then the tail.
#[inline(always)]
pub fn dot_i8_i16(w: &[i8], x: &[i16]) -> i32 {
    let (wc, wt) = w.as_chunks::<LANES>();
    let (xc, xt) = x.as_chunks::<LANES>();
    #[cfg(all(target_arch = "x86_64", target_feature = "sse2"))]
    #[allow(unsafe_code)]
    // SAFETY: `sse::dot_i8_i16` only requires SSE2, which this cfg guarantees at compile time.
    let body = unsafe { sse::dot_i8_i16(wc, xc) };
    #[cfg(not(all(target_arch = "x86_64", target_feature = "sse2")))]
    let body = dot_pairs(wc, xc);
    let tail =
        wt.iter().zip(xt).fold(0i32, |t, (&a, &b)| t.wrapping_add(i32::from(a) * i32::from(b)));
    body.wrapping_add(tail)
}

/// `f(out, Σ_i W[r, i]·x[i])` for each row `r` of the row-major `W` (`cols` wide) and the
/// matching item of `outs`: sixteen rows at a time with AVX-512 VNNI, four with AVX2 (where
/// `kernels` allows them), else one at a time. `xw` is int16 scratch of `x.len()` for the
/// kernels that read the input widened.
#[inline(always)]
pub(crate) fn row_dots<O>(
    kernels: Kernels,
    w: &[i8],
    cols: usize,
    x: &[i8],
    xw: &mut [i16],
    outs: impl Iterator<Item = O>,
    mut f: impl FnMut(O, i32),
) {
    #[cfg(not(target_arch = "x86_64"))]
    let _ = kernels;
    let rows = w.chunks_exact(cols.max(1));
    // (An input shorter than the rows, which the layers' checks rule out, takes the portable
    // path's partial dots.)
    #[cfg(target_arch = "x86_64")]
    if kernels.vnni() && x.len() >= cols {
        #[allow(unsafe_code)]
        // SAFETY: `kernels` allows AVX-512 VNNI only where the processor has it.
        let blocks = unsafe { crate::kernels::x86::avx512::row_blocks(w, cols, x) };
        let mut outs = outs;
        for (dots, n) in blocks {
            for d in dots.into_iter().take(n) {
                let Some(o) = outs.next() else { return };
                f(o, d);
            }
        }
        return;
    }
    widen(x, xw);
    let x: &[i16] = xw.get(..x.len()).unwrap_or_default();
    #[cfg(target_arch = "x86_64")]
    if kernels.avx2() {
        let mut outs = outs;
        let mut a = rows.clone();
        let mut done = 0;
        while let (Some(r0), Some(r1), Some(r2), Some(r3)) =
            (a.next(), a.next(), a.next(), a.next())
        {
            #[allow(unsafe_code)]
            // SAFETY: `kernels` allows AVX2 only where the processor has it.
            let d = unsafe { crate::kernels::x86::avx2::dot4_i8_i16([r0, r1, r2, r3], x) };
            for d in d {
                let Some(o) = outs.next() else { return };
                f(o, d);
            }
            done += 4;
        }
        // The last rows (fewer than four), which the loop's `next`s consumed, one at a time.
        for (o, row) in outs.zip(rows.skip(done)) {
            f(o, dot_i8_i16(row, x));
        }
        return;
    }
    for (o, row) in outs.zip(rows) {
        f(o, dot_i8_i16(row, x));
    }
}

/// [`row_dots`] of two matrices with the same number of rows at once:
/// `f(out, W₁[r]·x₁, W₂[r]·x₂)`; `xw` is int16 scratch of `x₁.len() + x₂.len()`.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub(crate) fn row_dots2<O>(
    kernels: Kernels,
    (w1, c1): (&[i8], usize),
    x1: &[i8],
    (w2, c2): (&[i8], usize),
    x2: &[i8],
    xw: &mut [i16],
    outs: impl Iterator<Item = O>,
    mut f: impl FnMut(O, i32, i32),
) {
    #[cfg(not(target_arch = "x86_64"))]
    let _ = kernels;
    let (rows1, rows2) = (w1.chunks_exact(c1.max(1)), w2.chunks_exact(c2.max(1)));
    #[cfg(target_arch = "x86_64")]
    if kernels.vnni() && x1.len() >= c1 && x2.len() >= c2 {
        use crate::kernels::x86::avx512::row_blocks;
        #[allow(unsafe_code)]
        // SAFETY: `kernels` allows AVX-512 VNNI only where the processor has it.
        let (b1, b2) = unsafe { (row_blocks(w1, c1, x1), row_blocks(w2, c2, x2)) };
        let mut outs = outs;
        // The rows both matrices have, as the portable zip takes them.
        for ((d1, n1), (d2, n2)) in b1.zip(b2) {
            for (d1, d2) in d1.into_iter().zip(d2).take(n1.min(n2)) {
                let Some(o) = outs.next() else { return };
                f(o, d1, d2);
            }
        }
        return;
    }
    let (xw1, xw2) = xw.split_at_mut_checked(x1.len()).unwrap_or_default();
    widen(x1, xw1);
    widen(x2, xw2);
    let x1: &[i16] = xw1;
    let x2: &[i16] = xw2.get(..x2.len()).unwrap_or_default();
    #[cfg(target_arch = "x86_64")]
    if kernels.avx2() {
        let mut outs = outs;
        let (mut a, mut b) = (rows1.clone(), rows2.clone());
        let mut done = 0;
        while let (Some(a0), Some(a1), Some(a2), Some(a3), Some(b0), Some(b1), Some(b2), Some(b3)) =
            (a.next(), a.next(), a.next(), a.next(), b.next(), b.next(), b.next(), b.next())
        {
            #[allow(unsafe_code)]
            // SAFETY: `kernels` allows AVX2 only where the processor has it.
            let (d1, d2) = unsafe {
                (
                    crate::kernels::x86::avx2::dot4_i8_i16([a0, a1, a2, a3], x1),
                    crate::kernels::x86::avx2::dot4_i8_i16([b0, b1, b2, b3], x2),
                )
            };
            for (d1, d2) in d1.into_iter().zip(d2) {
                let Some(o) = outs.next() else { return };
                f(o, d1, d2);
            }
            done += 4;
        }
        // The last rows (fewer than four), which the loop's `next`s consumed, one at a time.
        for ((o, r1), r2) in outs.zip(rows1.skip(done)).zip(rows2.skip(done)) {
            f(o, dot_i8_i16(r1, x1), dot_i8_i16(r2, x2));
        }
        return;
    }
    for ((o, r1), r2) in outs.zip(rows1).zip(rows2) {
        f(o, dot_i8_i16(r1, x1), dot_i8_i16(r2, x2));
    }
}

/// `dst[i] = src[i]` widened to int16 (then zeros to the end of `dst`).
#[inline(always)]
pub fn widen(src: &[i8], dst: &mut [i16]) {
    let mut d = dst.iter_mut();
    for (o, &v) in d.by_ref().zip(src) {
        *o = i16::from(v);
    }
    d.for_each(|o| *o = 0);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kernels::portable::dot_pairs;
    extern crate std;
    use std::vec::Vec;

    /// On x86-64 the SSE2 kernels and the portable ones (what a Cortex-M runs) agree.
    #[test]
    fn portable_and_simd_dots_agree() {
        let mut seed = 0x9e37_79b9u32;
        let mut next = || {
            seed ^= seed << 13;
            seed ^= seed >> 17;
            seed ^= seed << 5;
            seed
        };
        for n in [0usize, 1, 3, 8, 17, 40] {
            let a: Vec<[i16; LANES]> =
                (0..n).map(|_| core::array::from_fn(|_| next() as i16)).collect();
            let b: Vec<[i16; LANES]> =
                (0..n).map(|_| core::array::from_fn(|_| next() as i16)).collect();
            let w: Vec<[i8; LANES]> =
                (0..n).map(|_| core::array::from_fn(|_| next() as i8)).collect();
            let flat = |v: &[[i16; LANES]]| v.iter().flatten().copied().collect::<Vec<_>>();
            let wf: Vec<i8> = w.iter().flatten().copied().collect();
            assert_eq!(dot_i16(&flat(&a), &flat(&b)), dot_pairs(&a, &b), "n = {n}");
            assert_eq!(dot_i8_i16(&wf, &flat(&b)), dot_pairs(&w, &b), "n = {n}");
            let c = [flat(&a), flat(&b), flat(&a), flat(&b)];
            let four = dot4_i16(&flat(&b), [&c[0], &c[1], &c[2], &c[3]]);
            assert_eq!(four, c.each_ref().map(|c| dot_pairs(&b, c.as_chunks().0)));
        }
    }
}
