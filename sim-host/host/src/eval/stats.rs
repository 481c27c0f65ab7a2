//! Evaluation statistics with rliable's semantics (`docs/reference/rl-spec.md` §5).
//!
//! - **Layout.** Scores come as *strata*: one `Vec` per task (an evaluation environment, a
//!   table height), holding that task's runs (its rollouts).
//! - **Stratified bootstrap.** Each replicate resamples the runs of every stratum with
//!   replacement, independently per stratum, and keeps the strata themselves (rliable's
//!   `StratifiedBootstrap` with `task_bootstrap = False`); the interval is the percentile
//!   interval of the statistic over the replicates. One stratum is the plain IID bootstrap.
//! - **IQM** is `scipy.stats.trim_mean(x, 0.25)` over all scores pooled: sort, cut
//!   `⌊0.25·n⌋` from each end, average the rest.
//! - **CVaR_α** of returns is the mean of the worst `α·n`, with the fractional form for a
//!   non-integer `α·n`: `(1/(αn))·[Σ_{i≤⌊αn⌋} x_(i) + (αn − ⌊αn⌋)·x_(⌊αn⌋+1)]`.
//! - **Missing values.** A score may be NaN where it is undefined for a run (time to success
//!   of a failed rollout): [`mean`] and [`iqm`] skip NaNs, so a conditional mean is bootstrapped
//!   over the same resampled runs as everything else; a statistic with no defined score is NaN.

use ramm_sim::env::rng::Rng;

/// Mean of the finite scores (NaN when there are none).
pub fn mean(x: &[f64]) -> f64 {
    let (s, n) = x.iter().filter(|v| !v.is_nan()).fold((0.0, 0usize), |(s, n), v| (s + v, n + 1));
    if n == 0 { f64::NAN } else { s / n as f64 }
}

/// Interquartile mean: `scipy.stats.trim_mean(x, 0.25)` over the non-NaN scores.
pub fn iqm(x: &[f64]) -> f64 {
    let mut v: Vec<f64> = x.iter().copied().filter(|v| !v.is_nan()).collect();
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    let cut = v.len() / 4;
    mean(&v[cut..v.len() - cut])
}

/// CVaR at level `alpha` ∈ (0, 1]: the mean of the lowest `alpha·n` scores, fractional form.
pub fn cvar(x: &[f64], alpha: f64) -> f64 {
    let mut v: Vec<f64> = x.iter().copied().filter(|v| !v.is_nan()).collect();
    if v.is_empty() || !(alpha > 0.0 && alpha <= 1.0) {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    let an = alpha * v.len() as f64;
    let whole = an.floor() as usize;
    let mut s: f64 = v[..whole].iter().sum();
    if whole < v.len() {
        s += (an - whole as f64) * v[whole];
    }
    s / an
}

/// A point estimate with its percentile bootstrap interval. Undefined statistics (the time
/// to success of a policy that never succeeds) are NaN, which JSON writes as `null`.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Interval {
    /// The statistic on the data.
    #[serde(deserialize_with = "nan_if_null")]
    pub point: f64,
    /// Lower end of the interval.
    #[serde(deserialize_with = "nan_if_null")]
    pub lo: f64,
    /// Upper end of the interval.
    #[serde(deserialize_with = "nan_if_null")]
    pub hi: f64,
}

/// A number, or NaN for the `null` that JSON writes for one.
fn nan_if_null<'de, D: serde::Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(<Option<f64> as serde::Deserialize>::deserialize(d)?.unwrap_or(f64::NAN))
}

/// Percentile interval (`conf`, e.g. 0.95) of `stat` under `reps` stratified-bootstrap
/// replicates of `strata`, from a fixed `seed`.
pub fn stratified_bootstrap(
    strata: &[Vec<f64>],
    stat: impl Fn(&[f64]) -> f64,
    reps: usize,
    conf: f64,
    seed: u64,
) -> Interval {
    let pooled: Vec<f64> = strata.iter().flatten().copied().collect();
    let point = stat(&pooled);
    let mut rng = Rng::for_episode(seed, 0, 0);
    let mut sample = Vec::with_capacity(pooled.len());
    let mut stats = Vec::with_capacity(reps);
    for _ in 0..reps {
        sample.clear();
        for s in strata {
            let n = s.len() as u32;
            sample.extend((0..n).map(|_| s[rng.below(n) as usize]));
        }
        let v = stat(&sample);
        if !v.is_nan() {
            stats.push(v);
        }
    }
    if stats.is_empty() {
        return Interval { point, lo: f64::NAN, hi: f64::NAN };
    }
    stats.sort_by(f64::total_cmp);
    let q = |p: f64| quantile_sorted(&stats, p);
    Interval { point, lo: q(0.5 * (1.0 - conf)), hi: q(0.5 * (1.0 + conf)) }
}

/// Linear-interpolation quantile of sorted data (numpy's default).
fn quantile_sorted(v: &[f64], p: f64) -> f64 {
    let h = p * (v.len() - 1) as f64;
    let (i, f) = (h.floor() as usize, h - h.floor());
    if i + 1 < v.len() { v[i] + f * (v[i + 1] - v[i]) } else { v[v.len() - 1] }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Reference values from `scipy.stats.trim_mean(x, 0.25)`: for 0..10 it cuts 2 from each
    /// end (4.5), for 8 values 2 from each end.
    #[test]
    fn iqm_is_scipys_trim_mean() {
        let x: Vec<f64> = (0..10).map(f64::from).collect();
        assert_eq!(iqm(&x), 4.5);
        let y = [10.0, 1.0, 2.0, 100.0, 3.0, 4.0, -50.0, 5.0];
        assert_eq!(iqm(&y), (2.0 + 3.0 + 4.0 + 5.0) / 4.0);
        assert_eq!(iqm(&[7.0, f64::NAN]), 7.0);
        assert!(iqm(&[]).is_nan());
    }

    #[test]
    fn cvar_takes_the_worst_fraction_with_the_fractional_form() {
        let x: Vec<f64> = (1..=10).map(f64::from).collect();
        assert_eq!(cvar(&x, 0.2), 1.5);
        // αn = 2.5: (1 + 2 + 0.5·3) / 2.5.
        assert!((cvar(&x, 0.25) - 4.5 / 2.5).abs() < 1e-12);
        assert_eq!(cvar(&x, 1.0), 5.5);
        let worst_160: f64 = (0..160).map(f64::from).sum::<f64>() / 160.0;
        let y: Vec<f64> = (0..800).rev().map(f64::from).collect();
        assert!((cvar(&y, 0.2) - worst_160).abs() < 1e-9);
    }

    #[test]
    fn the_interval_brackets_the_mean_and_narrows_with_more_runs() {
        let mut rng = Rng::for_episode(9, 0, 0);
        let mut draw = |n: usize| -> Vec<Vec<f64>> {
            (0..4).map(|_| (0..n).map(|_| f64::from(rng.uniform())).collect()).collect()
        };
        let (small, large) = (draw(10), draw(400));
        let a = stratified_bootstrap(&small, mean, 2000, 0.95, 1);
        let b = stratified_bootstrap(&large, mean, 2000, 0.95, 1);
        assert!(a.lo < a.point && a.point < a.hi, "{a:?}");
        assert!(b.lo < b.point && b.point < b.hi, "{b:?}");
        assert!(b.hi - b.lo < 0.5 * (a.hi - a.lo), "{a:?} vs {b:?}");
        // A uniform(0, 1) mean over 1600 draws: the interval is about ±0.014 around 0.5.
        assert!(b.lo > 0.45 && b.hi < 0.55, "{b:?}");
    }

    /// Resampling within strata keeps each stratum's share: strata that are constant inside
    /// give a zero-width interval, where an IID bootstrap over the pool would not.
    #[test]
    fn stratification_keeps_the_strata() {
        let strata = vec![vec![0.0; 25], vec![1.0; 25]];
        let s = stratified_bootstrap(&strata, mean, 500, 0.95, 3);
        assert_eq!((s.lo, s.point, s.hi), (0.5, 0.5, 0.5));
        let pooled = vec![strata.concat()];
        let iid = stratified_bootstrap(&pooled, mean, 500, 0.95, 3);
        assert!(iid.hi - iid.lo > 0.1, "{iid:?}");
    }

    #[test]
    fn undefined_scores_are_skipped_and_a_statistic_of_none_is_nan() {
        let strata = vec![vec![f64::NAN, 2.0, 4.0], vec![f64::NAN; 3]];
        let s = stratified_bootstrap(&strata, mean, 200, 0.95, 5);
        assert_eq!(s.point, 3.0);
        assert!(s.lo >= 2.0 && s.hi <= 4.0, "{s:?}");
        let none = stratified_bootstrap(&[vec![f64::NAN; 4]], mean, 50, 0.95, 5);
        assert!(none.point.is_nan() && none.lo.is_nan());
    }
}
