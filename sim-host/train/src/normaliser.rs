//! Running observation normalisation (rsl_rl's `EmpiricalNormalization`, docs/reference/rl-spec.md
//! §2).
//!
//! Mean and variance over every sample seen, updated batch by batch with
//! `rate = n_batch / count`:
//!
//! ```text
//! δ = mean_x − mean;  mean += rate·δ;  var += rate·(var_x − var + δ·(mean_x − mean))
//! ```
//!
//! The output is `(x − mean) / (std + ε)` with the core's ε ([`ramm_core::obs::NORM_EPS`]), the
//! formula the core applies to the exported `obs_norm.mean` / `obs_norm.std`. Updates stop after
//! `until` samples; the statistics are frozen for evaluation and export.

use serde::{Deserialize, Serialize};

/// Running mean and variance of `dim` features, in f64.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Normaliser {
    /// Samples seen.
    pub count: u64,
    /// Per-feature mean.
    pub mean: Vec<f64>,
    /// Per-feature (population) variance.
    pub var: Vec<f64>,
    /// Stop updating after this many samples.
    pub until: u64,
}

impl Normaliser {
    /// Identity statistics (mean 0, variance 1) of `dim` features.
    pub fn new(dim: usize, until: u64) -> Self {
        Self { count: 0, mean: vec![0.0; dim], var: vec![1.0; dim], until }
    }

    /// Feature count.
    pub fn dim(&self) -> usize {
        self.mean.len()
    }

    /// Folds a batch of rows (`rows.len() / stride` rows; features `offset..offset + dim` of
    /// each row) into the statistics.
    pub fn update(&mut self, rows: &[f32], stride: usize, offset: usize) {
        let d = self.dim();
        let n = rows.len().checked_div(stride).unwrap_or(0);
        if n == 0 || self.count >= self.until {
            return;
        }
        let mut mean_x = vec![0.0f64; d];
        for r in rows.chunks_exact(stride) {
            for (m, &v) in mean_x.iter_mut().zip(&r[offset..offset + d]) {
                *m += f64::from(v);
            }
        }
        mean_x.iter_mut().for_each(|m| *m /= n as f64);
        let mut var_x = vec![0.0f64; d];
        for r in rows.chunks_exact(stride) {
            for ((s, &v), m) in var_x.iter_mut().zip(&r[offset..offset + d]).zip(&mean_x) {
                *s += (f64::from(v) - m).powi(2);
            }
        }
        var_x.iter_mut().for_each(|s| *s /= n as f64);
        self.count += n as u64;
        let rate = n as f64 / self.count as f64;
        for i in 0..d {
            let delta = mean_x[i] - self.mean[i];
            self.mean[i] += rate * delta;
            self.var[i] += rate * (var_x[i] - self.var[i] + delta * (mean_x[i] - self.mean[i]));
        }
    }

    /// Per-feature mean as f32 (the exported `obs_norm.mean`).
    pub fn mean_f32(&self) -> Vec<f32> {
        self.mean.iter().map(|&m| m as f32).collect()
    }
    /// Per-feature standard deviation as f32 (the exported `obs_norm.std`).
    pub fn std_f32(&self) -> Vec<f32> {
        self.var.iter().map(|&v| v.max(0.0).sqrt() as f32).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn batched_updates_equal_the_statistics_of_all_samples() {
        let rows: Vec<f32> = (0..60).map(|k| ((k * 37 % 23) as f32 - 7.0) * 0.3).collect();
        // Rows of 3: features 1..3 normalised.
        let mut n = Normaliser::new(2, u64::MAX);
        for batch in rows.chunks(3 * 4) {
            n.update(batch, 3, 1);
        }
        for f in 0..2 {
            let xs: Vec<f64> = rows.chunks(3).map(|r| f64::from(r[1 + f])).collect();
            let m = xs.iter().sum::<f64>() / xs.len() as f64;
            let v = xs.iter().map(|x| (x - m).powi(2)).sum::<f64>() / xs.len() as f64;
            assert!((n.mean[f] - m).abs() < 1e-9 && (n.var[f] - v).abs() < 1e-9, "{f}");
        }
        assert_eq!(n.count, 20);
    }

    #[test]
    fn updates_stop_at_until() {
        let mut n = Normaliser::new(1, 2);
        n.update(&[1.0, 3.0], 1, 0);
        let frozen = n.clone();
        n.update(&[100.0], 1, 0);
        assert_eq!(n, frozen);
    }
}
