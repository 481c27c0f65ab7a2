//! One LSTM cell step, PyTorch semantics.

use super::{ShapeError, check, gemv_acc};
use crate::kernels::Kernels;
use crate::math::{sigmoid, tanh};

/// A single-layer LSTM cell: gates `i, f, g, o` stacked in that order (PyTorch layout).
///
/// ```text
/// z = W_ih x + W_hh h + b          (b = b_ih + b_hh, folded once at load)
/// i = σ(z_i)  f = σ(z_f)  g = tanh(z_g)  o = σ(z_o)
/// c ← f ⊙ c + i ⊙ g
/// h ← o ⊙ tanh(c)
/// ```
#[derive(Clone, Copy, Debug)]
pub struct Lstm<'w> {
    w_ih: &'w [f32],
    w_hh: &'w [f32],
    inputs: usize,
    hidden: usize,
}

impl<'w> Lstm<'w> {
    /// A cell of `inputs → hidden`.
    ///
    /// # Errors
    /// [`ShapeError`] if `w_ih` is not `4H·inputs` or `w_hh` not `4H·H` long.
    pub fn new(
        w_ih: &'w [f32],
        w_hh: &'w [f32],
        inputs: usize,
        hidden: usize,
    ) -> Result<Self, ShapeError> {
        check("lstm weight_ih", 4 * hidden * inputs, w_ih.len())?;
        check("lstm weight_hh", 4 * hidden * hidden, w_hh.len())?;
        Ok(Self { w_ih, w_hh, inputs, hidden })
    }

    /// Input width.
    pub fn inputs(&self) -> usize {
        self.inputs
    }
    /// Hidden width `H`.
    pub fn hidden(&self) -> usize {
        self.hidden
    }

    /// Folds the two PyTorch biases into one: `out = b_ih + b_hh`.
    ///
    /// # Errors
    /// [`ShapeError`] unless all three are `4H` long.
    pub fn fold_bias(&self, b_ih: &[f32], b_hh: &[f32], out: &mut [f32]) -> Result<(), ShapeError> {
        check("lstm bias_ih", 4 * self.hidden, b_ih.len())?;
        check("lstm bias_hh", 4 * self.hidden, b_hh.len())?;
        check("lstm folded bias", 4 * self.hidden, out.len())?;
        for ((o, a), b) in out.iter_mut().zip(b_ih).zip(b_hh) {
            *o = a + b;
        }
        Ok(())
    }

    /// Advances `(h, c)` by one step on input `x`, with the widest of `kernels`.
    ///
    /// # Shapes
    /// `x: [in]`, `bias: [4H]` (folded), `h, c: [H]`, `gates: [4H]` scratch.
    ///
    /// # Errors
    /// [`ShapeError`] on a length mismatch (checked before any work).
    pub fn step(
        &self,
        kernels: Kernels,
        x: &[f32],
        bias: &[f32],
        h: &mut [f32],
        c: &mut [f32],
        gates: &mut [f32],
    ) -> Result<(), ShapeError> {
        let hn = self.hidden;
        check("lstm input", self.inputs, x.len())?;
        check("lstm bias", 4 * hn, bias.len())?;
        check("lstm h", hn, h.len())?;
        check("lstm c", hn, c.len())?;
        check("lstm gates", 4 * hn, gates.len())?;
        // z = (b + W_ih x) + W_hh h, per row in that order.
        gates.iter_mut().zip(bias).for_each(|(z, &b)| *z = b);
        gemv_acc(kernels, self.w_ih, self.inputs, x, gates);
        gemv_acc(kernels, self.w_hh, hn, h, gates);
        let gates: &[f32] = gates;
        let (zi, rest) = gates.split_at_checked(hn).unwrap_or_default();
        let (zf, rest) = rest.split_at_checked(hn).unwrap_or_default();
        let (zg, zo) = rest.split_at_checked(hn).unwrap_or_default();
        for (((((hj, cj), &i), &f), &g), &o) in
            h.iter_mut().zip(c.iter_mut()).zip(zi).zip(zf).zip(zg).zip(zo)
        {
            let cn = sigmoid(f) * *cj + sigmoid(i) * tanh(g);
            *cj = cn;
            *hj = sigmoid(o) * tanh(cn);
        }
        Ok(())
    }
}
