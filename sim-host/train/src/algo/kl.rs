//! The KL divergence of the adaptive learning rate (docs/reference/rl-spec.md §2).

/// `KL(π_old ‖ π_new)` of two diagonal Gaussians, summed over action dimensions, exactly as
/// rsl_rl computes it: `Σ log(σ_new/σ_old + 1e-5) + (σ_old² + (μ_old − μ_new)²) / (2σ_new²) − ½`.
pub fn gaussian_kl(mu_old: &[f32], sigma_old: &[f32], mu_new: &[f32], sigma_new: &[f32]) -> f32 {
    mu_old
        .iter()
        .zip(sigma_old)
        .zip(mu_new.iter().zip(sigma_new))
        .map(|((&mo, &so), (&mn, &sn))| {
            (sn / so + 1e-5).ln() + (so * so + (mo - mn) * (mo - mn)) / (2.0 * sn * sn) - 0.5
        })
        .sum()
}

/// rsl_rl's adaptive learning-rate rule for a measured mean KL.
pub fn adapt_lr(lr: f32, kl_mean: f32, desired_kl: f32) -> f32 {
    if kl_mean > 2.0 * desired_kl {
        (lr / 1.5).max(1e-5)
    } else if kl_mean > 0.0 && kl_mean < desired_kl / 2.0 {
        (lr * 1.5).min(1e-2)
    } else {
        lr
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kl_is_zero_for_equal_and_matches_the_closed_form() {
        assert!(gaussian_kl(&[0.3, -1.0], &[0.5, 2.0], &[0.3, -1.0], &[0.5, 2.0]).abs() < 1e-4);
        // 1-D: KL(N(0,1) ‖ N(1,2)) = ln 2 + (1 + 1)/8 − ½ = 0.443147.
        let k = gaussian_kl(&[0.0], &[1.0], &[1.0], &[2.0]);
        assert!((k - 0.443_147).abs() < 1e-4, "{k}");
    }

    #[test]
    fn lr_adapts_within_bounds() {
        assert_eq!(adapt_lr(1e-3, 0.05, 0.01), 1e-3 / 1.5);
        assert!((adapt_lr(1e-3, 0.001, 0.01) - 1.5e-3).abs() < 1e-9);
        assert_eq!(adapt_lr(1e-3, 0.01, 0.01), 1e-3);
        assert_eq!(adapt_lr(1e-5, 1.0, 0.01), 1e-5);
        assert_eq!(adapt_lr(1e-2, 1e-6, 0.01), 1e-2);
    }
}
