//! The quantised LSTM cell.

use super::dot::row_dots2;
use super::{
    Requant, clamp_i32, clamp_i64, lut, multiply_wide, requantize, rounding_divide_by_pot,
};
use crate::kernels::Kernels;
use crate::nn::{ShapeError, check};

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

    /// Advances `(h, c)` by one step on `x` with the widest of `kernels`; `gates` is `[4H]` int16 scratch, `xw` int16
    /// scratch of at least `inputs + H` (`x` and `h` widened once for all rows).
    ///
    /// # Errors
    /// [`ShapeError`] on a length mismatch (checked before any work).
    pub fn step(
        &self,
        kernels: Kernels,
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
            kernels,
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
