//! Naive integer kernels: the oracle for the layers of [`super`].
//!
//! Direct loops over the definitions (no im2col, no blocking), with the same arithmetic
//! primitives ([`super::requantize`], [`super::lut`]). The optimised layers must equal these
//! exactly, element for element (`core/tests/quant.rs`).

use super::{CellParams, cell_to_q3_12};
use super::{lut, multiply_wide, requantize, rounding_divide_by_pot};
use crate::arch::{Chw, ConvSpec};

fn at<T: Copy + Default>(xs: &[T], i: usize) -> T {
    xs.get(i).copied().unwrap_or_default()
}

/// `y[o] = clamp(zp + M_o(b[o] + Σ_i W[o, i]·x[i]))`.
#[allow(clippy::too_many_arguments)]
pub fn linear(
    w: &[i8],
    b: &[i32],
    mult: &[i32],
    shift: &[i32],
    x: &[i8],
    out_zp: i32,
    y: &mut [i8],
) {
    let n = x.len();
    for (o, yo) in y.iter_mut().enumerate() {
        let mut acc = at(b, o);
        for (i, &xi) in x.iter().enumerate() {
            acc = acc.wrapping_add(i32::from(at(w, o * n + i)) * i32::from(xi));
        }
        *yo = requantize(acc, at(mult, o), at(shift, o), out_zp);
    }
}

/// Direct convolution of `x [c, h, w]` with `W [out, c, kh, kw]`; taps outside the input read
/// `in_zp`.
#[allow(clippy::too_many_arguments)]
pub fn conv2d(
    w: &[i8],
    b: &[i32],
    mult: &[i32],
    shift: &[i32],
    spec: ConvSpec,
    input: Chw,
    x: &[i8],
    in_zp: i8,
    out_zp: i32,
    y: &mut [i8],
) {
    let (c, h, wd) = input;
    let (ho, wo) = spec.out_dims(h, wd);
    let (kh, kw, s, p) = (spec.kernel_h, spec.kernel_w, spec.stride, spec.padding);
    for oc in 0..spec.out_channels {
        for oy in 0..ho {
            for ox in 0..wo {
                let mut acc = at(b, oc);
                for ic in 0..c {
                    for ky in 0..kh {
                        for kx in 0..kw {
                            let iy = (oy * s + ky) as isize - p as isize;
                            let ix = (ox * s + kx) as isize - p as isize;
                            let inside =
                                iy >= 0 && ix >= 0 && (iy as usize) < h && (ix as usize) < wd;
                            let v = if inside {
                                at(x, (ic * h + iy as usize) * wd + ix as usize)
                            } else {
                                in_zp
                            };
                            let wv = at(w, ((oc * c + ic) * kh + ky) * kw + kx);
                            acc = acc.wrapping_add(i32::from(wv) * i32::from(v));
                        }
                    }
                }
                if let Some(yo) = y.get_mut((oc * ho + oy) * wo + ox) {
                    *yo = requantize(acc, at(mult, oc), at(shift, oc), out_zp);
                }
            }
        }
    }
}

/// `x ← table[x + 128]`.
pub fn table(t: &[i8; 256], xs: &mut [i8]) {
    for x in xs {
        *x = at(t, (i32::from(*x) + 128) as usize);
    }
}

/// One LSTM step, written out gate by gate (see [`super::QLstm`] for the equations).
#[allow(clippy::too_many_arguments)]
pub fn lstm(
    w_ih: &[i8],
    w_hh: &[i8],
    b_ih: &[i32],
    b_hh: &[i32],
    rq_ih: (&[i32], &[i32]),
    rq_hh: (&[i32], &[i32]),
    cell: CellParams,
    x: &[i8],
    h: &mut [i8],
    c: &mut [i16],
) {
    let hn = h.len();
    let n = x.len();
    let gate = |r: usize, h: &[i8]| -> i16 {
        let mut a = at(b_ih, r);
        for (i, &xi) in x.iter().enumerate() {
            a = a.wrapping_add(i32::from(at(w_ih, r * n + i)) * i32::from(xi));
        }
        let mut b = at(b_hh, r);
        for (j, &hj) in h.iter().enumerate() {
            b = b.wrapping_add(i32::from(at(w_hh, r * hn + j)) * i32::from(hj));
        }
        let a = multiply_wide(a, at(rq_ih.0, r), at(rq_ih.1, r));
        let b = multiply_wide(b, at(rq_hh.0, r), at(rq_hh.1, r));
        (a + b).clamp(-32768, 32767) as i16
    };
    let mut new_h = [0i8; 1024];
    for j in 0..hn.min(new_h.len()) {
        let i = i32::from(lut::sigmoid(gate(j, h)));
        let f = i32::from(lut::sigmoid(gate(hn + j, h)));
        let g = i32::from(lut::tanh(gate(2 * hn + j, h)));
        let o = i32::from(lut::sigmoid(gate(3 * hn + j, h)));
        let cj = i32::from(at(c, j));
        let cn = rounding_divide_by_pot(f * cj, 15)
            .saturating_add(rounding_divide_by_pot(i * g, 30 - cell.cell_frac))
            .clamp(-32768, 32767);
        if let Some(cc) = c.get_mut(j) {
            *cc = cn as i16;
        }
        let oh = o * i32::from(lut::tanh(cell_to_q3_12(cn, cell.cell_frac)));
        if let Some(nh) = new_h.get_mut(j) {
            *nh = requantize(oh, cell.h_multiplier, cell.h_shift, cell.h_zp);
        }
    }
    for (hj, &v) in h.iter_mut().zip(new_h.iter()) {
        *hj = v;
    }
}
