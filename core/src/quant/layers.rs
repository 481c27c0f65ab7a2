//! Quantised layers over borrowed int8 weights: dense, 2-D convolution, LSTM cell, and the
//! table activation. Shapes are checked at construction; every loop bound comes from them.

use super::{lut, multiply_by_quantized_multiplier, requantize, rounding_divide_by_pot};
use crate::arch::{Chw, ConvSpec};
use crate::nn::{ShapeError, check};

/// `Σ aᵢ·bᵢ` of two int8 vectors in int32 (exact: integer addition is associative, so the order
/// does not matter and LLVM vectorises it freely — `pmaddwd` on x86-64, `SMLABB` on a Cortex-M).
#[inline(always)]
pub fn dot_i8(a: &[i8], b: &[i8]) -> i32 {
    a.iter().zip(b).map(|(&x, &y)| i32::from(x) * i32::from(y)).sum()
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

    /// The int32 accumulators `acc = b' + W x`.
    ///
    /// # Errors
    /// [`ShapeError`] on a length mismatch (checked before any work).
    pub fn accumulate(&self, x: &[i8], acc: &mut [i32]) -> Result<(), ShapeError> {
        check("qlinear input", self.inputs, x.len())?;
        check("qlinear accumulators", self.outputs, acc.len())?;
        for ((a, row), &b) in
            acc.iter_mut().zip(self.weight.chunks_exact(self.inputs)).zip(self.bias)
        {
            *a = b.wrapping_add(dot_i8(row, x));
        }
        Ok(())
    }

    /// `y = clamp(out_zp + M(b' + W x))`.
    ///
    /// # Errors
    /// [`ShapeError`] on a length mismatch (checked before any work).
    pub fn forward(&self, x: &[i8], y: &mut [i8]) -> Result<(), ShapeError> {
        check("qlinear input", self.inputs, x.len())?;
        check("qlinear output", self.outputs, y.len())?;
        let rows = self.weight.chunks_exact(self.inputs);
        let rq = self.rq.multiplier.iter().zip(self.rq.shift);
        for (((yo, row), &b), (&m, &s)) in y.iter_mut().zip(rows).zip(self.bias).zip(rq) {
            *yo = requantize(b.wrapping_add(dot_i8(row, x)), m, s, self.out_zp);
        }
        Ok(())
    }
}

/// A quantised 2-D convolution (PyTorch cross-correlation, CHW), `W [out, in, kh, kw]`.
///
/// The input is unfolded pixel-major into a caller-owned int8 matrix `cols [h'·w', in·kh·kw]`
/// (padding taps hold the input zero point, real 0), then each output is one [`dot_i8`] of a
/// filter with a pixel's column.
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
    /// Length of the column scratch [`QConv2d::forward`] needs: `h'·w' · in·kh·kw`.
    pub fn cols_len(&self) -> usize {
        self.taps() * self.output.1 * self.output.2
    }

    /// `y = requant(b' + conv(x))`.
    ///
    /// # Errors
    /// [`ShapeError`] on a length mismatch (checked before any work).
    pub fn forward(&self, x: &[i8], y: &mut [i8], cols: &mut [i8]) -> Result<(), ShapeError> {
        let (c, h, w) = self.input;
        let (co, ho, wo) = self.output;
        check("qconv input", c * h * w, x.len())?;
        check("qconv output", co * ho * wo, y.len())?;
        let n = self.cols_len();
        let have = cols.len();
        let cols =
            cols.get_mut(..n).ok_or(ShapeError { what: "qconv cols", expected: n, found: have })?;
        let (kh, kw, s, p) =
            (self.spec.kernel_h, self.spec.kernel_w, self.spec.stride, self.spec.padding);
        let taps = self.taps();
        if taps == 0 {
            return Ok(());
        }
        // im2col, pixel-major: column of pixel (oy, ox) = taps (ic, ky, kx) in weight order.
        let mut columns = cols.chunks_exact_mut(taps);
        for (oy, ox) in (0..ho).flat_map(|oy| (0..wo).map(move |ox| (oy, ox))) {
            let Some(col) = columns.next() else { break };
            let mut dst = col.iter_mut();
            for ic in 0..c {
                for ky in 0..kh {
                    let iy = (oy * s + ky).wrapping_sub(p);
                    for kx in 0..kw {
                        let ix = (ox * s + kx).wrapping_sub(p);
                        let v = if iy < h && ix < w {
                            x.get((ic * h + iy) * w + ix).copied().unwrap_or(self.in_zp)
                        } else {
                            self.in_zp
                        };
                        if let Some(d) = dst.next() {
                            *d = v;
                        }
                    }
                }
            }
        }
        let cols: &[i8] = cols;
        let plane = ho * wo;
        let rq = self.rq.multiplier.iter().zip(self.rq.shift);
        for (((yrow, filter), &b), (&m, &sh)) in y
            .chunks_exact_mut(plane.max(1))
            .zip(self.weight.chunks_exact(taps))
            .zip(self.bias)
            .zip(rq)
        {
            for (yo, col) in yrow.iter_mut().zip(cols.chunks_exact(taps)) {
                *yo = requantize(b.wrapping_add(dot_i8(filter, col)), m, sh, self.out_zp);
            }
        }
        Ok(())
    }
}

/// An int8 → int8 activation table (ELU from one quantisation to the next), indexed by
/// `q + 128`.
#[derive(Clone, Copy, Debug)]
pub struct Table<'w>(pub &'w [i8; 256]);

impl Table<'_> {
    /// `x ← table[x + 128]` for every element.
    #[inline]
    pub fn apply(&self, xs: &mut [i8]) {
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

    /// Advances `(h, c)` by one step on `x`; `gates` is `[4H]` int16 scratch.
    ///
    /// # Errors
    /// [`ShapeError`] on a length mismatch (checked before any work).
    pub fn step(
        &self,
        x: &[i8],
        h: &mut [i8],
        c: &mut [i16],
        gates: &mut [i16],
    ) -> Result<(), ShapeError> {
        let hn = self.hidden;
        check("qlstm input", self.inputs, x.len())?;
        check("qlstm h", hn, h.len())?;
        check("qlstm c", hn, c.len())?;
        check("qlstm gates", 4 * hn, gates.len())?;
        let rows_ih = self.w_ih.chunks_exact(self.inputs.max(1));
        let rows_hh = self.w_hh.chunks_exact(hn.max(1));
        let rq_ih = self.rq_ih.multiplier.iter().zip(self.rq_ih.shift);
        let rq_hh = self.rq_hh.multiplier.iter().zip(self.rq_hh.shift);
        let h_in: &[i8] = h;
        for (((((z, wi), wh), (&bi, &bh)), (&mi, &si)), (&mh, &shh)) in gates
            .iter_mut()
            .zip(rows_ih)
            .zip(rows_hh)
            .zip(self.b_ih.iter().zip(self.b_hh))
            .zip(rq_ih)
            .zip(rq_hh)
        {
            let a = multiply_by_quantized_multiplier(bi.wrapping_add(dot_i8(wi, x)), mi, si);
            let b = multiply_by_quantized_multiplier(bh.wrapping_add(dot_i8(wh, h_in)), mh, shh);
            *z = a.saturating_add(b).clamp(-32768, 32767) as i16;
        }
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
            let cn = fc.saturating_add(ig).clamp(-32768, 32767);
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
    v.clamp(-32768, 32767) as i16
}
