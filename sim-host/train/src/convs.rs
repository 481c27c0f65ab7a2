//! An image encoder's convolution stack (each convolution followed by ELU) over a whole
//! minibatch in plain Rust, with its exact backward pass.
//!
//! Why: on the teachers' 11 × 11 height scans (8–16 channels, 4 × 4 to 9 × 9 outputs) libtorch's
//! convolutions run far below the machine's arithmetic rate — the encoder is ~10 % of an update's
//! FLOPs and ~40 % of its time, its second convolution's backward ~6 GFLOP/s
//! (docs/BENCHMARKS.md, "Where the update's time goes"). Here each sample's activations fit in
//! the L1 cache, the loops run over channels (contiguous, vectorised), and one pass per layer
//! computes the weight, bias and input gradients together.
//!
//! The forward pass is the core's: every output is `b + Σ w·x` over the taps in weight order
//! `(c, ky, kx)` with separate multiplies and adds, and ELU is [`Activation::Elu`], so the
//! features are the same bits [`ramm_core::nn::Conv2d`] and the exported policy compute (up to
//! the sign of zero). The backward pass is tested against libtorch's autograd
//! (`sim-host/train/tests/train.rs`).
//!
//! Determinism: samples are split into chunks of [`CHUNK`]; each chunk sums its gradients in
//! sample order and the chunks are added in chunk order, so the result does not depend on the
//! number of threads.
//!
//! Layout: activations are kept height × width × channels (channels innermost) per sample; the
//! flattened output and its gradient are channel-major (`[C, H, W]`, libtorch's `flatten(1)`).

use ramm_core::arch::EncoderSpec;
use ramm_core::kernels::Kernels;
use ramm_core::nn::activation::Activation;
use rayon::prelude::*;

/// Samples per parallel chunk (fixed, so that gradient sums do not depend on the thread count).
pub const CHUNK: usize = 32;

/// One convolution's shape.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct Shape {
    /// Input channels, height, width.
    c: usize,
    h: usize,
    w: usize,
    /// Output channels.
    o: usize,
    kh: usize,
    kw: usize,
    stride: usize,
    pad: usize,
    /// Output height and width.
    ho: usize,
    wo: usize,
}

impl Shape {
    fn padded(&self) -> (usize, usize) {
        (self.h + 2 * self.pad, self.w + 2 * self.pad)
    }
    fn padded_len(&self) -> usize {
        let (hp, wp) = self.padded();
        hp * wp * self.c
    }
    fn out_len(&self) -> usize {
        self.ho * self.wo * self.o
    }
    fn weight_len(&self) -> usize {
        self.o * self.c * self.kh * self.kw
    }
    /// Every weight's index in libtorch's `[O, C, kh, kw]`, in the tap layout `[C, kh, kw, O]`
    /// and in the input-gradient layout `[kh, kw, O, C]`.
    fn weight_indices(&self) -> impl Iterator<Item = (usize, usize, usize)> + '_ {
        let (o, c, kh, kw) = (self.o, self.c, self.kh, self.kw);
        (0..self.weight_len()).map(move |i| {
            let (kx, ky, ci, oi) = (i % kw, i / kw % kh, i / (kw * kh) % c, i / (kw * kh * c));
            (i, ((ci * kh + ky) * kw + kx) * o + oi, ((ky * kw + kx) * o + oi) * c + ci)
        })
    }
    /// The largest padded input and output of the layers (per-sample scratch).
    fn scratch(shapes: &[Shape]) -> (usize, usize) {
        let max_in = shapes.iter().map(Shape::padded_len).max().unwrap_or(0);
        let max_out = shapes.iter().map(Shape::out_len).max().unwrap_or(0);
        (max_in, max_out)
    }
}

/// The convolution stack of an [`EncoderSpec`] with one set of weights.
#[derive(Clone, Debug)]
pub struct ConvStack {
    shapes: Vec<Shape>,
    /// Per layer, the weights as `[C, kh, kw, O]` (filters innermost: the forward pass and the
    /// weight gradient run over output channels).
    w_taps: Vec<Vec<f32>>,
    /// Per layer, the weights as `[kh, kw, O, C]` (input channels innermost: the input gradient).
    w_back: Vec<Vec<f32>>,
    bias: Vec<Vec<f32>>,
}

/// What the backward pass needs from a forward pass: per chunk of [`CHUNK`] samples, each
/// layer's padded inputs and activated outputs.
#[derive(Debug)]
pub struct Tape {
    n: usize,
    chunks: Vec<ChunkTape>,
}

/// One chunk's part of a [`Tape`].
#[derive(Debug)]
struct ChunkTape {
    /// Per layer, `[rows, padded input]`.
    inputs: Vec<Vec<f32>>,
    /// Per layer, `[rows, output]` after ELU.
    outputs: Vec<Vec<f32>>,
}

/// Gradients of a stack's parameters in libtorch's layouts: per layer, the weights
/// `[O, C, kh, kw]` and the bias `[O]`.
#[derive(Clone, Debug, PartialEq)]
pub struct Grads {
    /// Per layer, `dL/dW`, `[O, C, kh, kw]`.
    pub weights: Vec<Vec<f32>>,
    /// Per layer, `dL/db`, `[O]`.
    pub biases: Vec<Vec<f32>>,
}

impl ConvStack {
    /// The stack of `spec` with `weights[i]` (`[O, C, kh, kw]`, libtorch's layout) and
    /// `biases[i]` for each convolution.
    ///
    /// # Panics
    /// If the counts or lengths do not match the spec.
    pub fn new(spec: &EncoderSpec, weights: &[Vec<f32>], biases: &[Vec<f32>]) -> Self {
        assert_eq!(weights.len(), spec.n_conv, "one weight tensor per convolution");
        assert_eq!(biases.len(), spec.n_conv, "one bias per convolution");
        let shapes: Vec<Shape> = (0..spec.n_conv)
            .map(|i| {
                let cs = &spec.convs[i];
                let (c, h, w) = spec.conv_in(i);
                let (ho, wo) = cs.out_dims(h, w);
                Shape {
                    c,
                    h,
                    w,
                    o: cs.out_channels,
                    kh: cs.kernel_h,
                    kw: cs.kernel_w,
                    stride: cs.stride,
                    pad: cs.padding,
                    ho,
                    wo,
                }
            })
            .collect();
        let mut w_taps = Vec::new();
        let mut w_back = Vec::new();
        for (s, w) in shapes.iter().zip(weights) {
            assert_eq!(w.len(), s.weight_len(), "weights of a convolution");
            let mut taps = vec![0.0; w.len()];
            let mut back = vec![0.0; w.len()];
            for (lib, tap, b) in s.weight_indices() {
                taps[tap] = w[lib];
                back[b] = w[lib];
            }
            w_taps.push(taps);
            w_back.push(back);
        }
        for (s, b) in shapes.iter().zip(biases) {
            assert_eq!(b.len(), s.o, "bias of a convolution");
        }
        Self { shapes, w_taps, w_back, bias: biases.to_vec() }
    }

    /// Input length per sample (`h · w`, one channel).
    pub fn input_len(&self) -> usize {
        let s = &self.shapes[0];
        s.c * s.h * s.w
    }

    /// Output length per sample (the flattened last activation).
    pub fn output_len(&self) -> usize {
        self.shapes.last().map_or(0, Shape::out_len)
    }

    /// The flattened features `[n, output_len]` of `images` (`[n, input_len]`, channel-major),
    /// and the tape for [`ConvStack::backward`] when `record`.
    ///
    /// # Panics
    /// If `images` is not a whole number of samples.
    pub fn forward(&self, images: &[f32], record: bool) -> (Vec<f32>, Option<Tape>) {
        let inl = self.input_len();
        assert_eq!(images.len() % inl.max(1), 0, "images must be whole samples");
        let (n, outl) = (images.len() / inl.max(1), self.output_len());
        let mut flat = vec![0.0f32; n * outl];
        let chunks: Vec<ChunkTape> = images
            .par_chunks(CHUNK * inl.max(1))
            .zip(flat.par_chunks_mut(CHUNK * outl.max(1)))
            .map(|(img, out)| self.forward_chunk(img, out, record))
            .collect();
        (flat, record.then_some(Tape { n, chunks }))
    }

    /// One chunk's features into `flat` and (when `record`) its tape.
    fn forward_chunk(&self, images: &[f32], flat: &mut [f32], record: bool) -> ChunkTape {
        let (inl, outl) = (self.input_len(), self.output_len());
        let rows = images.len() / inl.max(1);
        let keep = |len: usize| if record { Vec::with_capacity(rows * len) } else { Vec::new() };
        let mut tape = ChunkTape {
            inputs: self.shapes.iter().map(|s| keep(s.padded_len())).collect(),
            outputs: self.shapes.iter().map(|s| keep(s.out_len())).collect(),
        };
        let (max_in, max_out) = Shape::scratch(&self.shapes);
        let (mut xp, mut y) = (vec![0.0f32; max_in], vec![0.0f32; max_out]);
        let kernels = Kernels::detect();
        for (j, img) in images.chunks(inl).enumerate() {
            for (l, s) in self.shapes.iter().enumerate() {
                let xpl = &mut xp[..s.padded_len()];
                // Layer 0's input has one channel: channel-major and channels-innermost agree.
                // A later layer's input is the previous layer's output, still in `y`.
                let x = if l == 0 { img } else { &y[..s.c * s.h * s.w] };
                pad_into(s, x, xpl);
                let yl = &mut y[..s.out_len()];
                conv_forward(s, &self.w_taps[l], &self.bias[l], xpl, yl);
                Activation::Elu.apply_slice(kernels, yl);
                if record {
                    tape.inputs[l].extend_from_slice(xpl);
                    tape.outputs[l].extend_from_slice(yl);
                }
                if l + 1 == self.shapes.len() {
                    hwc_to_chw(s.ho, s.wo, s.o, yl, &mut flat[j * outl..(j + 1) * outl]);
                }
            }
        }
        tape
    }

    /// The parameter gradients given `d_flat`, `dL/d(features)` `[n, output_len]` of the
    /// forward pass that recorded `tape`.
    ///
    /// # Panics
    /// If `d_flat` does not match the tape.
    pub fn backward(&self, tape: &Tape, d_flat: &[f32]) -> Grads {
        let (n, outl) = (tape.n, self.output_len());
        assert_eq!(d_flat.len(), n * outl, "d_flat must be [n, output_len]");
        let layers = self.shapes.len();
        let partial: Vec<Grads> = tape
            .chunks
            .par_iter()
            .zip(d_flat.par_chunks(CHUNK * outl.max(1)))
            .map(|(t, d)| self.backward_chunk(t, d))
            .collect();
        // Chunks added in order, in f64.
        let mut w64: Vec<Vec<f64>> =
            self.shapes.iter().map(|s| vec![0.0; s.weight_len()]).collect();
        let mut b64: Vec<Vec<f64>> = self.shapes.iter().map(|s| vec![0.0; s.o]).collect();
        for g in &partial {
            for l in 0..layers {
                for (a, &v) in w64[l].iter_mut().zip(&g.weights[l]) {
                    *a += f64::from(v);
                }
                for (a, &v) in b64[l].iter_mut().zip(&g.biases[l]) {
                    *a += f64::from(v);
                }
            }
        }
        // `[C, kh, kw, O]` → libtorch's `[O, C, kh, kw]`.
        let weights = self
            .shapes
            .iter()
            .zip(&w64)
            .map(|(s, t)| {
                let mut w = vec![0.0f32; s.weight_len()];
                for (lib, tap, _) in s.weight_indices() {
                    w[lib] = t[tap] as f32;
                }
                w
            })
            .collect();
        let biases = b64.iter().map(|b| b.iter().map(|&v| v as f32).collect()).collect();
        Grads { weights, biases }
    }

    /// The gradients of one chunk, summed in sample order (weights in the `[C, kh, kw, O]` tap
    /// layout).
    fn backward_chunk(&self, tape: &ChunkTape, d_flat: &[f32]) -> Grads {
        let outl = self.output_len();
        let mut gw: Vec<Vec<f32>> = self.shapes.iter().map(|s| vec![0.0; s.weight_len()]).collect();
        let mut gb: Vec<Vec<f32>> = self.shapes.iter().map(|s| vec![0.0; s.o]).collect();
        let (max_in, max_out) = Shape::scratch(&self.shapes);
        let (mut dz, mut dx) = (vec![0.0f32; max_out], vec![0.0f32; max_in]);
        let last = self.shapes.len() - 1;
        for j in 0..d_flat.len() / outl.max(1) {
            let sl = &self.shapes[last];
            chw_to_hwc(
                sl.ho,
                sl.wo,
                sl.o,
                &d_flat[j * outl..(j + 1) * outl],
                &mut dz[..sl.out_len()],
            );
            for l in (0..=last).rev() {
                let s = &self.shapes[l];
                let y = &tape.outputs[l][j * s.out_len()..(j + 1) * s.out_len()];
                let x = &tape.inputs[l][j * s.padded_len()..(j + 1) * s.padded_len()];
                let dzl = &mut dz[..s.out_len()];
                // ELU′(z) = 1 for z > 0, else eᶻ = y + 1.
                for (d, &yv) in dzl.iter_mut().zip(y) {
                    *d *= if yv > 0.0 { 1.0 } else { yv + 1.0 };
                }
                let want_dx = l > 0;
                let dxl = &mut dx[..s.padded_len()];
                if want_dx {
                    dxl.fill(0.0);
                }
                let g = Grad { w: &mut gw[l], b: &mut gb[l], x: want_dx.then_some(dxl) };
                conv_backward(s, &self.w_back[l], x, dzl, g);
                if want_dx {
                    // The previous layer's output gradient: the unpadded part, same layout.
                    let p = &self.shapes[l - 1];
                    unpad_into(s, &dx[..s.padded_len()], &mut dz[..p.out_len()]);
                }
            }
        }
        Grads { weights: gw, biases: gb }
    }
}

/// `x` (`[H, W, C]`) into the zero-padded `[Hp, Wp, C]` buffer (a row of `x` is contiguous in
/// both, so one copy per row; one copy in all without padding).
fn pad_into(s: &Shape, x: &[f32], xp: &mut [f32]) {
    if s.pad == 0 {
        xp.copy_from_slice(&x[..xp.len()]);
        return;
    }
    let (_, wp) = s.padded();
    xp.fill(0.0);
    let run = s.w * s.c;
    for iy in 0..s.h {
        let dst = ((iy + s.pad) * wp + s.pad) * s.c;
        xp[dst..dst + run].copy_from_slice(&x[iy * run..(iy + 1) * run]);
    }
}

/// The inner `[H, W, C]` of the padded `dxp` (the input gradient without its padding).
fn unpad_into(s: &Shape, dxp: &[f32], dx: &mut [f32]) {
    let (_, wp) = s.padded();
    for iy in 0..s.h {
        let src = ((iy + s.pad) * wp + s.pad) * s.c;
        dx[iy * s.w * s.c..(iy + 1) * s.w * s.c].copy_from_slice(&dxp[src..src + s.w * s.c]);
    }
}

fn hwc_to_chw(h: usize, w: usize, c: usize, x: &[f32], y: &mut [f32]) {
    for p in 0..h * w {
        for ch in 0..c {
            y[ch * h * w + p] = x[p * c + ch];
        }
    }
}

fn chw_to_hwc(h: usize, w: usize, c: usize, x: &[f32], y: &mut [f32]) {
    for p in 0..h * w {
        for ch in 0..c {
            y[p * c + ch] = x[ch * h * w + p];
        }
    }
}

/// `y[pos, o] = b[o] + Σ_(c, ky, kx) x[·, c] · w[c, ky, kx, o]`, taps in weight order (the
/// core's order, separate multiplies and adds), one vector over the output channels per tap.
fn conv_forward(s: &Shape, w_taps: &[f32], b: &[f32], xp: &[f32], y: &mut [f32]) {
    // The AVX2 kernels check the processor themselves and decline without it.
    #[cfg(target_arch = "x86_64")]
    {
        let done = match s.o {
            8 => avx2::forward::<1>(s, w_taps, b, xp, y),
            16 => avx2::forward::<2>(s, w_taps, b, xp, y),
            32 => avx2::forward::<4>(s, w_taps, b, xp, y),
            64 => avx2::forward::<8>(s, w_taps, b, xp, y),
            _ => false,
        };
        if done {
            return;
        }
    }
    conv_forward_generic(s, w_taps, b, xp, y);
}

/// The plain loops (any channel count, every target): the reference of the AVX2 kernels.
fn conv_forward_generic(s: &Shape, w_taps: &[f32], b: &[f32], xp: &[f32], y: &mut [f32]) {
    let (_, wp) = s.padded();
    let o = s.o;
    for oy in 0..s.ho {
        for ox in 0..s.wo {
            let acc = &mut y[(oy * s.wo + ox) * o..(oy * s.wo + ox + 1) * o];
            acc.copy_from_slice(b);
            for c in 0..s.c {
                for ky in 0..s.kh {
                    let row = (oy * s.stride + ky) * wp + ox * s.stride;
                    for kx in 0..s.kw {
                        let v = xp[(row + kx) * s.c + c];
                        let wv = &w_taps[((c * s.kh + ky) * s.kw + kx) * o..][..o];
                        for (a, &wk) in acc.iter_mut().zip(wv) {
                            *a += v * wk;
                        }
                    }
                }
            }
        }
    }
}

/// Where one sample's gradients go: the chunk's weight and bias sums, and the input gradient
/// (padded layout, added to).
struct Grad<'a> {
    w: &'a mut [f32],
    b: &'a mut [f32],
    x: Option<&'a mut [f32]>,
}

/// Accumulates one sample's weight gradient `gw[c, ky, kx, o] += x · dz[pos, o]`, its bias
/// gradient, and (when asked) its input gradient `dx[·, c] += Σ_o w[o, c, ky, kx] · dz[pos, o]`.
fn conv_backward(s: &Shape, w_back: &[f32], xp: &[f32], dz: &[f32], g: Grad<'_>) {
    // The AVX2 kernels check the processor themselves and hand `g` back without it.
    #[cfg(target_arch = "x86_64")]
    let Some(g) = (match s.o {
        8 => avx2::backward::<1>(s, w_back, xp, dz, g),
        16 => avx2::backward::<2>(s, w_back, xp, dz, g),
        32 => avx2::backward::<4>(s, w_back, xp, dz, g),
        64 => avx2::backward::<8>(s, w_back, xp, dz, g),
        _ => Some(g),
    }) else {
        return;
    };
    conv_backward_generic(s, w_back, xp, dz, g);
}

/// The plain loops (any channel count, every target): the reference of the AVX2 kernels.
fn conv_backward_generic(s: &Shape, w_back: &[f32], xp: &[f32], dz: &[f32], g: Grad<'_>) {
    let (_, wp) = s.padded();
    let (o, c) = (s.o, s.c);
    let Grad { w: gw, b: gb, x: mut dx } = g;
    for oy in 0..s.ho {
        for ox in 0..s.wo {
            let d = &dz[(oy * s.wo + ox) * o..(oy * s.wo + ox + 1) * o];
            for (g, &dv) in gb.iter_mut().zip(d) {
                *g += dv;
            }
            for ky in 0..s.kh {
                let row = (oy * s.stride + ky) * wp + ox * s.stride;
                for kx in 0..s.kw {
                    let at = (row + kx) * c;
                    for (ci, &v) in xp[at..at + c].iter().enumerate() {
                        let g = &mut gw[((ci * s.kh + ky) * s.kw + kx) * o..][..o];
                        for (gk, &dv) in g.iter_mut().zip(d) {
                            *gk += v * dv;
                        }
                    }
                    if let Some(dx) = dx.as_deref_mut() {
                        let dxs = &mut dx[at..at + c];
                        let wt = &w_back[(ky * s.kw + kx) * o * c..][..o * c];
                        for (&dv, wrow) in d.iter().zip(wt.chunks_exact(c)) {
                            for (a, &wk) in dxs.iter_mut().zip(wrow) {
                                *a += dv * wk;
                            }
                        }
                    }
                }
            }
        }
    }
}

/// The AVX2 kernels for `O = 8·V` output channels: the accumulators are `V` registers.
#[cfg(target_arch = "x86_64")]
#[allow(unsafe_code)]
mod avx2 {
    use super::{Grad, Shape};
    use std::arch::x86_64::{
        __m256, _mm256_add_ps, _mm256_loadu_ps, _mm256_mul_ps, _mm256_set1_ps, _mm256_setzero_ps,
        _mm256_storeu_ps,
    };

    /// Loads `V` vectors from `src[..8·V]`.
    #[inline(always)]
    fn load<const V: usize>(src: &[f32]) -> [__m256; V] {
        let src = &src[..8 * V];
        // SAFETY: `src` holds 8·V floats (sliced above); unaligned loads; the callers are
        // compiled with AVX2 (inlined into `#[target_feature(enable = "avx2")]` functions).
        core::array::from_fn(|i| unsafe { _mm256_loadu_ps(src.as_ptr().add(8 * i)) })
    }

    /// Stores `V` vectors into `dst[..8·V]`.
    #[inline(always)]
    fn store<const V: usize>(dst: &mut [f32], v: &[__m256; V]) {
        let dst = &mut dst[..8 * V];
        for (i, x) in v.iter().enumerate() {
            // SAFETY: `dst` holds 8·V floats (sliced above); unaligned stores.
            unsafe { _mm256_storeu_ps(dst.as_mut_ptr().add(8 * i), *x) };
        }
    }

    /// [`super::conv_forward_generic`] for `O = 8·V`: the same operations in the same order per
    /// output, so the same bits. Returns false (nothing done) if the processor lacks AVX2.
    pub(super) fn forward<const V: usize>(
        s: &Shape,
        w_taps: &[f32],
        b: &[f32],
        xp: &[f32],
        y: &mut [f32],
    ) -> bool {
        if !ramm_core::kernels::Kernels::detect().avx2() {
            return false;
        }
        // SAFETY: AVX2 is present (checked above).
        unsafe { forward_avx2::<V>(s, w_taps, b, xp, y) };
        true
    }

    #[target_feature(enable = "avx2")]
    fn forward_avx2<const V: usize>(
        s: &Shape,
        w_taps: &[f32],
        b: &[f32],
        xp: &[f32],
        y: &mut [f32],
    ) {
        assert_eq!(s.o, 8 * V);
        // Four output pixels at a time share each weight load and give the adds 4·V
        // independent chains (one pixel's V chains would wait on the adds' latency).
        for oy in 0..s.ho {
            let mut ox = 0;
            while ox + 4 <= s.wo {
                pixels::<V, 4>(s, w_taps, b, xp, y, oy, ox);
                ox += 4;
            }
            while ox < s.wo {
                pixels::<V, 1>(s, w_taps, b, xp, y, oy, ox);
                ox += 1;
            }
        }
    }

    /// Outputs `(oy, ox..ox + P)`: per pixel the bias, then every tap in weight order.
    #[inline]
    #[target_feature(enable = "avx2")]
    fn pixels<const V: usize, const P: usize>(
        s: &Shape,
        w_taps: &[f32],
        b: &[f32],
        xp: &[f32],
        y: &mut [f32],
        oy: usize,
        ox: usize,
    ) {
        let o = 8 * V;
        let (_, wp) = s.padded();
        let bias = load::<V>(b);
        let mut acc = [bias; P];
        for c in 0..s.c {
            for ky in 0..s.kh {
                let row = (oy * s.stride + ky) * wp + ox * s.stride;
                for kx in 0..s.kw {
                    let t = (c * s.kh + ky) * s.kw + kx;
                    let w = load::<V>(&w_taps[t * o..]);
                    for (q, a) in acc.iter_mut().enumerate() {
                        let v = _mm256_set1_ps(xp[(row + q * s.stride + kx) * s.c + c]);
                        for i in 0..V {
                            a[i] = _mm256_add_ps(a[i], _mm256_mul_ps(v, w[i]));
                        }
                    }
                }
            }
        }
        for (q, a) in acc.iter().enumerate() {
            store(&mut y[(oy * s.wo + ox + q) * o..], a);
        }
    }

    /// [`super::conv_backward_generic`] for `O = 8·V` (the same sums in another order). Hands
    /// `g` back (nothing done) if the processor lacks AVX2 or the output has more than
    /// [`MAX_PIXELS`] pixels.
    pub(super) fn backward<'a, const V: usize>(
        s: &Shape,
        w_back: &[f32],
        xp: &[f32],
        dz: &[f32],
        g: Grad<'a>,
    ) -> Option<Grad<'a>> {
        if !ramm_core::kernels::Kernels::detect().avx2() || s.ho * s.wo > MAX_PIXELS {
            return Some(g);
        }
        // SAFETY: AVX2 is present (checked above).
        unsafe { backward_avx2::<V>(s, w_back, xp, dz, g) };
        None
    }

    /// Most output pixels [`backward`] takes (its table of their input offsets is on the stack).
    pub(super) const MAX_PIXELS: usize = 1024;

    #[target_feature(enable = "avx2")]
    fn backward_avx2<const V: usize>(
        s: &Shape,
        w_back: &[f32],
        xp: &[f32],
        dz: &[f32],
        g: Grad<'_>,
    ) {
        let o = 8 * V;
        assert_eq!(s.o, o);
        let np = s.ho * s.wo;
        assert!(np <= MAX_PIXELS);
        let (_, wp) = s.padded();
        let c = s.c;
        let dz = &dz[..np * o];
        // Each output pixel's first input element in the padded input.
        let mut offs = [0usize; MAX_PIXELS];
        for (p, off) in offs.iter_mut().take(np).enumerate() {
            let (oy, ox) = (p / s.wo, p % s.wo);
            *off = (oy * s.stride * wp + ox * s.stride) * c;
        }
        let offs = &offs[..np];
        let Grad { w: gw, b: gb, x: dx } = g;

        // Bias: the sum over pixels.
        let mut bsum = [_mm256_setzero_ps(); V];
        for p in 0..np {
            let d = load::<V>(&dz[p * o..]);
            for i in 0..V {
                bsum[i] = _mm256_add_ps(bsum[i], d[i]);
            }
        }
        let mut b = load::<V>(gb);
        for i in 0..V {
            b[i] = _mm256_add_ps(b[i], bsum[i]);
        }
        store(gb, &b);

        // Weights: per tap, the sum over pixels in registers (two partial sums, even and odd
        // pixels), then one update of the tap's row.
        for ci in 0..c {
            for ky in 0..s.kh {
                for kx in 0..s.kw {
                    let tap = (ky * wp + kx) * c + ci;
                    let (mut a0, mut a1) = ([_mm256_setzero_ps(); V], [_mm256_setzero_ps(); V]);
                    let mut p = 0;
                    while p + 2 <= np {
                        let (x0, x1) = (
                            _mm256_set1_ps(xp[offs[p] + tap]),
                            _mm256_set1_ps(xp[offs[p + 1] + tap]),
                        );
                        let (d0, d1) = (load::<V>(&dz[p * o..]), load::<V>(&dz[(p + 1) * o..]));
                        for i in 0..V {
                            a0[i] = _mm256_add_ps(a0[i], _mm256_mul_ps(x0, d0[i]));
                            a1[i] = _mm256_add_ps(a1[i], _mm256_mul_ps(x1, d1[i]));
                        }
                        p += 2;
                    }
                    if p < np {
                        let x0 = _mm256_set1_ps(xp[offs[p] + tap]);
                        let d0 = load::<V>(&dz[p * o..]);
                        for i in 0..V {
                            a0[i] = _mm256_add_ps(a0[i], _mm256_mul_ps(x0, d0[i]));
                        }
                    }
                    let t = (ci * s.kh + ky) * s.kw + kx;
                    let row = &mut gw[t * o..t * o + o];
                    let mut cur = load::<V>(row);
                    for i in 0..V {
                        cur[i] = _mm256_add_ps(cur[i], _mm256_add_ps(a0[i], a1[i]));
                    }
                    store(row, &cur);
                }
            }
        }

        // Input: per pixel and tap, `dx[·, c] += Σ_o w[o, c] · dz[o]`, four partial sums over
        // the output channels so that the adds do not wait on each other.
        let Some(dx) = dx else { return };
        for p in 0..np {
            let dzp = &dz[p * o..p * o + o];
            for ky in 0..s.kh {
                for kx in 0..s.kw {
                    let at = offs[p] + (ky * wp + kx) * c;
                    let dxs = &mut dx[at..at + c];
                    let wt = &w_back[(ky * s.kw + kx) * o * c..][..o * c];
                    if !c.is_multiple_of(8) {
                        for (&dv, wrow) in dzp.iter().zip(wt.chunks_exact(c)) {
                            for (a, &wk) in dxs.iter_mut().zip(wrow) {
                                *a += dv * wk;
                            }
                        }
                        continue;
                    }
                    for j in (0..c).step_by(8) {
                        let mut acc = [_mm256_setzero_ps(); 4];
                        for q in (0..o).step_by(4) {
                            for (k, a) in acc.iter_mut().enumerate() {
                                let w = load::<1>(&wt[(q + k) * c + j..])[0];
                                *a =
                                    _mm256_add_ps(*a, _mm256_mul_ps(_mm256_set1_ps(dzp[q + k]), w));
                            }
                        }
                        let sum = _mm256_add_ps(
                            _mm256_add_ps(acc[0], acc[1]),
                            _mm256_add_ps(acc[2], acc[3]),
                        );
                        let d0 = load::<1>(&dxs[j..])[0];
                        store(&mut dxs[j..], &[_mm256_add_ps(d0, sum)]);
                    }
                }
            }
        }
    }
}
