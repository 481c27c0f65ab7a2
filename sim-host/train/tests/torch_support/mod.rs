//! Inputs and read-outs shared by the trainer's tests (`train.rs`, `fused_encoder.rs`,
//! `fused_critic.rs`): a fixed pseudo-random sequence, so every run draws the same values, and a
//! tensor's values as a `Vec`.

use tch::Tensor;

/// The next value in `[0, 1)` of a 64-bit linear congruential sequence.
pub fn lcg(seed: &mut u64) -> f32 {
    *seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
    (*seed >> 40) as f32 / 16_777_216.0
}

/// `n` values uniform in `[−scale, scale)`.
pub fn random(seed: &mut u64, n: usize, scale: f32) -> Vec<f32> {
    (0..n).map(|_| (lcg(seed) * 2.0 - 1.0) * scale).collect()
}

/// A tensor's values, flattened.
pub fn vec(t: &Tensor) -> Vec<f32> {
    Vec::<f32>::try_from(t.detach().contiguous().view([-1])).unwrap()
}
