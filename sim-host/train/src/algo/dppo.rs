//! Distributional PPO (docs/reference/rl-spec.md §1): SR(λ) quantile targets and the quantile-L1
//! critic loss.
//!
//! Buffers are time-major with the quantile axis innermost: quantiles `q[(t·E + e)·N + i]`.

/// SR(λ) targets (docs/reference/rl-spec.md §1.4): each atom's target is an n-step return with
/// `n ~ Geometric(1 − λ)`, truncated at the rollout end and at terminals, bootstrapped from the
/// critic's own (risk-neutral, collection-time) quantile at the state where it stops.
///
/// ```text
/// Z = φ(s_T)
/// for t = T−1 … 0:
///     target_t = r_t + γ (1 − d_t) Z                (+ γ φ(s_final,t) where t timed out)
///     keep     = (1 − d_t) ∧ (U < λ)               (one draw per atom)
///     Z        = keep ? target_t : φ(s_t)
/// ```
///
/// `dones` include time-outs. For a time-out step the target is `r_t + γ φ_i(s_final)` atom by
/// atom from `final_quantiles` (the critic's quantiles of the true final observation), risk
/// neutral — not the β-distorted scalar rsl_rl adds to every atom. `uniform` supplies U(0, 1)
/// draws in a fixed order (t descending, then env, then atom).
///
/// # Panics
/// If the buffer lengths are not `T·E`, `T·E·N` and `E·N`.
#[allow(clippy::too_many_arguments)]
pub fn sr_lambda_targets(
    rewards: &[f32],
    dones: &[bool],
    timeouts: &[bool],
    quantiles: &[f32],
    final_quantiles: &[f32],
    last_quantiles: &[f32],
    e: usize,
    n: usize,
    gamma: f32,
    lambda: f32,
    mut uniform: impl FnMut() -> f32,
) -> Vec<f32> {
    let te = rewards.len();
    assert!(e > 0 && n > 0 && te.is_multiple_of(e), "rewards must be T × E");
    assert_eq!(dones.len(), te, "dones must be T × E");
    assert_eq!(timeouts.len(), te, "timeouts must be T × E");
    assert_eq!(quantiles.len(), te * n, "quantiles must be T × E × N");
    assert_eq!(final_quantiles.len(), te * n, "final_quantiles must be T × E × N");
    assert_eq!(last_quantiles.len(), e * n, "last_quantiles must be E × N");
    let t_len = te / e;
    let mut targets = vec![0.0f32; te * n];
    let mut z = last_quantiles.to_vec();
    for t in (0..t_len).rev() {
        for i in 0..e {
            let k = t * e + i;
            let not_done = if dones[k] { 0.0 } else { 1.0 };
            for a in 0..n {
                let mut target = rewards[k] + gamma * not_done * z[i * n + a];
                if timeouts[k] {
                    target += gamma * final_quantiles[k * n + a];
                }
                targets[k * n + a] = target;
                let keep = !dones[k] && uniform() < lambda;
                z[i * n + a] = if keep { target } else { quantiles[k * n + a] };
            }
        }
    }
    targets
}

/// `V_β(s)` of every row of `quantiles` (`[E, N]`) with its env's β, through `ramm-core`'s risk
/// module (the same distortion the robot's documentation and the trainer use). The weights are
/// recomputed only when β changes from one row to the next.
pub fn distorted_values<const N: usize>(
    quantiles: &[f32],
    betas: &[f32],
    weights: &mut ramm_core::risk::RiskWeights<N>,
) -> Vec<f32> {
    let mut scratch = [0.0f32; N];
    quantiles
        .chunks_exact(N)
        .zip(betas)
        .map(|(q, &beta)| {
            weights.set_beta(beta);
            let q: &[f32; N] = q.try_into().unwrap_or(&[0.0; N]);
            weights.value(q, &mut scratch)
        })
        .collect()
}

/// τ̂_i = (2i + 1) / (2N), the quantile midpoints the loss pairs output `i` with.
pub fn tau_hat(i: usize, n: usize) -> f32 {
    (2 * i + 1) as f32 / (2 * n) as f32
}

/// The quantile-L1 (pinball) loss, naive O(B·N²) reference (docs/reference/rl-spec.md §1.3): the
/// mean over all `B·N·N` pairs of `|(τ̂_i − 1{δ < 0}) · δ|`, `δ = target[b, j] − pred[b, i]`.
pub fn quantile_l1_naive(pred: &[f32], target: &[f32], n: usize) -> f64 {
    let b = pred.len() / n;
    let mut s = 0.0f64;
    for r in 0..b {
        for i in 0..n {
            let th = f64::from(pred[r * n + i]);
            let tau = f64::from(tau_hat(i, n));
            for j in 0..n {
                let d = f64::from(target[r * n + j]) - th;
                let ind = if d < 0.0 { 1.0 } else { 0.0 };
                s += ((tau - ind) * d).abs();
            }
        }
    }
    s / (b * n * n) as f64
}

/// The same loss in O(B·N log N), with its gradient with respect to `pred`.
///
/// For one sample, sort the targets; for prediction θ_i with `k` targets below it and prefix
/// sums `S_<` / `S_≥`: `Σ_j ρ_τ̂(T_j − θ_i) = τ̂ (S_≥ − (N − k) θ_i) + (1 − τ̂)(k θ_i − S_<)`, and
/// `∂/∂θ_i = (1 − τ̂) k − τ̂ (N − k)`, all divided by `B·N·N`. `scratch` holds the sorted targets
/// and prefix sums (`2N + 1` values).
pub fn quantile_l1_fast(pred: &[f32], target: &[f32], n: usize, grad: &mut [f32]) -> f64 {
    let b = pred.len() / n;
    let norm = (b * n * n) as f64;
    let mut sorted = vec![0.0f64; n];
    let mut prefix = vec![0.0f64; n + 1];
    let mut loss = 0.0f64;
    for r in 0..b {
        for (s, &t) in sorted.iter_mut().zip(&target[r * n..(r + 1) * n]) {
            *s = f64::from(t);
        }
        sorted.sort_by(f64::total_cmp);
        for j in 0..n {
            prefix[j + 1] = prefix[j] + sorted[j];
        }
        let total = prefix[n];
        for i in 0..n {
            let th = f64::from(pred[r * n + i]);
            let tau = f64::from(tau_hat(i, n));
            let k = sorted.partition_point(|&t| t < th);
            let below = prefix[k];
            let above = total - below;
            let kf = k as f64;
            loss += tau * (above - (n as f64 - kf) * th) + (1.0 - tau) * (kf * th - below);
            grad[r * n + i] = (((1.0 - tau) * kf - tau * (n as f64 - kf)) / norm) as f32;
        }
    }
    loss / norm
}

#[cfg(test)]
mod tests {
    use super::*;

    const G: f32 = 0.99;

    /// docs/reference/rl-spec.md §7 / rsl_rl's `tests/test_dppo.py`: γ = 0.99, rewards [0.6, 1.0,
    /// 0, 0.6, 0.1, −0.2], dones [1, 0, 0, 0, 1, 0], one env, one atom. With λ = 1 the target at
    /// step 1 is `1.0 + γ·0 + γ²·0.6 + γ³·φ(s_4) = 1.58806 + γ³ φ(s_4)` (the reward at the done
    /// step 4 is excluded); step 0 and step 4 are Diracs of their rewards; step 5 bootstraps from
    /// φ(s_T).
    #[test]
    fn sr_lambda_reference_values() {
        let r = [0.6, 1.0, 0.0, 0.6, 0.1, -0.2];
        let d = [true, false, false, false, true, false];
        let q = [10.0, 11.0, 12.0, 13.0, 14.0, 15.0]; // φ(s_t), distinct to see which is used
        let qt = [20.0];
        let t = sr_lambda_targets(&r, &d, &[false; 6], &q, &[0.0; 6], &qt, 1, 1, G, 1.0, || 0.5);
        let g3 = G * G * G;
        assert!((t[0] - 0.6).abs() < 1e-6);
        assert!((t[1] - (1.58806 + g3 * 14.0)).abs() < 1e-4, "{}", t[1]);
        assert!((t[2] - (G * 0.6 + G * G * 14.0)).abs() < 1e-4);
        assert!((t[3] - (0.6 + G * 14.0)).abs() < 1e-4);
        assert!((t[4] - 0.1).abs() < 1e-6);
        assert!((t[5] - (-0.2 + G * 20.0)).abs() < 1e-4);
        // λ = 0: every target is the one-step return from the next state's own quantile.
        let t0 = sr_lambda_targets(&r, &d, &[false; 6], &q, &[0.0; 6], &qt, 1, 1, G, 0.0, || 0.5);
        assert!((t0[1] - (1.0 + G * 12.0)).abs() < 1e-4);
        assert!((t0[2] - (0.0 + G * 13.0)).abs() < 1e-4);
        assert!((t0[3] - (0.6 + G * 14.0)).abs() < 1e-4);
    }

    #[test]
    fn time_outs_bootstrap_atomwise_from_the_final_quantiles() {
        // One env, two atoms, one time-out step.
        let t = sr_lambda_targets(
            &[1.0],
            &[true],
            &[true],
            &[0.0, 0.0],
            &[2.0, 4.0],
            &[9.0, 9.0],
            1,
            2,
            G,
            0.95,
            || 0.0,
        );
        assert!((t[0] - (1.0 + G * 2.0)).abs() < 1e-6 && (t[1] - (1.0 + G * 4.0)).abs() < 1e-6);
    }

    fn lcg(seed: &mut u64) -> f32 {
        *seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (*seed >> 40) as f32 / 16_777_216.0
    }

    #[test]
    fn fast_quantile_loss_equals_the_naive_one_with_its_gradient() {
        let mut s = 7u64;
        for (b, n) in [(1, 1), (3, 5), (4, 200), (2, 17)] {
            let pred: Vec<f32> = (0..b * n).map(|_| lcg(&mut s) * 4.0 - 2.0).collect();
            let mut target: Vec<f32> = (0..b * n).map(|_| lcg(&mut s) * 4.0 - 2.0).collect();
            target[0] = pred[0]; // a tie
            let mut grad = vec![0.0; b * n];
            let fast = quantile_l1_fast(&pred, &target, n, &mut grad);
            let naive = quantile_l1_naive(&pred, &target, n);
            assert!(
                (fast - naive).abs() <= 1e-9 * naive.abs().max(1.0),
                "B {b} N {n}: {fast} vs {naive}"
            );
            // Central differences of the naive loss (away from index 0, which sits on a tie
            // where the loss has a kink and only a subgradient).
            for k in [b * n / 2, b * n - 1].into_iter().filter(|&k| k != 0) {
                let h = 1e-3f32;
                let (mut p1, mut p2) = (pred.clone(), pred.clone());
                p1[k] += h;
                p2[k] -= h;
                let fd = (quantile_l1_naive(&p1, &target, n) - quantile_l1_naive(&p2, &target, n))
                    / (2.0 * f64::from(h));
                assert!(
                    (fd - f64::from(grad[k])).abs() < 2e-3 / (b * n) as f64 + 1e-6,
                    "grad[{k}] {} vs {fd}",
                    grad[k]
                );
            }
        }
    }

    #[test]
    fn distorted_values_use_each_envs_beta() {
        use ramm_core::risk::{Distortion, RiskWeights};
        let q: Vec<f32> = (0..2).flat_map(|_| (0..200).map(|i| i as f32 / 10.0)).collect();
        let mut w = RiskWeights::<200>::new(Distortion::Wang);
        let v = distorted_values(&q, &[-1.0, 1.0], &mut w);
        assert!(v[0] > v[1], "risk-seeking above risk-averse: {v:?}");
    }

    #[test]
    fn tau_hat_are_midpoints() {
        assert_eq!(tau_hat(0, 200), 0.0025);
        assert_eq!(tau_hat(199, 200), 0.9975);
    }
}
