//! The quantised 2-D convolution.

use super::dot::{dot_i16, dot4_i16, padded, widen};
use super::{Requant, requantize};
#[cfg(target_arch = "x86_64")]
use crate::arch::CONV_BLOCK;
use crate::arch::{Chw, ConvSpec};
use crate::kernels::Kernels;
use crate::nn::{ShapeError, check};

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

    /// `y = requant(b' + conv(x))` with the widest of `kernels`. `cols` (≥
    /// [`QConv2d::cols_len`]) and `filter` (≥ [`padded`]`(taps)`) are int16 scratch.
    ///
    /// With AVX-512 VNNI the convolution gathers groups of four taps straight from the CHW
    /// input into `vpdpbusd` (no scratch), for the geometries it handles (no padding, `kw ≥ 2`,
    /// `15·stride + kw ≤ 64`, filters a multiple of 4); with AVX2 it runs over int16 phase
    /// planes ([`crate::arch::PhaseGrid`]), 16 pixels × 4 filters per block with vector
    /// requantisation; elsewhere it is [`QConv2d::forward_portable`]. All equal
    /// [`super::reference::conv2d`] exactly.
    ///
    /// # Errors
    /// [`ShapeError`] on a length mismatch (checked before any work).
    pub fn forward(
        &self,
        kernels: Kernels,
        x: &[i8],
        y: &mut [i8],
        cols: &mut [i16],
        filter: &mut [i16],
    ) -> Result<(), ShapeError> {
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
        let _ = kernels;
        #[cfg(target_arch = "x86_64")]
        if kernels.vnni() && self.spec.padding == 0 {
            let (kh, kw, s) = (self.spec.kernel_h, self.spec.kernel_w, self.spec.stride);
            let g = crate::kernels::x86::avx512::ConvGeom { c, h, w, co, kh, kw, s, ho, wo };
            let rq = crate::kernels::x86::avx512::ConvRequant {
                bias: self.bias,
                multiplier: self.rq.multiplier,
                shift: self.rq.shift,
                zero_point: self.out_zp,
            };
            #[allow(unsafe_code)]
            // SAFETY: `kernels` allows AVX-512 VNNI only where the processor has it.
            if unsafe { crate::kernels::x86::avx512::conv2d(x, y, self.weight, rq, &g) } {
                return Ok(());
            }
        }
        #[cfg(target_arch = "x86_64")]
        if kernels.avx2() && self.output.0.is_multiple_of(4) && (-128..=127).contains(&self.out_zp)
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
        use crate::phase::{TAP_TABLE, Taps, fill_phases, keep_valid};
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
                // SAFETY: `kernels` allowed AVX2 (the caller); `fits` checked every run and the
                // pairs hold ⌈taps/2⌉ entries per filter.
                let acc = unsafe { crate::kernels::x86::avx2::conv_block4(pp, planes, &taps, p0) };
                for ((row, a), ((&b, &m), &s)) in out.chunks_exact_mut(g.span).zip(acc).zip(fs) {
                    #[allow(unsafe_code)]
                    // SAFETY: `kernels` allowed AVX2 (the caller).
                    let v =
                        unsafe { crate::kernels::x86::avx2::requantize16(a, b, m, s, self.out_zp) };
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
    /// zero-padded to whole [`LANES`](super::dot::LANES).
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
        // Chunk sizes with `.max(1)` and checked splits: the sizes are non-zero and the splits
        // in range (taps > 0 here, a padded stride ≥ taps), but the compiler cannot see it
        // through the products, and would keep `chunks_exact`'s and `split_at`'s panics in the
        // control tick (scripts/panic-reach.sh).
        let stride = stride.max(1);
        // im2col, pixel-major: column of pixel (oy, ox) = taps (ic, ky, kx) in weight order,
        // widened, then zeros to the padded stride.
        if p == 0 {
            // No padding: every kernel row is a contiguous run of an input row; one output row
            // of pixels at a time, its columns filled (ic, ky) run by run.
            for (oy, row_cols) in cols.chunks_exact_mut((stride * wo).max(1)).enumerate() {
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
                let mut dst = body.chunks_exact_mut(kw.max(1));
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
            .zip(self.weight.chunks_exact(taps.max(1)))
            .zip(self.bias)
            .zip(rq)
        {
            widen(wrow, filter);
            let f: &[i16] = filter;
            // Four pixels at a time (the filter loaded once for four columns), then the rest.
            let mut ys = yrow.chunks_exact_mut(4);
            let mut quads = cols.chunks_exact((4 * stride).max(1));
            for (y4, q) in ys.by_ref().zip(quads.by_ref()) {
                let (c01, c23) = q.split_at_checked(2 * stride).unwrap_or_default();
                let (c0, c1) = c01.split_at_checked(stride).unwrap_or_default();
                let (c2, c3) = c23.split_at_checked(stride).unwrap_or_default();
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
