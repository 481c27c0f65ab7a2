//! The deterministic generator of untrained weights.
//!
//! Each tensor is filled from its own SplitMix64 stream (seeded by [`SEED`] and the tensor's
//! index): weights uniform in `±1/√fan_in` (PyTorch's default bound for linear and conv layers),
//! biases likewise, the normaliser at mean 0 and std 1. The output depends only on the spec and
//! the seed, so the committed blob can be regenerated and compared byte for byte.

use ramm_core::arch::PolicySpec;
use ramm_core::risk::Distortion;
use ramm_core::weights::{
    Blob, BlobWriter, Manifest, NormaliserInfo, Provenance, RiskInfo, WeightsError,
};

/// Seed of the shipped untrained blobs.
pub const SEED: u64 = 0x5EED_0001;

/// SplitMix64, the generator's only randomness.
#[derive(Clone, Copy, Debug)]
pub struct SplitMix64(u64);

impl SplitMix64 {
    /// A stream from `seed`.
    pub const fn new(seed: u64) -> Self {
        Self(seed)
    }
    /// Next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in `[-1, 1)` with 24 random bits.
    pub fn next_signed(&mut self) -> f32 {
        ((self.next_u64() >> 40) as f32) * (2.0 / 16_777_216.0) - 1.0
    }
}

/// Writes the untrained blob of `spec` with `seed` into `buf`; returns its length.
///
/// `buf` must hold [`ramm_core::weights::f32_blob_len`]`(spec)` bytes and `values` as many
/// floats as the largest tensor of the spec ([`largest_tensor`]).
///
/// # Errors
/// [`WeightsError`] from the writer (e.g. a buffer too small); `values` too short gives
/// `BufferTooSmall` too.
pub fn write(
    spec: &PolicySpec,
    seed: u64,
    values: &mut [f32],
    buf: &mut [u8],
) -> Result<usize, WeightsError> {
    let (table, n) = spec.tensors();
    let mut w = BlobWriter::new(buf, spec.fingerprint(), n)?;
    for (i, desc) in table.iter().take(n).enumerate() {
        let mut rng = SplitMix64::new(seed ^ ((i as u64 + 1) << 32));
        // fan_in = product of all but the first dimension; biases use their layer's fan-in.
        let fan_in = match desc.ndim {
            1 => table.get(i.wrapping_sub(1)).map_or(1, |prev| prev.numel() / prev.shape[0].max(1)),
            _ => desc.numel() / desc.shape[0].max(1),
        };
        let bound = 1.0 / libm::sqrtf(fan_in.max(1) as f32);
        let fill: &dyn Fn(&mut SplitMix64) -> f32 = match desc.name {
            "obs_norm.mean" => &|_| 0.0,
            "obs_norm.std" => &|_| 1.0,
            _ => &|r: &mut SplitMix64| r.next_signed() * bound,
        };
        let have = values.len();
        let data = values
            .get_mut(..desc.numel())
            .ok_or(WeightsError::BufferTooSmall { needed: desc.numel() * 4, have: have * 4 })?;
        data.iter_mut().for_each(|v| *v = fill(&mut rng));
        w.add_tensor(desc, data)?;
    }
    w.finish()
}

/// Elements of the largest tensor of `spec`.
pub fn largest_tensor(spec: &PolicySpec) -> usize {
    let (table, n) = spec.tensors();
    table.iter().take(n).map(|t| t.numel()).max().unwrap_or(0)
}

/// The manifest of an untrained blob: Wang β ∈ [−1, 1] (the range the control loop clamps to),
/// the identity normaliser, `provenance.trained = false` and `source` naming the generator.
///
/// # Errors
/// [`WeightsError`] from [`Manifest::new`].
pub fn manifest<'a>(
    spec: &PolicySpec,
    blob: &Blob<'_>,
    source: &'a str,
) -> Result<Manifest<'a>, WeightsError> {
    Manifest::new(
        spec,
        blob,
        RiskInfo { distortion: Distortion::Wang, beta_min: -1.0, beta_max: 1.0 },
        NormaliserInfo { eps: ramm_core::obs::NORM_EPS, samples: 0 },
        Provenance {
            trained: false,
            source,
            run: "none",
            commit: "none",
            config: "none",
            reward_env_steps: None,
        },
    )
}

/// The `source` line of an untrained blob's manifest for `seed`.
pub fn source_line(seed: u64, out: &mut impl core::fmt::Write) -> core::fmt::Result {
    write!(out, "ramm-weights untrained generator (SplitMix64, seed {seed:#X})")
}
