//! The losses and distribution maths of PPO and DPPO in libtorch, each the tensor form of a
//! reference in [`crate::algo`] (tested against it).

use super::ppo::to_vec;
use rayon::prelude::*;
use tch::{Kind, Tensor};

const LN_2PI: f64 = 1.837_877_066_409_345_5;

/// τ̂ midpoints `(2i + 1) / 2N` as a `[N]` tensor.
pub fn tau_hat(n: i64) -> Tensor {
    (Tensor::arange(n, (Kind::Float, tch::Device::Cpu)) * 2.0 + 1.0) / (2 * n) as f64
}

/// The number of `sorted` values below `x` (`sorted.partition_point(|&t| t < x)`), found by
/// galloping outwards from `hint`: O(log d) comparisons where `d` is the distance from `hint`
/// to the answer. `x` NaN gives 0, as `partition_point` does (no `t < NaN`).
pub fn partition_from(sorted: &[f32], x: f32, hint: usize) -> usize {
    let n = sorted.len();
    let hint = hint.min(n);
    let below = |i: usize| sorted[i] < x;
    if hint < n && below(hint) {
        // The answer is above `hint`: double the step until an element is not below `x`.
        let (mut lo, mut step) = (hint + 1, 1);
        while lo + step <= n && below(lo + step - 1) {
            lo += step;
            step *= 2;
        }
        let hi = (lo + step).min(n);
        lo + sorted[lo..hi].partition_point(|&t| t < x)
    } else {
        // The answer is at or below `hint`.
        let (mut hi, mut step) = (hint, 1);
        while hi >= step && !below(hi - step) {
            hi -= step;
            step *= 2;
        }
        let lo = hi.saturating_sub(step);
        lo + sorted[lo..hi].partition_point(|&t| t < x)
    }
}

/// Quantile-L1 loss (docs/reference/rl-spec.md §1.3) in O(B·N log N): the mean over all `B·N·N`
/// pairs of `ρ_τ̂ᵢ(target_j − pred_i)`. Per sample, with the targets sorted, `k` of them below θᵢ
/// and prefix sums `S_<`, `S_≥`: `Σⱼ ρ = τ̂ (S_≥ − (N − k) θ) + (1 − τ̂)(k θ − S_<)`. `k` and the
/// sums are constants of the targets, so the gradient is exact (`(1 − τ̂) k − τ̂ (N − k)`, over
/// `B·N·N`). `pred` `[B, N]` carries the gradient; `target` `[B, N]` does not.
pub fn quantile_l1(pred: &Tensor, target: &Tensor) -> Tensor {
    let (sorted, prefix) = sort_targets(target);
    quantile_l1_sorted(pred, &sorted, &prefix)
}

/// Targets `[B, N]` sorted per row, and their prefix sums `[B, N + 1]` (leading 0): what
/// [`quantile_l1_sorted`] needs. The targets are fixed for a whole update, so the trainer sorts
/// them once per iteration.
pub fn sort_targets(target: &Tensor) -> (Tensor, Tensor) {
    let b = target.size()[0];
    let (sorted, _) = target.detach().sort(-1, false);
    let zeros = Tensor::zeros([b, 1], (Kind::Float, target.device()));
    let prefix = Tensor::cat(&[zeros, sorted.cumsum(-1, Kind::Float)], 1);
    (sorted, prefix)
}

/// [`quantile_l1`] over pre-sorted targets ([`sort_targets`]).
pub fn quantile_l1_sorted(pred: &Tensor, sorted: &Tensor, prefix: &Tensor) -> Tensor {
    let (b, n) = pred.size2().unwrap_or((0, 0));
    let k = pred.detach().contiguous().searchsorted(sorted, false, false, "left", None::<Tensor>);
    let below = prefix.gather(1, &k, false);
    let total = prefix.narrow(1, n, 1);
    let kf = k.to_kind(Kind::Float);
    let tau = tau_hat(n).to_device(pred.device());
    let above_count = -&kf + n as f64;
    let l = &tau * (&total - &below - &above_count * pred) + (-&tau + 1.0) * (&kf * pred - &below);
    l.sum(Kind::Float) / (b * n * n) as f64
}

/// A rollout's quantile targets, sorted per row with their prefix sums, as plain memory: the
/// trainer's quantile-L1 loss ([`SortedTargets::loss`]) reads them once per minibatch row.
#[derive(Debug)]
pub struct SortedTargets {
    n: usize,
    sorted: Vec<f32>,
    prefix: Vec<f32>,
}

impl SortedTargets {
    /// The targets `[B, N]`, sorted and summed by libtorch ([`sort_targets`]).
    pub fn new(target: &Tensor) -> Self {
        let n = target.size().get(1).copied().unwrap_or(0) as usize;
        let (sorted, prefix) = sort_targets(target);
        Self { n, sorted: to_vec(&sorted), prefix: to_vec(&prefix) }
    }

    /// [`quantile_l1_sorted`] of `pred` `[b, N]` against the target rows `rows` (`b` of them),
    /// computed in one pass: per prediction, a binary search for `k` (targets below it), the
    /// loss term from the prefix sums and its exact gradient `((1 − τ̂) k − τ̂ (N − k)) / (b·N·N)`.
    /// The returned scalar has the loss as its value and that gradient with respect to `pred`
    /// (`pred · g − sg(pred · g) + L`): libtorch's form reads and writes `[b, N]` tensors about
    /// ten times (searchsorted, gather, the arithmetic, and the same again backwards); this reads
    /// `pred` once and writes the gradient once.
    ///
    /// # Panics
    /// If `pred` is not `[rows.len(), N]` or a row is out of range.
    pub fn loss(&self, pred: &Tensor, rows: &[i64]) -> Tensor {
        let n = self.n;
        let b = rows.len();
        assert_eq!(pred.size(), [b as i64, n as i64], "pred must be [rows, N]");
        let (loss, grad) = self.loss_and_grad(&to_vec(pred), rows);
        let g = Tensor::from_slice(&grad).view([b as i64, n as i64]);
        let linear = (pred * g).sum(Kind::Float);
        &linear - linear.detach() + loss
    }

    /// The loss of predictions `pred` (`[rows.len(), N]`, row-major) against the target rows
    /// `rows`, and its gradient with respect to `pred` (same layout): the arithmetic of
    /// [`SortedTargets::loss`] on plain memory.
    ///
    /// # Panics
    /// If `pred` is not `rows.len() · N` long or a row is out of range.
    pub fn loss_and_grad(&self, pred: &[f32], rows: &[i64]) -> (f64, Vec<f32>) {
        let n = self.n;
        let b = rows.len();
        assert_eq!(pred.len(), b * n, "pred must be [rows, N]");
        let norm = (b * n * n) as f64;
        let mut grad = vec![0.0f32; b * n];
        let nf = n as f32;
        // Rows in parallel, each row's loss kept apart and summed in order: the same bits for
        // any thread count.
        let mut row_loss = vec![0.0f64; b];
        grad.par_chunks_mut(n.max(1))
            .zip(pred.par_chunks(n.max(1)))
            .zip(row_loss.par_iter_mut().zip(rows.par_iter()))
            .for_each(|((gr, pr), (lr, &row))| {
                let r = usize::try_from(row).expect("row index");
                let sorted = &self.sorted[r * n..(r + 1) * n];
                let prefix = &self.prefix[r * (n + 1)..(r + 1) * (n + 1)];
                let sum = prefix[n];
                let mut acc = 0.0f64;
                let mut k = 0;
                for (i, (&th, g)) in pr.iter().zip(gr).enumerate() {
                    let tau = (2 * i + 1) as f32 / (2 * n) as f32;
                    // A critic's quantiles are nearly sorted, so each one's `k` is near the
                    // previous one's: searched outwards from it (the same `k` as a binary
                    // search over the whole row, in O(log |Δk|)).
                    k = partition_from(sorted, th, k);
                    let (kf, below) = (k as f32, prefix[k]);
                    let l = tau * (sum - below - (nf - kf) * th) + (1.0 - tau) * (kf * th - below);
                    acc += f64::from(l);
                    *g = ((f64::from((1.0 - tau) * kf - tau * (nf - kf))) / norm) as f32;
                }
                *lr = acc;
            });
        let total: f64 = row_loss.iter().sum();
        (total / norm, grad)
    }
}

/// The naive O(B·N²) quantile-L1 loss (the reference's all-pairs form).
pub fn quantile_l1_naive(pred: &Tensor, target: &Tensor) -> Tensor {
    let n = pred.size()[1];
    let delta = target.detach().unsqueeze(1) - pred.unsqueeze(2); // [B, i, j]
    let tau = tau_hat(n).view([1, n, 1]);
    let ind = delta.lt(0.0).to_kind(Kind::Float);
    ((tau - ind) * delta).abs().mean(Kind::Float)
}

/// Log-density of `actions` under the diagonal Gaussian `(mu, exp(log_std))`, summed over the
/// last dim.
pub fn log_prob(actions: &Tensor, mu: &Tensor, log_std: &Tensor) -> Tensor {
    let z = (actions - mu) / log_std.exp();
    (z.square() * -0.5 - log_std - 0.5 * LN_2PI).sum_dim_intlist(-1, false, Kind::Float)
}

/// Entropy of the diagonal Gaussian with `log_std`, summed over dims.
pub fn entropy(log_std: &Tensor) -> Tensor {
    (log_std + 0.5 + 0.5 * LN_2PI).sum(Kind::Float)
}

/// `KL(π_old ‖ π_new)` per sample, rsl_rl's formula ([`crate::algo::kl::gaussian_kl`]).
pub fn gaussian_kl(
    mu_old: &Tensor,
    sigma_old: &Tensor,
    mu_new: &Tensor,
    sigma_new: &Tensor,
) -> Tensor {
    let t = (sigma_new / sigma_old + 1e-5).log()
        + (sigma_old.square() + (mu_old - mu_new).square()) / (sigma_new.square() * 2.0)
        - 0.5;
    t.sum_dim_intlist(-1, false, Kind::Float)
}

/// PPO's clipped surrogate `mean(max(−Â r, −Â clip(r, 1 ± ε)))`.
pub fn surrogate(log_prob: &Tensor, old_log_prob: &Tensor, adv: &Tensor, clip: f64) -> Tensor {
    let ratio = (log_prob - old_log_prob).exp();
    let a = -adv * &ratio;
    let b = -adv * ratio.clamp(1.0 - clip, 1.0 + clip);
    a.max_other(&b).mean(Kind::Float)
}

/// PPO's clipped value loss `mean(max((V − R)², (V_old + clip(V − V_old, ±ε) − R)²))`.
pub fn clipped_value_loss(v: &Tensor, v_old: &Tensor, ret: &Tensor, clip: f64) -> Tensor {
    let v_clip = v_old + (v - v_old).clamp(-clip, clip);
    (v - ret).square().max_other(&(v_clip - ret).square()).mean(Kind::Float)
}
