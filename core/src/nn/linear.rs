//! Fully connected layer.

use super::{ShapeError, check, gemv_acc};
use crate::kernels::Kernels;

/// `y = W x + b` with `W` in PyTorch layout `[out, in]`.
#[derive(Clone, Copy, Debug)]
pub struct Linear<'w> {
    weight: &'w [f32],
    bias: &'w [f32],
    inputs: usize,
    outputs: usize,
}

impl<'w> Linear<'w> {
    /// A layer of `inputs → outputs`.
    ///
    /// # Errors
    /// [`ShapeError`] if `weight` is not `outputs·inputs` long or `bias` not `outputs` long.
    pub fn new(
        weight: &'w [f32],
        bias: &'w [f32],
        inputs: usize,
        outputs: usize,
    ) -> Result<Self, ShapeError> {
        check("linear weight", inputs * outputs, weight.len())?;
        check("linear bias", outputs, bias.len())?;
        Ok(Self { weight, bias, inputs, outputs })
    }

    /// Input width.
    pub fn inputs(&self) -> usize {
        self.inputs
    }
    /// Output width.
    pub fn outputs(&self) -> usize {
        self.outputs
    }
    /// The weight matrix, row-major `[out, in]`.
    pub fn weight(&self) -> &'w [f32] {
        self.weight
    }
    /// The bias.
    pub fn bias(&self) -> &'w [f32] {
        self.bias
    }

    /// `y = W x + b` with the widest of `kernels` (the same bits with any).
    ///
    /// # Shapes
    /// `x: [in]`, `y: [out]`.
    ///
    /// # Errors
    /// [`ShapeError`] on a length mismatch (checked before any work).
    pub fn forward(&self, kernels: Kernels, x: &[f32], y: &mut [f32]) -> Result<(), ShapeError> {
        check("linear input", self.inputs, x.len())?;
        check("linear output", self.outputs, y.len())?;
        y.iter_mut().zip(self.bias).for_each(|(yo, &b)| *yo = b);
        gemv_acc(kernels, self.weight, self.inputs, x, y);
        Ok(())
    }
}
