//! Naive reference kernels: the textbook loops, sequential left-to-right sums, `libm`
//! transcendental functions. They define what the optimised layers compute; they are slow on
//! purpose and used only by tests and benchmarks.
//!
//! Shapes are those of the optimised layers; the functions assume correct lengths and stop at the
//! shorter slice otherwise (they never panic).

use crate::arch::{Chw, ConvSpec};

fn at(xs: &[f32], i: usize) -> f32 {
    xs.get(i).copied().unwrap_or(0.0)
}

fn put(xs: &mut [f32], i: usize, v: f32) {
    if let Some(x) = xs.get_mut(i) {
        *x = v;
    }
}

/// `y = W x + b`, `W [out, in]`.
pub fn linear(weight: &[f32], bias: &[f32], x: &[f32], y: &mut [f32]) {
    let n = x.len();
    for o in 0..y.len() {
        let mut acc = at(bias, o);
        for i in 0..n {
            acc += at(weight, o * n + i) * at(x, i);
        }
        put(y, o, acc);
    }
}

/// Direct convolution, `W [out, in, kh, kw]`, CHW tensors, zero padding.
pub fn conv2d(weight: &[f32], bias: &[f32], spec: ConvSpec, input: Chw, x: &[f32], y: &mut [f32]) {
    let (c, h, w) = input;
    let (ho, wo) = spec.out_dims(h, w);
    let (kh, kw) = (spec.kernel_h, spec.kernel_w);
    for oc in 0..spec.out_channels {
        for oy in 0..ho {
            for ox in 0..wo {
                let mut acc = at(bias, oc);
                for ic in 0..c {
                    for ky in 0..kh {
                        for kx in 0..kw {
                            let iy = (oy * spec.stride + ky) as isize - spec.padding as isize;
                            let ix = (ox * spec.stride + kx) as isize - spec.padding as isize;
                            if iy < 0 || ix < 0 || iy as usize >= h || ix as usize >= w {
                                continue;
                            }
                            let xv = at(x, (ic * h + iy as usize) * w + ix as usize);
                            let wv = at(weight, ((oc * c + ic) * kh + ky) * kw + kx);
                            acc += xv * wv;
                        }
                    }
                }
                put(y, (oc * ho + oy) * wo + ox, acc);
            }
        }
    }
}

fn sigmoid(x: f32) -> f32 {
    1.0 / (1.0 + libm::expf(-x))
}

/// One LSTM step with unfolded PyTorch biases; gates i, f, g, o.
#[allow(clippy::too_many_arguments)]
pub fn lstm(
    w_ih: &[f32],
    w_hh: &[f32],
    b_ih: &[f32],
    b_hh: &[f32],
    x: &[f32],
    h: &mut [f32],
    c: &mut [f32],
) {
    let hn = h.len();
    let n = x.len();
    let mut z = [0.0f32; 4096];
    for r in 0..(4 * hn).min(z.len()) {
        let mut acc = at(b_ih, r) + at(b_hh, r);
        for i in 0..n {
            acc += at(w_ih, r * n + i) * at(x, i);
        }
        for j in 0..hn {
            acc += at(w_hh, r * hn + j) * at(h, j);
        }
        put(&mut z, r, acc);
    }
    for j in 0..hn {
        let i = sigmoid(at(&z, j));
        let f = sigmoid(at(&z, hn + j));
        let g = libm::tanhf(at(&z, 2 * hn + j));
        let o = sigmoid(at(&z, 3 * hn + j));
        let cn = f * at(c, j) + i * g;
        put(c, j, cn);
        put(h, j, o * libm::tanhf(cn));
    }
}

/// ELU (α = 1) with `libm::expm1f`.
pub fn elu(xs: &mut [f32]) {
    for x in xs {
        if *x <= 0.0 {
            *x = libm::expm1f(*x);
        }
    }
}
