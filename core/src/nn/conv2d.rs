//! 2-D convolution (cross-correlation, PyTorch semantics) on CHW tensors.

use super::{ShapeError, check, dot};
use crate::arch::{Chw, ConvSpec};

/// A 2-D convolution with equal stride and zero padding on both axes, `H ≠ W` allowed.
///
/// Implementation: for each output pixel the receptive field is gathered into a caller-owned
/// patch (`in·kh·kw`, im2col order = PyTorch's weight order), then every filter is one [`dot`]
/// with it. Padding is resolved from geometry only, never from data.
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
    /// Length of the patch scratch [`Conv2d::forward`] needs.
    pub fn patch_len(&self) -> usize {
        self.input.0 * self.spec.kernel_h * self.spec.kernel_w
    }

    /// `y = conv(x) + b`.
    ///
    /// # Shapes
    /// `x: [in, h, w]`, `y: [out, h', w']`, `patch: ≥ in·kh·kw`.
    ///
    /// # Errors
    /// [`ShapeError`] on a length mismatch (checked before any work).
    pub fn forward(&self, x: &[f32], y: &mut [f32], patch: &mut [f32]) -> Result<(), ShapeError> {
        let (c, h, w) = self.input;
        let (co, ho, wo) = self.output;
        check("conv input", c * h * w, x.len())?;
        check("conv output", co * ho * wo, y.len())?;
        let k = self.patch_len();
        let patch = patch.get_mut(..k).ok_or(ShapeError { what: "conv patch", expected: k, found: 0 })?;
        let (kh, kw, s, p) = (self.spec.kernel_h, self.spec.kernel_w, self.spec.stride, self.spec.padding);
        let plane = ho * wo;
        for oy in 0..ho {
            for ox in 0..wo {
                // Gather the receptive field; out-of-image taps (padding) are zero.
                let mut taps = patch.iter_mut();
                for ic in 0..c {
                    for ky in 0..kh {
                        let iy = (oy * s + ky).wrapping_sub(p);
                        for kx in 0..kw {
                            let ix = (ox * s + kx).wrapping_sub(p);
                            let v = if iy < h && ix < w {
                                x.get((ic * h + iy) * w + ix).copied().unwrap_or(0.0)
                            } else {
                                0.0
                            };
                            if let Some(t) = taps.next() {
                                *t = v;
                            }
                        }
                    }
                }
                let pixel = oy * wo + ox;
                for ((filter, &b), out) in self
                    .weight
                    .chunks_exact(k)
                    .zip(self.bias)
                    .zip(y.iter_mut().skip(pixel).step_by(plane))
                {
                    *out = b + dot(filter, patch);
                }
            }
        }
        Ok(())
    }
}
