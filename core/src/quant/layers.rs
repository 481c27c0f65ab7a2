//! Quantised layers over borrowed int8 weights: dense, 2-D convolution, LSTM cell, and the
//! table activation. Shapes are checked at construction; every loop bound comes from them.

use super::{clamp_i32, clamp_i64, lut, multiply_wide, requantize, rounding_divide_by_pot};
#[cfg(target_arch = "x86_64")]
use crate::arch::CONV_BLOCK;
use crate::arch::{Chw, ConvSpec};
use crate::nn::{ShapeError, check};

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
        // SAFETY: `sse2::dot_i16` only requires SSE2, which this cfg guarantees at compile time.
        unsafe {
            sse2::dot_i16(ac, bc)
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
        // SAFETY: `sse2::dot4_i16` only requires SSE2, which this cfg guarantees at compile time.
        unsafe {
            sse2::dot4_i16(fc, [c0, c1, c2, c3])
        }
    }
    #[cfg(not(all(target_arch = "x86_64", target_feature = "sse2")))]
    {
        [c0, c1, c2, c3].map(|c| dot_pairs(fc, c))
    }
}

/// The portable [`dot_i16`] and [`dot_i8_i16`] (what a Cortex-M runs): adjacent products summed
/// in pairs, the shape LLVM's ARM parallel-DSP pass turns into one `SMLAD` (two 16-bit
/// multiply-accumulates) per pair on a Cortex-M4/M7; four lane sums, then their total.
#[cfg_attr(all(target_arch = "x86_64", target_feature = "sse2"), allow(dead_code))]
#[inline(always)]
fn dot_pairs<A: Copy + Into<i32>>(a: &[[A; LANES]], b: &[[i16; LANES]]) -> i32 {
    let mut acc = [0i32; LANES / 2];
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

/// `Σ wᵢ·xᵢ` of an int8 row and an int16 vector (the widened input): whole chunks of
/// [`LANES`] (sign-extended in registers and `pmaddwd` on x86-64), then the tail.
#[inline(always)]
pub fn dot_i8_i16(w: &[i8], x: &[i16]) -> i32 {
    let (wc, wt) = w.as_chunks::<LANES>();
    let (xc, xt) = x.as_chunks::<LANES>();
    #[cfg(all(target_arch = "x86_64", target_feature = "sse2"))]
    #[allow(unsafe_code)]
    // SAFETY: `sse2::dot_i8_i16` only requires SSE2, which this cfg guarantees at compile time.
    let body = unsafe { sse2::dot_i8_i16(wc, xc) };
    #[cfg(not(all(target_arch = "x86_64", target_feature = "sse2")))]
    let body = dot_pairs(wc, xc);
    let tail =
        wt.iter().zip(xt).fold(0i32, |t, (&a, &b)| t.wrapping_add(i32::from(a) * i32::from(b)));
    body.wrapping_add(tail)
}

#[cfg(all(target_arch = "x86_64", target_feature = "sse2"))]
mod sse2 {
    use super::LANES;
    use core::arch::x86_64::{
        __m128i, _mm_add_epi32, _mm_cvtsi64_si128, _mm_madd_epi16, _mm_setzero_si128,
        _mm_srai_epi16, _mm_unpackhi_epi32, _mm_unpackhi_epi64, _mm_unpacklo_epi8,
        _mm_unpacklo_epi32, _mm_unpacklo_epi64,
    };

    fn total(acc: __m128i) -> i32 {
        let l: [i32; 4] = bytemuck::cast(acc);
        l.iter().fold(0i32, |t, &v| t.wrapping_add(v))
    }

    #[target_feature(enable = "sse2")]
    pub(super) fn dot_i16(a: &[[i16; LANES]], b: &[[i16; LANES]]) -> i32 {
        let mut acc = _mm_setzero_si128();
        for (x, y) in a.iter().zip(b) {
            let (x, y): (__m128i, __m128i) = (bytemuck::cast(*x), bytemuck::cast(*y));
            acc = _mm_add_epi32(acc, _mm_madd_epi16(x, y));
        }
        total(acc)
    }

    #[target_feature(enable = "sse2")]
    pub(super) fn dot4_i16(f: &[[i16; LANES]], cols: [&[[i16; LANES]]; 4]) -> [i32; 4] {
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

    #[target_feature(enable = "sse2")]
    pub(super) fn dot_i8_i16(w: &[[i8; LANES]], x: &[[i16; LANES]]) -> i32 {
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
}

/// `f(out, Σ_i W[r, i]·x[i])` for each row `r` of the row-major `W` (`cols` wide) and the
/// matching item of `outs`: sixteen rows at a time with AVX-512 VNNI, four with AVX2 on x86-64,
/// else one at a time. `xw` is int16 scratch of `x.len()` for the kernels that read the input widened.
#[inline(always)]
fn row_dots<O>(
    w: &[i8],
    cols: usize,
    x: &[i8],
    xw: &mut [i16],
    outs: impl Iterator<Item = O>,
    mut f: impl FnMut(O, i32),
) {
    let rows = w.chunks_exact(cols.max(1));
    // (An input shorter than the rows, which the layers' checks rule out, takes the portable
    // path's partial dots.)
    #[cfg(target_arch = "x86_64")]
    if crate::cpu::vnni() && x.len() >= cols {
        #[allow(unsafe_code)]
        // SAFETY: AVX-512 VNNI detected just above.
        let blocks = unsafe { super::avx512::row_blocks(w, cols, x) };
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
    if crate::cpu::avx2() {
        let mut outs = outs;
        let mut a = rows.clone();
        let mut done = 0;
        while let (Some(r0), Some(r1), Some(r2), Some(r3)) =
            (a.next(), a.next(), a.next(), a.next())
        {
            #[allow(unsafe_code)]
            // SAFETY: AVX2 detected just above.
            let d = unsafe { super::avx2::dot4_i8_i16([r0, r1, r2, r3], x) };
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
fn row_dots2<O>(
    (w1, c1): (&[i8], usize),
    x1: &[i8],
    (w2, c2): (&[i8], usize),
    x2: &[i8],
    xw: &mut [i16],
    outs: impl Iterator<Item = O>,
    mut f: impl FnMut(O, i32, i32),
) {
    let (rows1, rows2) = (w1.chunks_exact(c1.max(1)), w2.chunks_exact(c2.max(1)));
    #[cfg(target_arch = "x86_64")]
    if crate::cpu::vnni() && x1.len() >= c1 && x2.len() >= c2 {
        use super::avx512::row_blocks;
        #[allow(unsafe_code)]
        // SAFETY: AVX-512 VNNI detected just above.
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
    if crate::cpu::avx2() {
        let mut outs = outs;
        let (mut a, mut b) = (rows1.clone(), rows2.clone());
        let mut done = 0;
        while let (Some(a0), Some(a1), Some(a2), Some(a3), Some(b0), Some(b1), Some(b2), Some(b3)) =
            (a.next(), a.next(), a.next(), a.next(), b.next(), b.next(), b.next(), b.next())
        {
            #[allow(unsafe_code)]
            // SAFETY: AVX2 detected just above.
            let (d1, d2) = unsafe {
                (
                    super::avx2::dot4_i8_i16([a0, a1, a2, a3], x1),
                    super::avx2::dot4_i8_i16([b0, b1, b2, b3], x2),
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

/// Per-output-channel requantisation: Q31 multipliers and shifts.
#[derive(Clone, Copy, Debug)]
pub struct Requant<'w> {
    /// Q31 multiplier of each output channel.
    pub multiplier: &'w [i32],
    /// Power-of-two exponent of each output channel.
    pub shift: &'w [i32],
}

/// `y = requant(b' + W x)` with `W [out, in]` int8 per-channel, `b'` int32 with the input zero
/// point folded in, output int8 at `out_zp`.
#[derive(Clone, Copy, Debug)]
pub struct QLinear<'w> {
    weight: &'w [i8],
    bias: &'w [i32],
    rq: Requant<'w>,
    inputs: usize,
    outputs: usize,
    out_zp: i32,
}

impl<'w> QLinear<'w> {
    /// A layer of `inputs → outputs`.
    ///
    /// # Errors
    /// [`ShapeError`] if a tensor has the wrong length.
    pub fn new(
        weight: &'w [i8],
        bias: &'w [i32],
        rq: Requant<'w>,
        inputs: usize,
        outputs: usize,
        out_zp: i32,
    ) -> Result<Self, ShapeError> {
        check("qlinear weight", inputs * outputs, weight.len())?;
        check("qlinear bias", outputs, bias.len())?;
        check("qlinear multiplier", outputs, rq.multiplier.len())?;
        check("qlinear shift", outputs, rq.shift.len())?;
        Ok(Self { weight, bias, rq, inputs, outputs, out_zp })
    }
    /// Input width.
    pub fn inputs(&self) -> usize {
        self.inputs
    }
    /// Output width.
    pub fn outputs(&self) -> usize {
        self.outputs
    }

    /// `y = clamp(out_zp + M(b' + W x))`; `xw` is int16 scratch of at least `inputs` (the input
    /// widened once for all rows).
    ///
    /// # Errors
    /// [`ShapeError`] on a length mismatch (checked before any work).
    pub fn forward(&self, x: &[i8], y: &mut [i8], xw: &mut [i16]) -> Result<(), ShapeError> {
        check("qlinear input", self.inputs, x.len())?;
        check("qlinear output", self.outputs, y.len())?;
        let have = xw.len();
        let xw = xw.get_mut(..self.inputs).ok_or(ShapeError {
            what: "qlinear widened input",
            expected: self.inputs,
            found: have,
        })?;
        let rq = self.rq.multiplier.iter().zip(self.rq.shift);
        let outs = y.iter_mut().zip(self.bias).zip(rq);
        row_dots(self.weight, self.inputs, x, xw, outs, |((yo, &b), (&m, &s)), d| {
            *yo = requantize(b.wrapping_add(d), m, s, self.out_zp);
        });
        Ok(())
    }
}

/// A quantised 2-D convolution (PyTorch cross-correlation, CHW), `W [out, in, kh, kw]`.
///
/// The portable path unfolds the input pixel-major into a caller-owned int16 matrix
/// `cols [h'·w', padded(in·kh·kw)]` (padding taps hold the input zero point, real 0; the row
/// tails zeros), then each output is one [`dot_i16`] of a widened filter with a pixel's column;
/// the x86-64 paths are in [`QConv2d::forward`].
#[derive(Clone, Copy, Debug)]
pub struct QConv2d<'w> {
    weight: &'w [i8],
    bias: &'w [i32],
    rq: Requant<'w>,
    spec: ConvSpec,
    input: Chw,
    output: Chw,
    in_zp: i8,
    out_zp: i32,
}

impl<'w> QConv2d<'w> {
    /// A convolution of `spec` over inputs of shape `input` quantised at `in_zp`.
    ///
    /// # Errors
    /// [`ShapeError`] if the kernel does not fit, the stride is 0 or a tensor has the wrong
    /// length.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        weight: &'w [i8],
        bias: &'w [i32],
        rq: Requant<'w>,
        spec: ConvSpec,
        input: Chw,
        in_zp: i8,
        out_zp: i32,
    ) -> Result<Self, ShapeError> {
        let (c, h, w) = input;
        if spec.stride == 0 {
            return Err(ShapeError { what: "qconv stride", expected: 1, found: 0 });
        }
        check("qconv kernel height", spec.kernel_h.min(h + 2 * spec.padding), spec.kernel_h)?;
        check("qconv kernel width", spec.kernel_w.min(w + 2 * spec.padding), spec.kernel_w)?;
        let co = spec.out_channels;
        check("qconv weight", co * c * spec.kernel_h * spec.kernel_w, weight.len())?;
        check("qconv bias", co, bias.len())?;
        check("qconv multiplier", co, rq.multiplier.len())?;
        check("qconv shift", co, rq.shift.len())?;
        let (ho, wo) = spec.out_dims(h, w);
        Ok(Self { weight, bias, rq, spec, input, output: (co, ho, wo), in_zp, out_zp })
    }
    /// Output shape.
    pub fn output(&self) -> Chw {
        self.output
    }
    /// Length of one pixel's column: `in·kh·kw`.
    pub fn taps(&self) -> usize {
        self.input.0 * self.spec.kernel_h * self.spec.kernel_w
    }
    /// Length of the int16 scratch `cols` [`QConv2d::forward`] needs: the larger of the
    /// portable path's `h'·w'` columns of [`padded`]`(in·kh·kw)` and, on x86-64, the AVX2 path's
    /// phase planes, output staging and paired filters ([`phase_scratch`]).
    pub fn cols_len(&self) -> usize {
        let cols = padded(self.taps()) * self.output.1 * self.output.2;
        let phases = phase_scratch(&self.spec, self.input);
        if phases > cols { phases } else { cols }
    }

    /// `y = requant(b' + conv(x))`. `cols` (≥ [`QConv2d::cols_len`]) and `filter`
    /// (≥ [`padded`]`(taps)`) are int16 scratch.
    ///
    /// On x86-64 ([`crate::cpu`]) with AVX-512 VNNI the convolution gathers groups of four taps
    /// straight from the CHW input into `vpdpbusd` (no scratch); with AVX2 it runs over int16
    /// phase planes ([`crate::arch::PhaseGrid`]), 16 pixels × 4 filters per block with vector
    /// requantisation; elsewhere it is [`QConv2d::forward_portable`]. See
    /// [`QConv2d::forward_with`]. All equal [`super::reference::conv2d`] exactly.
    ///
    /// # Errors
    /// [`ShapeError`] on a length mismatch (checked before any work).
    pub fn forward(
        &self,
        x: &[i8],
        y: &mut [i8],
        cols: &mut [i16],
        filter: &mut [i16],
    ) -> Result<(), ShapeError> {
        self.forward_with(crate::cpu::level(), x, y, cols, filter)
    }

    /// [`QConv2d::forward`] with the kernels of at most `level` (the lower of it and what the
    /// processor has): with [`Level::Avx512Vnni`](crate::cpu::Level) the AVX-512 VNNI
    /// convolution straight from the CHW input, for the geometries it handles (no padding,
    /// `kw ≥ 2`, `15·stride + kw ≤ 64`, filters a multiple of 4); with
    /// [`Level::Avx2`](crate::cpu::Level) the phase planes; else the portable path. All equal
    /// [`super::reference::conv2d`] exactly.
    ///
    /// # Errors
    /// [`ShapeError`] on a length mismatch (checked before any work).
    pub fn forward_with(
        &self,
        level: crate::cpu::Level,
        x: &[i8],
        y: &mut [i8],
        cols: &mut [i16],
        filter: &mut [i16],
    ) -> Result<(), ShapeError> {
        #[cfg(target_arch = "x86_64")]
        use crate::cpu::Level;
        let level = level.min(crate::cpu::level());
        // The scratch every path may need, checked whichever runs, so that the outcome does
        // not depend on the processor.
        let need = (self.cols_len(), padded(self.taps()));
        if cols.len() < need.0 || filter.len() < need.1 {
            let (what, expected, found) = if cols.len() < need.0 {
                ("qconv cols", need.0, cols.len())
            } else {
                ("qconv filter", need.1, filter.len())
            };
            return Err(ShapeError { what, expected, found });
        }
        let (c, h, w) = self.input;
        let (co, ho, wo) = self.output;
        check("qconv input", c * h * w, x.len())?;
        check("qconv output", co * ho * wo, y.len())?;
        #[cfg(not(target_arch = "x86_64"))]
        let _ = level;
        #[cfg(target_arch = "x86_64")]
        if level >= Level::Avx512Vnni && self.spec.padding == 0 {
            let (kh, kw, s) = (self.spec.kernel_h, self.spec.kernel_w, self.spec.stride);
            let g = super::avx512::ConvGeom { c, h, w, co, kh, kw, s, ho, wo };
            let rq = super::avx512::ConvRequant {
                bias: self.bias,
                multiplier: self.rq.multiplier,
                shift: self.rq.shift,
                zero_point: self.out_zp,
            };
            #[allow(unsafe_code)]
            // SAFETY: the level is at most what the processor has.
            if unsafe { super::avx512::conv2d(x, y, self.weight, rq, &g) } {
                return Ok(());
            }
        }
        #[cfg(target_arch = "x86_64")]
        if level >= Level::Avx2
            && self.output.0.is_multiple_of(4)
            && (-128..=127).contains(&self.out_zp)
        {
            // `cols` holds the phase scratch: `cols_len` covers it.
            if self.forward_phases(x, y, cols) {
                return Ok(());
            }
        }
        self.forward_portable(x, y, cols, filter)
    }

    /// The AVX2 convolution over phase planes; `false` (nothing written to `y`) if the
    /// geometry does not hold what the unchecked kernel needs, which [`phase_scratch`] sizes
    /// for.
    #[cfg(target_arch = "x86_64")]
    fn forward_phases(&self, x: &[i8], y: &mut [i8], cols: &mut [i16]) -> bool {
        use crate::nn::conv2d::{TAP_TABLE, Taps, fill_phases, keep_valid};
        let (c, _, _) = self.input;
        let (co, ho, wo) = self.output;
        let g = self.spec.phases(self.input);
        let taps = Taps { c, kh: self.spec.kernel_h, kw: self.spec.kernel_w, grid: g, table: &[] };
        let mut table = [0u32; TAP_TABLE];
        let taps = taps.tabulated(&mut table);
        let (k_len, npairs) = (taps.len(), taps.len().div_ceil(2));
        if ho * wo == 0 || k_len == 0 {
            return true;
        }
        let (planes, rest) = cols.split_at_mut(g.planes * g.plane);
        let (staging, pairs) = rest.split_at_mut(co * g.span);
        let (pairs, _) = pairs.as_chunks_mut::<2>();
        if pairs.len() < co * npairs || !taps.fits([2 * npairs; 4], planes.len()) {
            return false;
        }
        fill_phases(x, self.input, &self.spec, &g, planes, i16::from(self.in_zp));
        // Filter weights in tap pairs (k = 2j low, 2j + 1 high), 0 past the last tap.
        for (fp, fw) in pairs.chunks_exact_mut(npairs).zip(self.weight.chunks_exact(k_len)) {
            let (wc, wt) = fw.as_chunks::<2>();
            for (d, &[a, b]) in fp.iter_mut().zip(wc) {
                *d = [i16::from(a), i16::from(b)];
            }
            if let (Some(d), Some(&a)) = (fp.get_mut(wc.len()), wt.first()) {
                *d = [i16::from(a), 0];
            }
        }
        let (planes, pairs): (&[i16], &[[i16; 2]]) = (planes, pairs);
        let pairs = pairs.chunks_exact(npairs);
        let filters = self.bias.iter().zip(self.rq.multiplier).zip(self.rq.shift);
        let mut groups = staging
            .chunks_exact_mut(4 * g.span)
            .zip(pairs.collect_groups4().zip(filters.collect_groups4()));
        for (out, (pp, fs)) in groups.by_ref() {
            for p0 in (0..g.span).step_by(CONV_BLOCK) {
                #[allow(unsafe_code)]
                // SAFETY: AVX2 was detected by the caller; `fits` checked every run and the
                // pairs hold ⌈taps/2⌉ entries per filter.
                let acc = unsafe { super::avx2::conv_block4(pp, planes, &taps, p0) };
                for ((row, a), ((&b, &m), &s)) in out.chunks_exact_mut(g.span).zip(acc).zip(fs) {
                    #[allow(unsafe_code)]
                    // SAFETY: AVX2 was detected by the caller.
                    let v = unsafe { super::avx2::requantize16(a, b, m, s, self.out_zp) };
                    if let Some(d) = row.get_mut(p0..p0 + CONV_BLOCK) {
                        d.copy_from_slice(&v);
                    }
                }
            }
        }
        // The requantised values are in −128..=127.
        keep_valid(staging, y, &g, (ho, wo), |v| v as i8);
        true
    }

    /// The portable convolution (what a Cortex-M runs): pixel-major im2col into `cols`, each
    /// output one [`dot_i16`] of a widened filter (in `filter`) with a pixel's column, both
    /// zero-padded to whole [`LANES`].
    ///
    /// # Errors
    /// [`ShapeError`] on a length mismatch (checked before any work).
    pub fn forward_portable(
        &self,
        x: &[i8],
        y: &mut [i8],
        cols: &mut [i16],
        filter: &mut [i16],
    ) -> Result<(), ShapeError> {
        let (c, h, w) = self.input;
        let (co, ho, wo) = self.output;
        check("qconv input", c * h * w, x.len())?;
        check("qconv output", co * ho * wo, y.len())?;
        let (taps, stride) = (self.taps(), padded(self.taps()));
        let n = padded(taps) * ho * wo;
        let have = cols.len();
        let cols =
            cols.get_mut(..n).ok_or(ShapeError { what: "qconv cols", expected: n, found: have })?;
        let have = filter.len();
        let filter = filter.get_mut(..stride).ok_or(ShapeError {
            what: "qconv filter",
            expected: stride,
            found: have,
        })?;
        let (kh, kw, s, p) =
            (self.spec.kernel_h, self.spec.kernel_w, self.spec.stride, self.spec.padding);
        if taps == 0 {
            return Ok(());
        }
        // im2col, pixel-major: column of pixel (oy, ox) = taps (ic, ky, kx) in weight order,
        // widened, then zeros to the padded stride.
        if p == 0 {
            // No padding: every kernel row is a contiguous run of an input row; one output row
            // of pixels at a time, its columns filled (ic, ky) run by run.
            for (oy, row_cols) in cols.chunks_exact_mut(stride * wo).enumerate() {
                for col in row_cols.chunks_exact_mut(stride) {
                    col.get_mut(taps..).unwrap_or_default().fill(0);
                }
                for (r, (ic, ky)) in
                    (0..c).flat_map(|ic| (0..kh).map(move |ky| (ic, ky))).enumerate()
                {
                    let start = (ic * h + oy * s + ky) * w;
                    let line = x.get(start..start + w).unwrap_or_default();
                    for (ox, col) in row_cols.chunks_exact_mut(stride).enumerate() {
                        let src = line.get(ox * s..ox * s + kw).unwrap_or_default();
                        let dst = col.get_mut(r * kw..r * kw + kw).unwrap_or_default();
                        dst.iter_mut().zip(src).for_each(|(o, &v)| *o = i16::from(v));
                    }
                }
            }
        } else {
            let mut columns = cols.chunks_exact_mut(stride);
            for (oy, ox) in (0..ho).flat_map(|oy| (0..wo).map(move |ox| (oy, ox))) {
                let Some(col) = columns.next() else { break };
                let (body, pad) = col.split_at_mut_checked(taps).unwrap_or_default();
                pad.fill(0);
                let mut dst = body.chunks_exact_mut(kw);
                for ic in 0..c {
                    for ky in 0..kh {
                        let Some(d) = dst.next() else { break };
                        let iy = (oy * s + ky).wrapping_sub(p);
                        let row = if iy < h {
                            x.get((ic * h + iy) * w..(ic * h + iy + 1) * w)
                        } else {
                            None
                        };
                        for (kx, o) in d.iter_mut().enumerate() {
                            let ix = (ox * s + kx).wrapping_sub(p);
                            let v = row.and_then(|r| r.get(ix)).copied().unwrap_or(self.in_zp);
                            *o = i16::from(v);
                        }
                    }
                }
            }
        }
        let cols: &[i16] = cols;
        let plane = ho * wo;
        let rq = self.rq.multiplier.iter().zip(self.rq.shift);
        for (((yrow, wrow), &b), (&m, &sh)) in y
            .chunks_exact_mut(plane.max(1))
            .zip(self.weight.chunks_exact(taps))
            .zip(self.bias)
            .zip(rq)
        {
            widen(wrow, filter);
            let f: &[i16] = filter;
            // Four pixels at a time (the filter loaded once for four columns), then the rest.
            let mut ys = yrow.chunks_exact_mut(4);
            let mut quads = cols.chunks_exact(4 * stride);
            for (y4, q) in ys.by_ref().zip(quads.by_ref()) {
                let (c01, c23) = q.split_at(2 * stride);
                let (c0, c1) = c01.split_at(stride);
                let (c2, c3) = c23.split_at(stride);
                let acc = dot4_i16(f, [c0, c1, c2, c3]);
                for (yo, a) in y4.iter_mut().zip(acc) {
                    *yo = requantize(b.wrapping_add(a), m, sh, self.out_zp);
                }
            }
            let rest = quads.remainder().chunks_exact(stride);
            for (yo, col) in ys.into_remainder().iter_mut().zip(rest) {
                *yo = requantize(b.wrapping_add(dot_i16(f, col)), m, sh, self.out_zp);
            }
        }
        Ok(())
    }
}

/// int16 scratch of the AVX2 convolution over inputs of `input` (0 off x86-64): the phase
/// planes, the output staging (`out · span`) and the filters' weights in tap pairs.
pub const fn phase_scratch(spec: &ConvSpec, input: Chw) -> usize {
    #[cfg(target_arch = "x86_64")]
    {
        let g = spec.phases(input);
        let taps = input.0 * spec.kernel_h * spec.kernel_w;
        g.scratch(spec.out_channels) + 2 * spec.out_channels * taps.div_ceil(2)
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        let _ = (spec, input);
        0
    }
}

/// Groups of four consecutive items of an iterator (a shorter last group is dropped).
#[cfg(target_arch = "x86_64")]
trait Groups4: Iterator + Sized {
    fn collect_groups4(self) -> impl Iterator<Item = [Self::Item; 4]> {
        let mut it = self;
        core::iter::from_fn(move || Some([it.next()?, it.next()?, it.next()?, it.next()?]))
    }
}

#[cfg(target_arch = "x86_64")]
impl<I: Iterator> Groups4 for I {}

/// An int8 → int8 activation table (ELU from one quantisation to the next), indexed by
/// `q + 128`.
#[derive(Clone, Copy, Debug)]
pub struct Table<'w>(pub &'w [i8; 256]);

impl Table<'_> {
    /// `x ← table[x + 128]` for every element.
    #[inline]
    pub fn apply(&self, xs: &mut [i8]) {
        #[cfg(target_arch = "x86_64")]
        if crate::cpu::vnni() {
            #[allow(unsafe_code)]
            // SAFETY: AVX-512 VBMI detected just above.
            unsafe {
                super::avx512::table_apply(self.0, xs)
            };
            return;
        }
        for x in xs {
            *x = self.0.get(usize::from((*x as u8) ^ 0x80)).copied().unwrap_or(0);
        }
    }
}

/// The fixed-point parameters of a quantised LSTM cell beyond its weights.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct CellParams {
    /// Fraction bits of the int16 cell state (`c = q · 2^−cell_frac`), `0..=15`.
    pub cell_frac: i32,
    /// Requantisation of `o ⊙ tanh(c)` (Q0.30) to the int8 hidden state.
    pub h_multiplier: i32,
    /// Shift of the same.
    pub h_shift: i32,
    /// Zero point of the hidden state.
    pub h_zp: i32,
}

/// A quantised single-layer LSTM cell, gates `i, f, g, o` (PyTorch order).
///
/// ```text
/// z = sat16(M_ih(b_ih' + W_ih x) + M_hh(b_hh' + W_hh h))      Q3.12
/// i, f, o = σ(z) , g = tanh(z)                                Q0.15
/// c ← sat16(rdbp(f·c, 15) + rdbp(i·g, 30 − cell_frac))        Q(15−cell_frac).cell_frac
/// h ← clamp(h_zp + M_h(o · tanh(c → Q3.12)))                  int8
/// ```
#[derive(Clone, Copy, Debug)]
pub struct QLstm<'w> {
    w_ih: &'w [i8],
    w_hh: &'w [i8],
    b_ih: &'w [i32],
    b_hh: &'w [i32],
    rq_ih: Requant<'w>,
    rq_hh: Requant<'w>,
    cell: CellParams,
    inputs: usize,
    hidden: usize,
}

impl<'w> QLstm<'w> {
    /// A cell of `inputs → hidden`.
    ///
    /// # Errors
    /// [`ShapeError`] if a tensor has the wrong length.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        w_ih: &'w [i8],
        w_hh: &'w [i8],
        b_ih: &'w [i32],
        b_hh: &'w [i32],
        rq_ih: Requant<'w>,
        rq_hh: Requant<'w>,
        cell: CellParams,
        inputs: usize,
        hidden: usize,
    ) -> Result<Self, ShapeError> {
        let g = 4 * hidden;
        check("qlstm weight_ih", g * inputs, w_ih.len())?;
        check("qlstm weight_hh", g * hidden, w_hh.len())?;
        check("qlstm bias_ih", g, b_ih.len())?;
        check("qlstm bias_hh", g, b_hh.len())?;
        for r in [rq_ih, rq_hh] {
            check("qlstm multiplier", g, r.multiplier.len())?;
            check("qlstm shift", g, r.shift.len())?;
        }
        Ok(Self { w_ih, w_hh, b_ih, b_hh, rq_ih, rq_hh, cell, inputs, hidden })
    }
    /// Hidden width.
    pub fn hidden(&self) -> usize {
        self.hidden
    }
    /// The cell's fixed-point parameters.
    pub fn cell(&self) -> CellParams {
        self.cell
    }

    /// Advances `(h, c)` by one step on `x`; `gates` is `[4H]` int16 scratch, `xw` int16
    /// scratch of at least `inputs + H` (`x` and `h` widened once for all rows).
    ///
    /// # Errors
    /// [`ShapeError`] on a length mismatch (checked before any work).
    pub fn step(
        &self,
        x: &[i8],
        h: &mut [i8],
        c: &mut [i16],
        gates: &mut [i16],
        xw: &mut [i16],
    ) -> Result<(), ShapeError> {
        let hn = self.hidden;
        check("qlstm input", self.inputs, x.len())?;
        check("qlstm h", hn, h.len())?;
        check("qlstm c", hn, c.len())?;
        check("qlstm gates", 4 * hn, gates.len())?;
        let have = xw.len();
        let xw = xw.get_mut(..self.inputs + hn).ok_or(ShapeError {
            what: "qlstm widened input",
            expected: self.inputs + hn,
            found: have,
        })?;
        let rq_ih = self.rq_ih.multiplier.iter().zip(self.rq_ih.shift);
        let rq_hh = self.rq_hh.multiplier.iter().zip(self.rq_hh.shift);
        let outs = gates.iter_mut().zip(self.b_ih.iter().zip(self.b_hh)).zip(rq_ih).zip(rq_hh);
        let (wi, wh) = ((self.w_ih, self.inputs), (self.w_hh, hn));
        let hv: &[i8] = h;
        row_dots2(
            wi,
            x,
            wh,
            hv,
            xw,
            outs,
            |(((z, (&bi, &bh)), (&mi, &si)), (&mh, &shh)), di, dh| {
                let a = multiply_wide(bi.wrapping_add(di), mi, si);
                let b = multiply_wide(bh.wrapping_add(dh), mh, shh);
                *z = clamp_i64(a + b, -32768, 32767) as i16;
            },
        );
        let gates: &[i16] = gates;
        let (zi, rest) = gates.split_at_checked(hn).unwrap_or_default();
        let (zf, rest) = rest.split_at_checked(hn).unwrap_or_default();
        let (zg, zo) = rest.split_at_checked(hn).unwrap_or_default();
        let p = self.cell;
        for (((((hj, cj), &i), &f), &g), &o) in
            h.iter_mut().zip(c.iter_mut()).zip(zi).zip(zf).zip(zg).zip(zo)
        {
            let (i, f, g, o) = (
                i32::from(lut::sigmoid(i)),
                i32::from(lut::sigmoid(f)),
                i32::from(lut::tanh(g)),
                i32::from(lut::sigmoid(o)),
            );
            let fc = rounding_divide_by_pot(f * i32::from(*cj), 15);
            let ig = rounding_divide_by_pot(i * g, 30 - p.cell_frac);
            let cn = clamp_i32(fc + ig, -32768, 32767);
            *cj = cn as i16;
            let tc = lut::tanh(cell_to_q3_12(cn, p.cell_frac));
            let oh = o * i32::from(tc); // Q0.30
            *hj = requantize(oh, p.h_multiplier, p.h_shift, p.h_zp);
        }
        Ok(())
    }
}

/// The cell value `c · 2^−cell_frac` in Q3.12, saturating (tanh is flat beyond ±8).
#[inline(always)]
pub fn cell_to_q3_12(c: i32, cell_frac: i32) -> i16 {
    let up = (12 - cell_frac).clamp(0, 15) as u32;
    let down = (cell_frac - 12).clamp(0, 15);
    let v = rounding_divide_by_pot(c << up, down);
    clamp_i32(v, -32768, 32767) as i16
}

#[cfg(test)]
mod tests {
    use super::*;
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
