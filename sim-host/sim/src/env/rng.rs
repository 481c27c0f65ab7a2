//! Per-env random streams.
//!
//! Every env draws from its own [`Rng`], seeded from `(global seed, env index, episode)`, so a
//! trajectory depends only on those three numbers — never on the thread count, the chunking of
//! envs across threads, or the order envs are stepped in.

/// A small, fast, statistically solid generator (SplitMix64 seeding a xoshiro128++-style state
/// would be overkill here; PCG-XSH-RR 64/32 is enough for simulation noise and scene sampling).
#[derive(Clone, Debug)]
pub struct Rng {
    state: u64,
    inc: u64,
}

fn splitmix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

impl Rng {
    /// The stream of `(seed, env, episode)`.
    pub fn for_episode(seed: u64, env: u64, episode: u64) -> Self {
        let a = splitmix(seed ^ splitmix(env.wrapping_mul(0xA24B_AED4_963E_E407)));
        let b = splitmix(a ^ episode.wrapping_mul(0x9FB2_1C65_1E98_DF25));
        let mut r = Self { state: 0, inc: (splitmix(b) << 1) | 1 };
        r.next_u32();
        r.state = r.state.wrapping_add(b);
        r.next_u32();
        r
    }

    /// Next 32 random bits (PCG-XSH-RR).
    pub fn next_u32(&mut self) -> u32 {
        let old = self.state;
        self.state = old.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(self.inc);
        let xorshifted = (((old >> 18) ^ old) >> 27) as u32;
        let rot = (old >> 59) as u32;
        xorshifted.rotate_right(rot)
    }

    /// Uniform in `[0, 1)` (24 random bits).
    pub fn uniform(&mut self) -> f32 {
        (self.next_u32() >> 8) as f32 * (1.0 / 16_777_216.0)
    }

    /// Uniform in `[lo, hi)`.
    pub fn range(&mut self, lo: f32, hi: f32) -> f32 {
        lo + (hi - lo) * self.uniform()
    }

    /// Uniform in `[−a, a)`.
    pub fn symmetric(&mut self, a: f32) -> f32 {
        self.range(-a, a)
    }

    /// Uniform integer in `0..n` (`n > 0`; 0 for `n == 0`).
    pub fn below(&mut self, n: u32) -> u32 {
        if n == 0 {
            return 0;
        }
        ((u64::from(self.next_u32()) * u64::from(n)) >> 32) as u32
    }

    /// Standard normal (Box–Muller on two uniforms; `1 − u` keeps the logarithm finite).
    pub fn gaussian(&mut self) -> f32 {
        let (u, v) = (1.0 - self.uniform(), self.uniform());
        (-2.0 * u.ln()).sqrt() * (std::f32::consts::TAU * v).cos()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gaussian_has_unit_moments() {
        let mut r = Rng::for_episode(4, 0, 0);
        let n = 200_000;
        let xs: Vec<f64> = (0..n).map(|_| f64::from(r.gaussian())).collect();
        let mean = xs.iter().sum::<f64>() / f64::from(n);
        let var = xs.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / f64::from(n);
        assert!(xs.iter().all(|x| x.is_finite()));
        // Standard errors: 1/√n ≈ 0.0022 for the mean, √(2/n) ≈ 0.0032 for the variance.
        assert!(mean.abs() < 0.012 && (var - 1.0).abs() < 0.016, "mean {mean}, var {var}");
        let tail = xs.iter().filter(|x| x.abs() > 1.96).count() as f64 / f64::from(n);
        assert!((tail - 0.05).abs() < 0.004, "two-sided 5 % tail {tail}");
    }

    #[test]
    fn streams_are_reproducible_and_distinct() {
        let a: Vec<u32> = (0..8)
            .map({
                let mut r = Rng::for_episode(1, 2, 3);
                move |_| r.next_u32()
            })
            .collect();
        let b: Vec<u32> = (0..8)
            .map({
                let mut r = Rng::for_episode(1, 2, 3);
                move |_| r.next_u32()
            })
            .collect();
        assert_eq!(a, b);
        for (s, e, k) in [(1, 2, 4), (1, 3, 3), (2, 2, 3)] {
            let mut r = Rng::for_episode(s, e, k);
            let c: Vec<u32> = (0..8).map(|_| r.next_u32()).collect();
            assert_ne!(a, c);
        }
    }

    #[test]
    fn uniform_is_in_range_and_roughly_flat() {
        let mut r = Rng::for_episode(7, 0, 0);
        let mut bins = [0u32; 10];
        for _ in 0..100_000 {
            let u = r.uniform();
            assert!((0.0..1.0).contains(&u));
            bins[(u * 10.0) as usize] += 1;
        }
        assert!(bins.iter().all(|&b| (9_000..11_000).contains(&b)), "{bins:?}");
        assert!((0..1000).all(|_| r.below(7) < 7));
    }
}
