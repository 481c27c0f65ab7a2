//! The quantised dense layer.

use super::dot::row_dots;
use super::requantize;
use crate::kernels::Kernels;
use crate::nn::{ShapeError, check};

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

    /// `y = clamp(out_zp + M(b' + W x))` with the widest of `kernels`; `xw` is int16 scratch of at least `inputs` (the input
    /// widened once for all rows).
    ///
    /// # Errors
    /// [`ShapeError`] on a length mismatch (checked before any work).
    pub fn forward(
        &self,
        kernels: Kernels,
        x: &[i8],
        y: &mut [i8],
        xw: &mut [i16],
    ) -> Result<(), ShapeError> {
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
        row_dots(kernels, self.weight, self.inputs, x, xw, outs, |((yo, &b), (&m, &s)), d| {
            *yo = requantize(b.wrapping_add(d), m, s, self.out_zp);
        });
        Ok(())
    }
}
