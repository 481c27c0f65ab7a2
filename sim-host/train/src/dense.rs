//! The DPPO critic's value loss and its exact gradient over a whole minibatch in plain Rust:
//! the height-scan encoder ([`ConvStack`] and its fc layer), the normalised state, the MLP
//! (linear, ELU), the quantile output, the quantile-L1 loss against the sorted SR(λ) targets
//! ([`SortedTargets`]) and the backward pass through all of it, with every matrix product a
//! [`matmul`] (the `matrixmultiply` crate's kernels).
//!
//! Why: the critic is 57 % of an update's multiply-accumulates and about 60 % of its time in
//! libtorch (docs/BENCHMARKS.md, "Training"). libtorch's sgemm is MKL's, whose kernels on AMD
//! processors are AVX2 ones whatever the processor has; `matrixmultiply` picks its kernel at run
//! time (AVX-512, FMA/AVX2, SSE2 or plain code), and one pass here writes each activation and
//! each gradient once, where libtorch's graph also keeps its own copies for autograd.
//!
//! The maths is the libtorch critic's ([`super::model::Critic::forward`] followed by
//! [`SortedTargets::loss`]); the rounding is not (another summation order in the products, the
//! core's ELU). Tested against libtorch's autograd, loss and every gradient
//! (`sim-host/train/tests/fused_critic.rs`).
//!
//! Determinism: every product's element is one kernel's sum over `k` in a fixed order (the
//! output rows are split between threads, never the sums), and the bias gradients are column
//! sums in row order, so the result does not depend on the number of threads.

use super::convs::{ConvStack, Grads};
use super::loss::SortedTargets;
use ramm_core::kernels::Kernels;
use ramm_core::nn::activation::Activation;
use rayon::prelude::*;

/// `c = a · b`, or `c += a · b` when `accumulate`: `a` is `[m, k]` row-major (`[k, m]` when
/// `a_t`: the product then reads its transpose), `b` is `[k, n]` (`[n, k]` when `b_t`), `c` is
/// `[m, n]`. The rows of `c` are split into one block per thread, each computed by one kernel
/// call; the kernel sums each element over `k` in the same order whatever the block's rows, so
/// the result does not depend on the number of threads (tested).
///
/// # Panics
/// If a slice's length does not match its shape.
#[allow(clippy::too_many_arguments)]
pub fn matmul(
    (m, k, n): (usize, usize, usize),
    a: &[f32],
    a_t: bool,
    b: &[f32],
    b_t: bool,
    c: &mut [f32],
    accumulate: bool,
) {
    assert_eq!(a.len(), m * k, "a must be m × k");
    assert_eq!(b.len(), k * n, "b must be k × n");
    assert_eq!(c.len(), m * n, "c must be m × n");
    if m == 0 || n == 0 {
        return;
    }
    // Element (i, p) of `a` is at i·rsa + p·csa; (p, j) of `b` at p·rsb + j·csb.
    let (rsa, csa) = if a_t { (1, m) } else { (k, 1) };
    let (rsb, csb) = if b_t { (1, k) } else { (n, 1) };
    let beta = if accumulate { 1.0 } else { 0.0 };
    // Each call packs all of `b` again: one block per thread keeps that to once per thread.
    let block_rows = m.div_ceil(rayon::current_num_threads().max(1));
    c.par_chunks_mut(block_rows * n).enumerate().for_each(|(block, cb)| {
        let r0 = block * block_rows;
        let rows = cb.len() / n;
        // SAFETY: rows r0..r0 + rows of `a` (elements r0·rsa + p·csa, p < k) lie inside `a`
        // (its length is m·k, checked above, and r0 + rows ≤ m); every element of `b` read is
        // p·rsb + j·csb < k·n; `cb` is this block's rows × n, row-major. With β = 0 the kernel
        // does not read `cb`.
        #[allow(unsafe_code)]
        unsafe {
            matrixmultiply::sgemm(
                rows,
                k,
                n,
                1.0,
                a.as_ptr().add(r0 * rsa),
                rsa as isize,
                csa as isize,
                b.as_ptr(),
                rsb as isize,
                csb as isize,
                beta,
                cb.as_mut_ptr(),
                n as isize,
                1,
            );
        }
    });
}

/// Column sums of `x` (`[rows, n]`), each in row order in f64 (blocks of columns in parallel).
fn column_sums(x: &[f32], n: usize) -> Vec<f32> {
    const COLS: usize = 16;
    let mut out = vec![0.0f32; n];
    out.par_chunks_mut(COLS).enumerate().for_each(|(block, o)| {
        let c0 = block * COLS;
        let mut acc = [0.0f64; COLS];
        for row in x.chunks_exact(n.max(1)) {
            for (a, &v) in acc.iter_mut().zip(&row[c0..c0 + o.len()]) {
                *a += f64::from(v);
            }
        }
        for (o, a) in o.iter_mut().zip(acc) {
            *o = a as f32;
        }
    });
    out
}

/// `d *= ELU′(z)` given `h = ELU(z)`: 1 where `h > 0`, else `eᶻ = h + 1`.
fn elu_backward(d: &mut [f32], h: &[f32]) {
    d.par_chunks_mut(4096).zip(h.par_chunks(4096)).for_each(|(d, h)| {
        for (dv, &hv) in d.iter_mut().zip(h) {
            *dv *= if hv > 0.0 { 1.0 } else { hv + 1.0 };
        }
    });
}

/// `ELU(x)` in place, in parallel blocks.
fn elu(x: &mut [f32]) {
    let kernels = Kernels::detect();
    x.par_chunks_mut(4096).for_each(|x| Activation::Elu.apply_slice(kernels, x));
}

/// One linear layer, libtorch's layout: `w` `[out, in]`, `b` `[out]`.
#[derive(Clone, Debug)]
pub struct Dense {
    /// Weights `[out, in]`.
    pub w: Vec<f32>,
    /// Biases `[out]`.
    pub b: Vec<f32>,
    /// Input width.
    pub inp: usize,
    /// Output width.
    pub out: usize,
}

impl Dense {
    /// `x` `[rows, in]` → `x · wᵀ + b` `[rows, out]`.
    fn forward(&self, x: &[f32]) -> Vec<f32> {
        let rows = x.len() / self.inp.max(1);
        let mut y: Vec<f32> = Vec::with_capacity(rows * self.out);
        for _ in 0..rows {
            y.extend_from_slice(&self.b);
        }
        matmul((rows, self.inp, self.out), x, false, &self.w, true, &mut y, true);
        y
    }

    /// Given `dy` `[rows, out]` and the input `x`: `(dL/dw, dL/db)` and, when `want_dx`,
    /// `dL/dx = dy · w`.
    fn backward(&self, x: &[f32], dy: &[f32], want_dx: bool) -> (DenseGrad, Option<Vec<f32>>) {
        let rows = dy.len() / self.out.max(1);
        let mut w = vec![0.0f32; self.out * self.inp];
        matmul((self.out, rows, self.inp), dy, true, x, false, &mut w, false);
        let b = column_sums(dy, self.out);
        let dx = want_dx.then(|| {
            let mut dx = vec![0.0f32; rows * self.inp];
            matmul((rows, self.out, self.inp), dy, false, &self.w, false, &mut dx, false);
            dx
        });
        (DenseGrad { w, b }, dx)
    }
}

/// A [`Dense`] layer's gradients, same layouts.
#[derive(Clone, Debug, PartialEq)]
pub struct DenseGrad {
    /// `dL/dw`, `[out, in]`.
    pub w: Vec<f32>,
    /// `dL/db`, `[out]`.
    pub b: Vec<f32>,
}

/// A snapshot of the critic's weights and normaliser, for one minibatch.
#[derive(Debug)]
pub struct FusedCritic {
    /// The encoder's convolutions.
    pub convs: ConvStack,
    /// The encoder's fc layer (ELU after it).
    pub fc: Dense,
    /// The MLP's hidden layers (ELU after each).
    pub hidden: Vec<Dense>,
    /// The output layer (the quantiles).
    pub out: Dense,
    /// The state normaliser's mean.
    pub mean: Vec<f32>,
    /// `std + ε` of the state normaliser.
    pub std_eps: Vec<f32>,
    /// Whether β is an input (the MLP's last input column).
    pub beta_input: bool,
}

/// What a forward pass keeps for its backward pass.
#[derive(Debug)]
pub struct CriticTape {
    conv: super::convs::Tape,
    flat: Vec<f32>,
    /// The MLP's input `[encoded scan | state | β]`.
    x0: Vec<f32>,
    /// The encoder fc's output (after ELU).
    enc: Vec<f32>,
    /// Each hidden layer's output (after ELU).
    hidden: Vec<Vec<f32>>,
    /// `dL/d(quantiles)`.
    d_out: Vec<f32>,
}

/// The critic's gradients, one entry per layer.
#[derive(Debug)]
pub struct CriticGrads {
    /// The convolutions (libtorch's layouts).
    pub convs: Grads,
    /// The encoder's fc layer.
    pub fc: DenseGrad,
    /// The hidden layers.
    pub hidden: Vec<DenseGrad>,
    /// The output layer.
    pub out: DenseGrad,
}

impl FusedCritic {
    /// Width of an observation: the state, then the scan.
    fn obs_len(&self) -> usize {
        self.mean.len() + self.convs.input_len()
    }

    /// The quantiles `[rows, N]` of `obs` (`[rows, state | scan]`) with `betas` (one per row,
    /// for a critic that takes β), and, when `record`, what the backward pass needs.
    ///
    /// # Panics
    /// If `obs` is not whole observations or `betas` does not match the critic.
    pub fn forward(&self, obs: &[f32], betas: Option<&[f32]>) -> (Vec<f32>, CriticTape) {
        let (s, w) = (self.mean.len(), self.obs_len());
        assert_eq!(obs.len() % w.max(1), 0, "obs must be whole observations");
        let rows = obs.len() / w.max(1);
        assert_eq!(
            betas.is_some(),
            self.beta_input,
            "betas must be given to a critic that takes β"
        );
        let scan: Vec<f32> = obs.chunks_exact(w).flat_map(|o| o[s..].iter().copied()).collect();
        let (flat, conv) = self.convs.forward(&scan, true);
        let conv = conv.expect("a recorded forward pass has a tape");
        let mut enc = self.fc.forward(&flat);
        elu(&mut enc);
        let width = self.hidden.first().map_or(self.out.inp, |l| l.inp);
        let e = self.fc.out;
        let mut x0 = vec![0.0f32; rows * width];
        for (r, x) in x0.chunks_exact_mut(width).enumerate() {
            x[..e].copy_from_slice(&enc[r * e..(r + 1) * e]);
            let state = &obs[r * w..r * w + s];
            for ((v, &o), (&m, &sd)) in
                x[e..e + s].iter_mut().zip(state).zip(self.mean.iter().zip(&self.std_eps))
            {
                *v = (o - m) / sd;
            }
            if let Some(b) = betas {
                x[e + s] = b[r];
            }
        }
        let mut hidden: Vec<Vec<f32>> = Vec::with_capacity(self.hidden.len());
        for (i, layer) in self.hidden.iter().enumerate() {
            let mut h = layer.forward(if i == 0 { &x0 } else { &hidden[i - 1] });
            elu(&mut h);
            hidden.push(h);
        }
        let q = self.out.forward(hidden.last().map_or(&x0[..], |h| &h[..]));
        (q, CriticTape { conv, flat, x0, enc, hidden, d_out: Vec::new() })
    }

    /// The forward pass and the quantile-L1 loss against the target rows `rows` (one per
    /// observation): the loss, and the tape whose backward gives `scale ·` its gradients.
    pub fn loss(
        &self,
        obs: &[f32],
        betas: Option<&[f32]>,
        targets: &SortedTargets,
        rows: &[i64],
    ) -> (f64, CriticTape) {
        let (q, mut tape) = self.forward(obs, betas);
        let (loss, d_out) = targets.loss_and_grad(&q, rows);
        tape.d_out = d_out;
        (loss, tape)
    }

    /// The gradients of `scale ·` the loss of [`FusedCritic::loss`].
    pub fn backward(&self, tape: &CriticTape, scale: f32) -> CriticGrads {
        let mut d: Vec<f32> = tape.d_out.par_iter().map(|&g| g * scale).collect();
        let top = tape.hidden.last().map_or(&tape.x0[..], |h| &h[..]);
        let (out, mut dx) = self.out.backward(top, &d, true);
        let mut hidden = Vec::with_capacity(self.hidden.len());
        for i in (0..self.hidden.len()).rev() {
            d = dx.take().expect("a gradient below");
            elu_backward(&mut d, &tape.hidden[i]);
            let input = if i == 0 { &tape.x0 } else { &tape.hidden[i - 1] };
            let (g, below) = self.hidden[i].backward(input, &d, true);
            hidden.push(g);
            dx = below;
        }
        hidden.reverse();
        // dL/d(encoded scan): the first `fc.out` columns of dL/dx0.
        let dx0 = dx.expect("a gradient of the MLP's input");
        let (e, width) = (self.fc.out, self.hidden.first().map_or(self.out.inp, |l| l.inp));
        let mut d_enc: Vec<f32> = dx0.chunks_exact(width).flat_map(|r| r[..e].to_vec()).collect();
        elu_backward(&mut d_enc, &tape.enc);
        let (fc, d_flat) = self.fc.backward(&tape.flat, &d_enc, true);
        let convs = self.convs.backward(&tape.conv, &d_flat.expect("dL/d(features)"));
        CriticGrads { convs, fc, hidden, out }
    }
}
