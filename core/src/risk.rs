//! Distortion risk measures over a quantile return distribution.
//!
//! A critic predicts `N` return quantiles `φ_1..φ_N` at the fractions `τ̂_i = (2i − 1)/(2N)`.
//! A distortion `g: [0, 1] → [0, 1]` (monotone, `g(0) = 0`, `g(1) = 1`) reweights them:
//!
//! ```text
//! w_k = g(k/N) − g((k−1)/N),  k = 1..N          (Σ w_k = 1 exactly: the sum telescopes)
//! V_β = Σ_k w_k · sort(φ)_k                     (ascending: the worst return gets w_1)
//! ```
//!
//! | distortion | `g_β(τ)` | β range | neutral | risk-averse |
//! |---|---|---|---|---|
//! | [`Distortion::Wang`] | `Φ(Φ⁻¹(τ) + β)` | [−1, 1] | β = 0 | β > 0 |
//! | [`Distortion::Cvar`] | `min(τ/β, 1)` | (0, 1] | β = 1 | β → 0 |
//! | [`Distortion::Neutral`] | `τ` | ignored | always | never |
//!
//! **Edge cases** (documented behaviour, never NaN; see [`effective_beta`]):
//! - NaN β is read as the neutral β of the distortion (Wang 0, CVaR 1);
//! - ±∞ β for Wang: `g` becomes a step; we clamp β to `[−WANG_BETA_LIMIT, WANG_BETA_LIMIT]`;
//! - CVaR β ≤ 1/N (β ≤ 0 included) is read as `1/N`: all weight on the lowest quantile, which is
//!   the limit the distortion tends to; CVaR β > 1 is read as 1 (neutral).
//!
//! The weights of a [`RiskWeights`] are recomputed only when β changes.

use crate::math::{normal_cdf, normal_quantile};
use serde::{Deserialize, Serialize};

/// Which distortion of the return distribution the advantage uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Distortion {
    /// The plain mean (β ignored).
    Neutral,
    /// Wang: `g(τ) = Φ(Φ⁻¹(τ) + β)`, β ∈ [−1, 1], β > 0 risk-averse.
    Wang,
    /// CVaR: `g(τ) = min(τ/β, 1)`, β ∈ (0, 1], 1 = neutral.
    Cvar,
}

/// |β| beyond which Wang's β is clamped (`Φ(Φ⁻¹(τ) ± 40)` is 0 or 1 in f64 for every τ a
/// 2¹⁶-quantile critic uses, so nothing is lost).
pub const WANG_BETA_LIMIT: f64 = 40.0;

impl Distortion {
    /// The β at which the distortion is the identity.
    pub const fn neutral_beta(self) -> f32 {
        match self {
            Distortion::Neutral | Distortion::Wang => 0.0,
            Distortion::Cvar => 1.0,
        }
    }
    /// The paper's training range of β: Wang U[−1, 1], CVaR U[0.01, 1] (Neutral: `[0, 0]`).
    pub const fn training_range(self) -> (f32, f32) {
        match self {
            Distortion::Neutral => (0.0, 0.0),
            Distortion::Wang => (-1.0, 1.0),
            Distortion::Cvar => (0.01, 1.0),
        }
    }
}

/// The β that [`distort`] and [`RiskWeights`] actually use for a requested β with `n` quantiles
/// (the edge-case rules of the module docs).
pub fn effective_beta(d: Distortion, beta: f64, n: usize) -> f64 {
    let beta = if beta.is_nan() { f64::from(d.neutral_beta()) } else { beta };
    match d {
        Distortion::Neutral => 0.0,
        Distortion::Wang => beta.clamp(-WANG_BETA_LIMIT, WANG_BETA_LIMIT),
        Distortion::Cvar => {
            let floor = 1.0 / (n.max(1) as f64);
            beta.clamp(floor, 1.0)
        }
    }
}

/// The distortion `g_β(τ)` for τ ∈ [0, 1] (τ is clamped; `g(0) = 0` and `g(1) = 1` exactly).
/// β must already be an [`effective_beta`]; `distort` does not re-clamp it.
pub fn distort(d: Distortion, beta: f64, tau: f64) -> f64 {
    let tau = if tau.is_nan() { 0.0 } else { tau.clamp(0.0, 1.0) };
    if tau == 0.0 {
        return 0.0;
    }
    if tau == 1.0 {
        return 1.0;
    }
    match d {
        Distortion::Neutral => tau,
        Distortion::Wang => normal_cdf(normal_quantile(tau) + beta),
        Distortion::Cvar => (tau / beta).min(1.0),
    }
}

/// Distortion weights `w_k` for `N` quantiles, cached for the last β.
#[derive(Clone, Debug)]
pub struct RiskWeights<const N: usize> {
    distortion: Distortion,
    /// The β the weights were computed for (as requested, bit pattern), if any.
    requested: Option<u32>,
    beta: f64,
    w: [f32; N],
}

impl<const N: usize> RiskWeights<N> {
    const NONEMPTY: () = assert!(N > 0, "a quantile critic needs at least one quantile");

    /// Weights for `distortion`, initially at its neutral β.
    pub fn new(distortion: Distortion) -> Self {
        let () = Self::NONEMPTY;
        let mut s = Self { distortion, requested: None, beta: 0.0, w: [0.0; N] };
        s.set_beta(distortion.neutral_beta());
        s
    }

    /// The distortion.
    pub fn distortion(&self) -> Distortion {
        self.distortion
    }

    /// The effective β in use.
    pub fn beta(&self) -> f64 {
        self.beta
    }

    /// Sets β; recomputes the weights only if β differs from the last call (bitwise).
    /// Returns whether they were recomputed.
    pub fn set_beta(&mut self, beta: f32) -> bool {
        if self.requested == Some(beta.to_bits()) {
            return false;
        }
        self.requested = Some(beta.to_bits());
        self.beta = effective_beta(self.distortion, f64::from(beta), N);
        let mut prev = 0.0f64;
        for (k, w) in self.w.iter_mut().enumerate() {
            let g = distort(self.distortion, self.beta, (k + 1) as f64 / N as f64);
            *w = (g - prev) as f32;
            prev = g;
        }
        true
    }

    /// The weights `w_1..w_N` (for the ascending-sorted quantiles).
    pub fn weights(&self) -> &[f32; N] {
        &self.w
    }

    /// `V_β = Σ w_k · sort(φ)_k`. `scratch` receives the sorted quantiles (NaN sorts last, as
    /// `f32::total_cmp` orders it). The neutral distortion skips the sort: `V = mean(φ)`.
    pub fn value(&self, quantiles: &[f32; N], scratch: &mut [f32; N]) -> f32 {
        if self.distortion == Distortion::Neutral {
            return quantiles.iter().sum::<f32>() / N as f32;
        }
        *scratch = *quantiles;
        scratch.sort_unstable_by(f32::total_cmp);
        scratch.iter().zip(self.w.iter()).map(|(q, w)| q * w).sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const N: usize = 200;

    #[test]
    fn weights_sum_to_one_and_are_nonnegative() {
        for d in [Distortion::Neutral, Distortion::Wang, Distortion::Cvar] {
            for beta in [-1.0, -0.5, 0.0, 0.005, 0.01, 0.05, 0.15, 0.5, 1.0, 3.0] {
                let mut r = RiskWeights::<N>::new(d);
                r.set_beta(beta);
                let s: f64 = r.weights().iter().map(|&w| f64::from(w)).sum();
                assert!((s - 1.0).abs() < 1e-5, "{d:?} β={beta}: Σw={s}");
                assert!(r.weights().iter().all(|&w| w >= 0.0));
            }
        }
    }

    /// docs/reference/rl-spec.md §1.5 table: Wang β = ±1 weights on the lowest / highest atoms.
    #[test]
    fn wang_weights_match_the_reference_table() {
        let mut r = RiskWeights::<N>::new(Distortion::Wang);
        r.set_beta(1.0);
        assert!((r.weights()[0] - 0.0575).abs() < 5e-4);
        assert!((r.weights()[N - 1] - 0.000_18).abs() < 5e-5);
        let low20: f32 = r.weights()[..40].iter().sum();
        assert!((low20 - 0.563).abs() < 2e-3);
        r.set_beta(-1.0);
        assert!((r.weights()[0] - 0.0002).abs() < 5e-5);
        assert!((r.weights()[N - 1] - 0.0575).abs() < 5e-4);
    }

    #[test]
    fn cvar_weights_cover_the_lowest_atoms() {
        let mut r = RiskWeights::<N>::new(Distortion::Cvar);
        r.set_beta(0.05);
        // β = 0.05 in f32 is 0.050000000745…, so atom 11 keeps a weight of ~1e-8.
        let nonzero = r.weights().iter().filter(|&&w| w > 1e-6).count();
        assert_eq!(nonzero, 10);
        assert!((r.weights()[0] - 0.1).abs() < 1e-6);
        r.set_beta(0.01);
        assert_eq!(r.weights().iter().filter(|&&w| w > 1e-6).count(), 2);
    }

    #[test]
    fn cvar_edge_cases_collapse_to_the_minimum_never_nan() {
        let q: [f32; N] = core::array::from_fn(|i| i as f32 - 50.0);
        let mut scratch = [0.0; N];
        for beta in [0.0, -1.0, 1e-9, 0.004, f32::NEG_INFINITY] {
            let mut r = RiskWeights::<N>::new(Distortion::Cvar);
            r.set_beta(beta);
            let v = r.value(&q, &mut scratch);
            assert_eq!(v, -50.0, "β={beta}");
        }
        let mut r = RiskWeights::<N>::new(Distortion::Cvar);
        r.set_beta(f32::NAN);
        let mean = q.iter().sum::<f32>() / N as f32;
        assert!((r.value(&q, &mut scratch) - mean).abs() < 1e-3, "NaN β is neutral");
        r.set_beta(7.0);
        assert!((r.value(&q, &mut scratch) - mean).abs() < 1e-3, "β > 1 is neutral");
    }

    #[test]
    fn wang_nan_and_infinite_beta_are_defined() {
        let q: [f32; N] = core::array::from_fn(|i| (i as f32).sin());
        let mut scratch = [0.0; N];
        for beta in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY, 1e30] {
            let mut r = RiskWeights::<N>::new(Distortion::Wang);
            r.set_beta(beta);
            assert!(r.value(&q, &mut scratch).is_finite());
        }
    }

    #[test]
    fn g_endpoints_are_exact() {
        for d in [Distortion::Neutral, Distortion::Wang, Distortion::Cvar] {
            for beta in [-1.0, 0.01, 0.3, 1.0] {
                let b = effective_beta(d, beta, N);
                assert_eq!(distort(d, b, 0.0), 0.0);
                assert_eq!(distort(d, b, 1.0), 1.0);
            }
        }
    }

    /// docs/reference/rl-spec.md §7: for a fixed bimodal distribution Wang V_β strictly decreases
    /// in β, CVaR V_β increases in β towards the mean.
    #[test]
    fn risk_ordering_on_a_bimodal_distribution() {
        let q: [f32; N] =
            core::array::from_fn(|i| if i % 3 == 0 { -10.0 } else { 5.0 + i as f32 * 0.01 });
        let mut scratch = [0.0; N];
        let mut r = RiskWeights::<N>::new(Distortion::Wang);
        let mut last = f32::INFINITY;
        for beta in [-1.0, -0.5, 0.0, 0.5, 1.0] {
            r.set_beta(beta);
            let v = r.value(&q, &mut scratch);
            assert!(v < last, "Wang β={beta}");
            last = v;
        }
        let mut r = RiskWeights::<N>::new(Distortion::Cvar);
        let mut last = f32::NEG_INFINITY;
        for beta in [0.05, 0.15, 0.25, 0.5, 1.0] {
            r.set_beta(beta);
            let v = r.value(&q, &mut scratch);
            assert!(v > last, "CVaR β={beta}");
            last = v;
        }
        let mean = q.iter().sum::<f32>() / N as f32;
        assert!((last - mean).abs() < 1e-3);
    }

    #[test]
    fn weights_are_recomputed_only_when_beta_changes() {
        let mut r = RiskWeights::<N>::new(Distortion::Wang);
        assert!(r.set_beta(0.5));
        assert!(!r.set_beta(0.5));
        assert!(r.set_beta(0.25));
    }

    #[test]
    fn neutral_wang_equals_the_mean() {
        let q: [f32; N] = core::array::from_fn(|i| ((i * 37) % 101) as f32);
        let mut scratch = [0.0; N];
        let r = RiskWeights::<N>::new(Distortion::Wang);
        let mean = q.iter().sum::<f32>() / N as f32;
        assert!((r.value(&q, &mut scratch) - mean).abs() < 1e-3);
    }

    /// Φ and Φ⁻¹ against an independent implementation (statrs), |error| ≤ 1e-6 as the
    /// contract asks (observed: far below).
    #[test]
    fn normal_against_statrs() {
        use statrs::distribution::{ContinuousCDF, Normal};
        let n = Normal::standard();
        for i in 0..=20_000 {
            let p = 1e-6 + (1.0 - 2e-6) * f64::from(i) / 20_000.0;
            assert!((normal_quantile(p) - n.inverse_cdf(p)).abs() <= 1e-6, "Φ⁻¹({p})");
            let x = -6.0 + 12.0 * f64::from(i) / 20_000.0;
            assert!((normal_cdf(x) - n.cdf(x)).abs() <= 1e-6, "Φ({x})");
        }
    }
}
