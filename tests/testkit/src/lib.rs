//! Shared helpers of ramm's tests and benchmarks: named tolerance tiers, blob builders with
//! deterministic random weights, and the naive whole-network reference policy.
//!
//! The workspace integration tests themselves are the `ramm-tests` package beside it
//! (`tests/tests/`).
#![allow(clippy::missing_panics_doc)]

use ramm_core::arch::{NAV_STUDENT_CPU, PolicySpec};
use ramm_core::control::{ControlConfig, ControlLoop};
use ramm_core::kernels::Kernels;
use ramm_core::nn::reference;
use ramm_core::obs::NORM_EPS;
use ramm_core::policy::Policy;
use ramm_core::weights::{Blob, BlobWriter, f32_blob_len};

/// The path of the shipped weights file `name` (`weights/blobs/<name>`; its manifest `.json`
/// beside a blob), for tests that load what the repository ships.
pub fn shipped_blob(name: &str) -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../weights/blobs").join(name)
}

/// The largest `|a − b|`, NaN if any difference is NaN (`f32::max` drops a NaN, so an engine
/// that outputs NaN would pass a bound on the largest difference).
pub fn max_abs_diff<'a>(pairs: impl IntoIterator<Item = (&'a f32, &'a f32)>) -> f32 {
    pairs.into_iter().map(|(a, b)| (a - b).abs()).fold(0.0, worse)
}

/// The larger of two errors, NaN once either is NaN.
pub fn worse(worst: f32, err: f32) -> f32 {
    if worst.is_nan() || err.is_nan() { f32::NAN } else { worst.max(err) }
}

/// How close two results must be. Never a bare `1e-3` in a test: pick the tier that states the
/// contract.
#[derive(Clone, Copy, Debug)]
pub enum Tol {
    /// Bit-identical (determinism contracts).
    Exact,
    /// Within `n` units in the last place, relative to the larger magnitude.
    Ulp(u32),
    /// `|a − b| ≤ abs + rel·max(|a|, |b|)`: accumulated rounding of reordered sums.
    Mixed { abs: f32, rel: f32 },
}

impl Tol {
    /// Reordered f32 dot products of length `n` with |terms| ≤ `scale`: the classic bound
    /// `n·ε·Σ|xᵢyᵢ|`, loosened by 2 for the activations downstream.
    pub fn reordered_sum(n: usize, scale: f32) -> Tol {
        Tol::Mixed { abs: 2.0 * n as f32 * f32::EPSILON * scale, rel: 8.0 * f32::EPSILON }
    }

    /// `Ok` when every element pair is within the tolerance, else the first offender.
    pub fn check(self, got: &[f32], want: &[f32]) -> Result<(), String> {
        if got.len() != want.len() {
            return Err(format!("length {} vs {}", got.len(), want.len()));
        }
        for (i, (&g, &w)) in got.iter().zip(want).enumerate() {
            let ok = match self {
                Tol::Exact => g.to_bits() == w.to_bits(),
                Tol::Ulp(n) => {
                    let m = g.abs().max(w.abs()).max(f32::MIN_POSITIVE);
                    (g - w).abs() <= n as f32 * f32::EPSILON * m
                }
                Tol::Mixed { abs, rel } => (g - w).abs() <= abs + rel * g.abs().max(w.abs()),
            };
            if !ok {
                return Err(format!("index {i}: got {g:e}, want {w:e} ({self:?})"));
            }
        }
        Ok(())
    }
}

/// A 16-aligned byte buffer.
#[derive(Debug)]
pub struct AlignedBuf(Vec<u128>, usize);

impl AlignedBuf {
    /// `len` zero bytes.
    pub fn new(len: usize) -> Self {
        Self(vec![0; len.div_ceil(16)], len)
    }
    /// The bytes.
    pub fn bytes(&self) -> &[u8] {
        &bytemuck::cast_slice(&self.0)[..self.1]
    }
    /// The bytes, mutable.
    pub fn bytes_mut(&mut self) -> &mut [u8] {
        let n = self.1;
        &mut bytemuck::cast_slice_mut(&mut self.0)[..n]
    }
}

/// A blob for `spec` whose tensor `i` is produced by `fill(i, name, numel)`.
pub fn blob_for(
    spec: &PolicySpec,
    mut fill: impl FnMut(usize, &str, usize) -> Vec<f32>,
) -> AlignedBuf {
    let (table, n) = spec.tensors();
    let mut buf = AlignedBuf::new(f32_blob_len(spec));
    let mut w = BlobWriter::new(buf.bytes_mut(), spec.fingerprint(), n).unwrap();
    for (i, d) in table.iter().take(n).enumerate() {
        let data = fill(i, d.name, d.numel());
        w.add_tensor(d, &data).unwrap();
    }
    let len = w.finish().unwrap();
    buf.1 = len;
    buf
}

/// Deterministic pseudo-random values in `[-scale, scale)`.
pub fn values(seed: u64, n: usize, scale: f32) -> Vec<f32> {
    let mut s = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
    (0..n)
        .map(|_| {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            ((s >> 40) as f32 / 16_777_216.0 * 2.0 - 1.0) * scale
        })
        .collect()
}

/// A blob with random weights scaled by `1/√fan_in` and a non-trivial normaliser.
pub fn random_blob(spec: &PolicySpec, seed: u64) -> AlignedBuf {
    let (table, _) = spec.tensors();
    blob_for(spec, |i, name, n| match name {
        "obs_norm.mean" => values(seed + i as u64, n, 0.5),
        "obs_norm.std" => {
            values(seed + i as u64, n, 0.5).into_iter().map(|v| v.abs() + 0.5).collect()
        }
        _ => {
            let d = &table[i];
            let fan_in = if d.ndim == 1 { 64 } else { d.numel() / d.shape[0] };
            values(seed + i as u64, n, 1.5 / (fan_in as f32).sqrt())
        }
    })
}

/// The whole policy network, naive: reference conv / linear / LSTM / libm ELU — the definition the
/// optimised `ramm_core::policy::Policy` is checked against, step by step.
#[derive(Debug)]
pub struct NaivePolicy<'a> {
    /// The architecture.
    pub spec: &'a PolicySpec,
    /// The weights.
    pub blob: Blob<'a>,
    /// LSTM hidden state.
    pub h: Vec<f32>,
    /// LSTM cell state.
    pub c: Vec<f32>,
}

impl<'a> NaivePolicy<'a> {
    /// A naive policy with zero state.
    pub fn new(spec: &'a PolicySpec, blob: Blob<'a>) -> Self {
        Self { spec, blob, h: vec![0.0; spec.hidden], c: vec![0.0; spec.hidden] }
    }
    /// Zeroes the recurrent state.
    pub fn reset(&mut self) {
        self.h.fill(0.0);
        self.c.fill(0.0);
    }
    fn t(&self, name: &str) -> &'a [f32] {
        self.blob.tensor(name).unwrap().as_f32().unwrap()
    }
    /// One step; returns the action.
    pub fn step(&mut self, obs: &[f32]) -> Vec<f32> {
        let s = self.spec;
        let (proprio, image) = obs.split_at(s.proprio);
        let mut x = image.to_vec();
        for i in 0..s.encoder.n_conv {
            let input = s.encoder.conv_in(i);
            let (c, h, w) = s.encoder.conv_in(i + 1);
            let mut y = vec![0.0; c * h * w];
            let names = [format!("encoder.conv{i}.weight"), format!("encoder.conv{i}.bias")];
            reference::conv2d(
                self.t(&names[0]),
                self.t(&names[1]),
                s.encoder.convs[i],
                input,
                &x,
                &mut y,
            );
            reference::elu(&mut y);
            x = y;
        }
        let mut f = vec![0.0; s.encoder.out];
        reference::linear(self.t("encoder.fc.weight"), self.t("encoder.fc.bias"), &x, &mut f);
        reference::elu(&mut f);
        let (mean, std) = (self.t("obs_norm.mean"), self.t("obs_norm.std"));
        f.extend(proprio.iter().zip(mean).zip(std).map(|((x, m), s)| (x - m) / (s + NORM_EPS)));
        let (w_ih, w_hh) = (self.t("lstm.weight_ih"), self.t("lstm.weight_hh"));
        let (b_ih, b_hh) = (self.t("lstm.bias_ih"), self.t("lstm.bias_hh"));
        reference::lstm(w_ih, w_hh, b_ih, b_hh, &f, &mut self.h, &mut self.c);
        let mut y = self.h.clone();
        reference::elu(&mut y);
        for (i, out) in [s.mlp[0], s.mlp[1], s.actions].into_iter().enumerate() {
            let mut z = vec![0.0; out];
            reference::linear(
                self.t(&format!("mlp.{i}.weight")),
                self.t(&format!("mlp.{i}.bias")),
                &y,
                &mut z,
            );
            if i < 2 {
                reference::elu(&mut z);
            }
            y = z;
        }
        y
    }
}

/// A deterministic observation for `spec` at step `t`: proprio in ±2, image values in
/// [0.1, 2.9] (plausible depths / heights).
pub fn obs_at(spec: &PolicySpec, t: u64) -> Vec<f32> {
    let mut o = values(1000 + t, spec.proprio, 2.0);
    o.extend(values(2000 + t, spec.encoder.image.len(), 1.0).into_iter().map(|v| 1.5 + 1.4 * v));
    o
}

/// Heap buffers for the shipped navigation student (`ramm_weights::NAV_STUDENT_CPU`), and its
/// 30 Hz control loop built on them.
#[derive(Debug)]
pub struct ShippedStudent {
    memory: Vec<f32>,
    scratch: Vec<f32>,
    obs: Vec<f32>,
}

impl Default for ShippedStudent {
    fn default() -> Self {
        let spec = &NAV_STUDENT_CPU;
        Self {
            memory: vec![0.0; spec.memory_len()],
            scratch: vec![0.0; spec.scratch_len()],
            obs: vec![0.0; spec.obs_len()],
        }
    }
}

impl ShippedStudent {
    /// The shipped student's control loop with `config`, on these buffers.
    pub fn control_loop(&mut self, config: ControlConfig) -> ControlLoop<'static, '_> {
        self.control_loop_of(ramm_weights::NAV_STUDENT_CPU, config)
    }

    /// The control loop of the embedded student `bytes` (f32 or int8) with `config`.
    pub fn control_loop_of(
        &mut self,
        bytes: &'static [u8],
        config: ControlConfig,
    ) -> ControlLoop<'static, '_> {
        self.control_loop_with(bytes, config, Kernels::detect())
    }

    /// [`ShippedStudent::control_loop_of`] stepping with `kernels`.
    pub fn control_loop_with(
        &mut self,
        bytes: &'static [u8],
        config: ControlConfig,
        kernels: Kernels,
    ) -> ControlLoop<'static, '_> {
        let blob = Blob::parse(bytes).expect("the embedded blob parses");
        let policy = Policy::new(&NAV_STUDENT_CPU, &blob, &mut self.memory, &mut self.scratch)
            .expect("the embedded blob is the navigation student")
            .with_kernels(kernels);
        ControlLoop::new(policy, config, &mut self.obs).expect("the buffers fit the student")
    }
}

/// The commands of the embedded student `bytes` (f32 or int8) on the reference input sequence
/// of the golden traces (`ramm_weights::reference`).
pub fn golden_commands(bytes: &'static [u8]) -> Vec<ramm_core::control::Command> {
    golden_commands_with(bytes, Kernels::detect())
}

/// [`golden_commands`] with the student stepping on `kernels`.
pub fn golden_commands_with(
    bytes: &'static [u8],
    kernels: Kernels,
) -> Vec<ramm_core::control::Command> {
    use ramm_weights::reference;
    let mut student = ShippedStudent::default();
    let mut ctl = student.control_loop_with(bytes, reference::CONFIG, kernels);
    let mut depth = vec![0.0; ramm_core::obs::DEPTH_LEN];
    (0..reference::STEPS)
        .map(|step| {
            reference::depth(step, &mut depth);
            let frame = reference::sensor_frame(step, &depth);
            ctl.tick(reference::now(step), &frame, reference::BETA[step])
        })
        .collect()
}

/// [`golden_commands`] as the lines of a golden trace file.
pub fn golden_trace(bytes: &'static [u8]) -> String {
    golden_trace_with(bytes, Kernels::detect())
}

/// [`golden_trace`] with the student stepping on `kernels`.
pub fn golden_trace_with(bytes: &'static [u8], kernels: Kernels) -> String {
    let mut out = String::new();
    for (step, cmd) in golden_commands_with(bytes, kernels).iter().enumerate() {
        ramm_weights::reference::write_golden_line(step, cmd, NAV_STUDENT_CPU.actions, &mut out)
            .expect("writing to a String");
        out.push('\n');
    }
    out
}

/// The golden trace file `file` (in `tests/golden/`); with `RAMM_BLESS=1` (that value only:
/// `0` or an empty value compare as usual), `got` is written to it first.
pub fn golden_file(got: &str, file: &str) -> String {
    // The golden files are the data of the integration tests beside this crate (`tests/golden`).
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../golden").join(file);
    if std::env::var("RAMM_BLESS").as_deref() == Ok("1") {
        std::fs::write(&path, got).expect("writing the golden file");
    }
    std::fs::read_to_string(&path).expect("golden file; RAMM_BLESS=1 to create it")
}

/// The kernel level this test run must exercise: `RAMM_EXPECT_LEVEL` (`baseline`, `avx2`,
/// `avx512-vnni`), or, unset, what this processor offers.
///
/// # Panics
/// On a value that names no level, or a level above what this processor offers (the kernels it
/// names cannot run here, and a test must not pass by skipping them).
pub fn expected_level() -> ramm_core::kernels::Level {
    let value = std::env::var("RAMM_EXPECT_LEVEL").ok();
    ramm_core::kernels::expected_level(value.as_deref()).unwrap_or_else(|e| {
        panic!(
            "RAMM_EXPECT_LEVEL={}: {e} (no emulator here runs AVX-512: QEMU's TCG does not \
             implement it)",
            value.unwrap_or_default()
        )
    })
}
