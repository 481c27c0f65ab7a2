//! 2-D convolution (cross-correlation, PyTorch semantics) on CHW tensors.

use super::{ShapeError, check};
use crate::arch::{Chw, ConvSpec};

/// Output pixels accumulated together in registers, per filter (two filters at a time): 2 × 16
/// floats fill 8 of x86-64's 16 SSE registers; on a Cortex-M's 32 single-precision registers
/// 2 × 8 leaves room for the operands. The result does not depend on it (every output is summed
/// in tap order either way).
#[cfg(target_arch = "x86_64")]
const PIXELS: usize = 16;
#[cfg(not(target_arch = "x86_64"))]
const PIXELS: usize = 8;

/// A 2-D convolution with equal stride and zero padding on both axes, `H ≠ W` allowed.
///
/// Implementation: the input is unfolded once into a caller-owned column matrix
/// `cols [in·kh·kw, h'·w']` (im2col, rows in PyTorch's weight order, zeros for padding taps), then
/// each output channel is `b + Σ_k W[oc, k] · cols[k, :]`, vectorised across pixels in blocks of
/// 16. Every output is accumulated in the reference order (bias, then taps in weight order), so
/// the optimised and the naive convolution agree up to the sign of zero.
#[derive(Clone, Copy, Debug)]
pub struct Conv2d<'w> {
    weight: &'w [f32],
    bias: &'w [f32],
    spec: ConvSpec,
    input: Chw,
    output: Chw,
}

impl<'w> Conv2d<'w> {
    /// A convolution of `spec` over inputs of shape `input`.
    ///
    /// # Errors
    /// [`ShapeError`] if the kernel does not fit the padded input, the stride is 0, or the weight
    /// (`[out, in, kh, kw]`) or bias (`[out]`) lengths are wrong.
    pub fn new(
        weight: &'w [f32],
        bias: &'w [f32],
        spec: ConvSpec,
        input: Chw,
    ) -> Result<Self, ShapeError> {
        let (c, h, w) = input;
        if spec.stride == 0 {
            return Err(ShapeError { what: "conv stride", expected: 1, found: 0 });
        }
        check("conv kernel height", spec.kernel_h.min(h + 2 * spec.padding), spec.kernel_h)?;
        check("conv kernel width", spec.kernel_w.min(w + 2 * spec.padding), spec.kernel_w)?;
        check("conv weight", spec.out_channels * c * spec.kernel_h * spec.kernel_w, weight.len())?;
        check("conv bias", spec.out_channels, bias.len())?;
        let (ho, wo) = spec.out_dims(h, w);
        Ok(Self { weight, bias, spec, input, output: (spec.out_channels, ho, wo) })
    }

    /// Input shape.
    pub fn input(&self) -> Chw {
        self.input
    }
    /// Output shape.
    pub fn output(&self) -> Chw {
        self.output
    }
    /// Length of the column scratch [`Conv2d::forward`] needs: `in·kh·kw · h'·w'`.
    pub fn cols_len(&self) -> usize {
        self.input.0 * self.spec.kernel_h * self.spec.kernel_w * self.output.1 * self.output.2
    }

    /// `y = conv(x) + b`.
    ///
    /// # Shapes
    /// `x: [in, h, w]`, `y: [out, h', w']`, `cols: ≥ in·kh·kw·h'·w'` scratch.
    ///
    /// # Errors
    /// [`ShapeError`] on a length mismatch (checked before any work).
    pub fn forward(&self, x: &[f32], y: &mut [f32], cols: &mut [f32]) -> Result<(), ShapeError> {
        let (c, h, w) = self.input;
        let (co, ho, wo) = self.output;
        check("conv input", c * h * w, x.len())?;
        check("conv output", co * ho * wo, y.len())?;
        let n = self.cols_len();
        let have = cols.len();
        let cols =
            cols.get_mut(..n).ok_or(ShapeError { what: "conv cols", expected: n, found: have })?;
        let (kh, kw, s, p) =
            (self.spec.kernel_h, self.spec.kernel_w, self.spec.stride, self.spec.padding);
        let plane = ho * wo;
        if plane == 0 {
            return Ok(());
        }

        // im2col: row k = (ic, ky, kx) holds that tap for every output pixel.
        let mut rows = cols.chunks_exact_mut(plane);
        for ic in 0..c {
            for ky in 0..kh {
                for kx in 0..kw {
                    let Some(row) = rows.next() else { return Ok(()) };
                    for (oy, out) in row.chunks_exact_mut(wo).enumerate() {
                        let iy = (oy * s + ky).wrapping_sub(p);
                        let line = if iy < h {
                            x.get((ic * h + iy) * w..(ic * h + iy + 1) * w)
                        } else {
                            None
                        };
                        match line {
                            // No padding: every tap is inside the line, a strided copy.
                            Some(l) if p == 0 => {
                                let taps = l.get(kx..).unwrap_or_default().iter().step_by(s);
                                out.iter_mut().zip(taps).for_each(|(v, &t)| *v = t);
                            }
                            Some(l) => {
                                for (ox, v) in out.iter_mut().enumerate() {
                                    let ix = (ox * s + kx).wrapping_sub(p);
                                    *v = l.get(ix).copied().unwrap_or(0.0);
                                }
                            }
                            None => out.iter_mut().for_each(|v| *v = 0.0),
                        }
                    }
                }
            }
        }

        // y[oc, :] = b[oc] + Σ_k W[oc, k] · cols[k, :], 16 pixels × 2 filters at a time (each
        // loaded row of `cols` feeds two filters).
        let k_len = c * kh * kw;
        let cols: &[f32] = cols;
        let mut ys = y.chunks_exact_mut(2 * plane);
        let mut ws = self.weight.chunks_exact(2 * k_len);
        let mut bs = self.bias.chunks_exact(2);
        for ((ypair, wpair), bpair) in ys.by_ref().zip(ws.by_ref()).zip(bs.by_ref()) {
            let (y0, y1) = ypair.split_at_mut(plane);
            let (f0, f1) = wpair.split_at(k_len);
            let (b0, b1) =
                (bpair.first().copied().unwrap_or(0.0), bpair.last().copied().unwrap_or(0.0));
            filters_forward([y0, y1], [f0, f1], [b0, b1], cols, plane);
        }
        for ((yrow, filter), &b) in ys
            .into_remainder()
            .chunks_exact_mut(plane)
            .zip(ws.remainder().chunks_exact(k_len))
            .zip(bs.remainder())
        {
            filters_forward([yrow], [filter], [b], cols, plane);
        }
        Ok(())
    }
}

/// Output rows of `F` filters: `y_f[p] = b_f + Σ_k W_f[k] · cols[k·plane + p]`, accumulated in
/// `k` order (the reference order), 16 pixels at a time in registers, the tail pixel by pixel.
#[inline(always)]
fn filters_forward<const F: usize>(
    mut ys: [&mut [f32]; F],
    filters: [&[f32]; F],
    bias: [f32; F],
    cols: &[f32],
    plane: usize,
) {
    let blocks = plane / PIXELS;
    for bi in 0..blocks {
        let p0 = bi * PIXELS;
        let mut acc = bias.map(|b| [b; PIXELS]);
        // Row k of the block, as a fixed-size array so the multiply-adds vectorise; each row
        // loaded feeds all F filters.
        let rows = cols.get(p0..).unwrap_or_default().chunks(plane);
        for (k, row) in rows.enumerate() {
            let Some(src) = row.first_chunk::<PIXELS>() else { continue };
            for (a, f) in acc.iter_mut().zip(filters) {
                let wk = f.get(k).copied().unwrap_or(0.0);
                for (x, &v) in a.iter_mut().zip(src) {
                    *x += wk * v;
                }
            }
        }
        for (y, a) in ys.iter_mut().zip(acc) {
            let dst = y.get_mut(p0..).unwrap_or_default();
            dst.iter_mut().zip(a).for_each(|(d, v)| *d = v);
        }
    }
    for (y, (f, b)) in ys.iter_mut().zip(filters.iter().zip(bias)) {
        for (j, out) in y.iter_mut().enumerate().skip(blocks * PIXELS) {
            let mut acc = b;
            for (k, &wk) in f.iter().enumerate() {
                acc += wk * cols.get(k * plane + j).copied().unwrap_or(0.0);
            }
            *out = acc;
        }
    }
}
