//! 2-D convolution (cross-correlation, PyTorch semantics) on CHW tensors.

use super::{ShapeError, check};
use crate::arch::{Chw, ConvSpec};

/// Output pixels accumulated together in registers.
const PIXELS: usize = 16;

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
                        for (ox, v) in out.iter_mut().enumerate() {
                            let ix = (ox * s + kx).wrapping_sub(p);
                            *v = line.and_then(|l| l.get(ix)).copied().unwrap_or(0.0);
                        }
                    }
                }
            }
        }

        // y[oc, :] = b[oc] + Σ_k W[oc, k] · cols[k, :], 16 pixels at a time.
        let k_len = c * kh * kw;
        let cols: &[f32] = cols;
        for ((yrow, filter), &b) in
            y.chunks_exact_mut(plane).zip(self.weight.chunks_exact(k_len)).zip(self.bias)
        {
            let (blocks, tail) = yrow.as_chunks_mut::<PIXELS>();
            for (bi, block) in blocks.iter_mut().enumerate() {
                let p0 = bi * PIXELS;
                let mut acc = [b; PIXELS];
                for (k, &wk) in filter.iter().enumerate() {
                    let Some(src) = cols.get(k * plane + p0..k * plane + p0 + PIXELS) else {
                        continue;
                    };
                    for (a, &v) in acc.iter_mut().zip(src) {
                        *a += wk * v;
                    }
                }
                *block = acc;
            }
            let p0 = blocks.len() * PIXELS;
            for (j, out) in tail.iter_mut().enumerate() {
                let mut acc = b;
                for (k, &wk) in filter.iter().enumerate() {
                    acc += wk * cols.get(k * plane + p0 + j).copied().unwrap_or(0.0);
                }
                *out = acc;
            }
        }
        Ok(())
    }
}
