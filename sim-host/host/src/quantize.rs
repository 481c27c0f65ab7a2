//! Post-training int8 quantisation of a policy: calibration on recorded episodes, the int8 blob
//! (`ramm_core::quant`), and its error against f32.
//!
//! 1. **Record**: the f32 student drives calibration episodes on the deployment path
//!    ([`student_episode`]: control loop, HAL, simulator) at β spread over its range; every
//!    observation it stepped on is kept, episode by episode.
//! 2. **Calibrate**: the f32 network replays each episode from a reset state and
//!    [`Policy::step_observed`](ramm_core::policy::Policy::step_observed) reports every
//!    activation; the range of each ([`Tap`]), and the largest `|c|` of the LSTM cell, are kept
//!    ([`Ranges`]).
//! 3. **Quantise** ([`quantize`]): asymmetric int8 per activation from its range (widened to hold
//!    0), symmetric per-channel int8 weights, int32 biases with the input zero point folded in,
//!    Q31 multipliers, ELU tables, the cell's fraction bits from its range.
//! 4. **Compare** ([`compare`]): on other recorded episodes the f32 and int8 networks step in
//!    lockstep on the same observations; per activation, the int8 value's distance from the
//!    f32 value quantised with the same parameters (in LSBs), and the action error.

use crate::hal_sim::{EpisodeId, StudentBuffers, student_episode};
use crate::policy_file::PolicyBuffers;
use anyhow::{Context, Result, bail};
use ramm_core::arch::PolicySpec;
use ramm_core::math::elu;
use ramm_core::policy::{Format, Tap};
use ramm_core::qnn::layout::{N_ACTIVATIONS, blob_len, tensors};
use ramm_core::qnn::quantize_multiplier;
use ramm_core::weights::{Blob, BlobWriter};
use ramm_sim::env::config::NavConfig;
use rayon::prelude::*;
use std::sync::Arc;

/// Observed range of every activation and of the LSTM cell.
#[derive(Clone, Debug, PartialEq)]
pub struct Ranges {
    /// Smallest value per [`Tap::id`].
    pub lo: [f32; N_ACTIVATIONS],
    /// Largest value per [`Tap::id`].
    pub hi: [f32; N_ACTIVATIONS],
    /// Largest `|c|` of the cell state.
    pub cell: f32,
    /// Policy steps observed.
    pub frames: u64,
}

impl Default for Ranges {
    fn default() -> Self {
        Self {
            lo: [f32::INFINITY; N_ACTIVATIONS],
            hi: [f32::NEG_INFINITY; N_ACTIVATIONS],
            cell: 0.0,
            frames: 0,
        }
    }
}

impl Ranges {
    fn merge(mut self, o: &Ranges) -> Self {
        for i in 0..N_ACTIVATIONS {
            self.lo[i] = self.lo[i].min(o.lo[i]);
            self.hi[i] = self.hi[i].max(o.hi[i]);
        }
        self.cell = self.cell.max(o.cell);
        self.frames += o.frames;
        self
    }
    fn see(&mut self, tap: Tap, xs: &[f32]) {
        let i = tap.id();
        for &x in xs {
            self.lo[i] = self.lo[i].min(x);
            self.hi[i] = self.hi[i].max(x);
        }
    }
}

/// One recorded episode: the observations the policy stepped on, in order.
pub type Episode = Vec<Vec<f32>>;

/// Which episodes to record: `episodes` navigation episodes of `seed` at `level`, β spread
/// evenly over `beta_range` (episode `k` at `lo + (hi − lo)·k/(episodes − 1)`).
#[derive(Clone, Debug)]
pub struct Recording {
    /// The task configuration.
    pub cfg: Arc<NavConfig>,
    /// Curriculum level.
    pub level: u32,
    /// Episode seed (keep it away from the evaluation's).
    pub seed: u64,
    /// Episodes.
    pub episodes: u64,
    /// β range of the policy.
    pub beta_range: (f32, f32),
}

impl Recording {
    /// `episodes` episodes of `seed` at the top curriculum level of the default navigation task
    /// (the evaluation's task, other seeds; the reward weights of its schedule's start, which
    /// calibration does not read).
    pub fn top_level(seed: u64, episodes: u64, beta_range: (f32, f32)) -> Self {
        let base = NavConfig::default();
        Self {
            cfg: Arc::new(crate::eval::nav_config_at(&base, 0)),
            level: base.levels - 1,
            seed,
            episodes,
            beta_range,
        }
    }

    fn beta(&self, k: u64) -> f32 {
        let (lo, hi) = self.beta_range;
        if self.episodes <= 1 {
            return lo;
        }
        lo + (hi - lo) * k as f32 / (self.episodes - 1) as f32
    }

    /// Plays episode `k` with the f32 navigation student `driver` (`nav-student-cpu`, the
    /// deployment path) and returns its observations.
    ///
    /// # Errors
    /// A blob that does not load, or a backend error.
    pub fn record(&self, driver: &Blob<'_>, k: u64) -> Result<Episode> {
        let mut frames = Vec::new();
        let mut keep = |o: &[f32]| frames.push(o.to_vec());
        let id = EpisodeId::new(self.level, self.seed, k, self.beta(k));
        let mut buffers = StudentBuffers::new(&ramm_core::arch::NAV_STUDENT_CPU);
        student_episode::<ramm_sim::env::nav::NavTask>(
            &self.cfg,
            id,
            driver,
            self.beta_range,
            &mut buffers,
            None,
            Some(&mut keep),
        )?;
        Ok(frames)
    }
}

/// The activation ranges of the f32 policy `blob` over the episodes of `rec`, recorded with
/// the navigation student `driver` (the policy itself when it is that student; any student
/// spec sees the same observations), played in parallel, each replayed from a reset state.
///
/// # Errors
/// A blob that is not an f32 `spec` policy, or an episode that fails.
pub fn calibrate(
    spec: &'static PolicySpec,
    blob: &Blob<'_>,
    driver: &Blob<'_>,
    rec: &Recording,
) -> Result<Ranges> {
    let per_episode: Vec<Ranges> = (0..rec.episodes)
        .into_par_iter()
        .map(|k| {
            let episode = rec.record(driver, k)?;
            let mut buffers = PolicyBuffers::new(spec);
            let mut p = buffers.policy(blob).context(spec.name())?;
            if p.format() != Format::F32 {
                bail!("calibration needs the f32 policy");
            }
            let mut r = Ranges::default();
            let (mut h, mut c) = (vec![0.0; spec.hidden], vec![0.0; spec.hidden]);
            let mut action = vec![0.0; spec.actions];
            for obs in &episode {
                p.step_observed(obs, &mut action, |t, xs| r.see(t, xs), |_, _| {})?;
                p.state(&mut h, &mut c)?;
                r.cell = c.iter().fold(r.cell, |m, &v| m.max(v.abs()));
                r.frames += 1;
            }
            Ok(r)
        })
        .collect::<Result<_>>()?;
    Ok(per_episode.iter().fold(Ranges::default(), |a, r| a.merge(r)))
}

/// Asymmetric int8 `(scale, zero point)` of the range `[lo, hi]`, widened to contain 0.
pub fn qparams(lo: f32, hi: f32) -> (f32, i32) {
    let (lo, hi) = (f64::from(lo.min(0.0)), f64::from(hi.max(0.0)));
    let span = (hi - lo).max(1e-6);
    let s = span / 255.0;
    let z = (-128.0 - lo / s).round().clamp(-128.0, 127.0) as i32;
    (s as f32, z)
}

/// Symmetric per-row int8 weights of `w [rows, cols]`: the values and one scale per row.
fn quantize_rows(w: &[f32], cols: usize) -> (Vec<i8>, Vec<f64>) {
    let mut q = Vec::with_capacity(w.len());
    let mut scales = Vec::new();
    for row in w.chunks_exact(cols) {
        let m = row.iter().fold(0.0f64, |m, &v| m.max(f64::from(v).abs()));
        let s = if m > 0.0 { m / 127.0 } else { 1.0 };
        q.extend(row.iter().map(|&v| (f64::from(v) / s).round().clamp(-127.0, 127.0) as i8));
        scales.push(s);
    }
    (q, scales)
}

/// A dense layer (conv or linear) in integer form.
struct QLayer {
    weight: Vec<i8>,
    bias: Vec<i32>,
    multiplier: Vec<i32>,
    shift: Vec<i32>,
    /// `s_in · s_w[c]`: the real scale of each accumulator.
    acc_scale: Vec<f64>,
}

fn round_i32(v: f64, what: &str) -> Result<i32> {
    let r = v.round();
    if !(f64::from(i32::MIN)..=f64::from(i32::MAX)).contains(&r) {
        bail!("{what}: {v} does not fit int32");
    }
    Ok(r as i32)
}

/// Quantises `W [out, in]`, `b [out]` for an input at `(s_in, z_in)` and accumulators
/// requantised to `s_out` (`None`: no requantisation, the output layer).
fn layer(
    w: &[f32],
    b: &[f32],
    cols: usize,
    (s_in, z_in): (f32, i32),
    s_out: Option<f32>,
    what: &str,
) -> Result<QLayer> {
    let (weight, sw) = quantize_rows(w, cols);
    let s_in = f64::from(s_in);
    let mut l = QLayer {
        weight: Vec::new(),
        bias: Vec::new(),
        multiplier: Vec::new(),
        shift: Vec::new(),
        acc_scale: Vec::new(),
    };
    for ((row, &s), &bias) in weight.chunks_exact(cols).zip(&sw).zip(b) {
        let acc_s = s_in * s;
        let sum: i64 = row.iter().map(|&v| i64::from(v)).sum();
        let folded = (f64::from(bias) / acc_s).round() - f64::from(z_in) * sum as f64;
        l.bias.push(round_i32(folded, what)?);
        if let Some(so) = s_out {
            let (m, sh) = quantize_multiplier(acc_s / f64::from(so));
            l.multiplier.push(m);
            l.shift.push(sh);
        }
        l.acc_scale.push(acc_s);
    }
    l.weight = weight;
    Ok(l)
}

/// The ELU table from the quantisation `from` to `to`.
fn elu_table((s0, z0): (f32, i32), (s1, z1): (f32, i32)) -> [i8; 256] {
    std::array::from_fn(|i| {
        let q = i as i32 - 128;
        let x = f64::from(s0) * f64::from(q - z0);
        let y = f64::from(elu(x as f32));
        ((y / f64::from(s1)).round() + f64::from(z1)).clamp(-128.0, 127.0) as i8
    })
}

/// Fraction bits of an int16 cell that holds `|c| ≤ max_abs` with a 10 % margin.
pub fn cell_frac(max_abs: f32) -> i32 {
    let m = f64::from(max_abs.max(1e-3)) * 1.1;
    (15 - m.log2().ceil() as i32).clamp(0, 15)
}

/// The activation quantisation chosen from `r`, indexed by [`Tap::id`].
pub fn activation_qparams(spec: &PolicySpec, r: &Ranges) -> [(f32, i32); N_ACTIVATIONS] {
    let mut q = [(1.0f32, 0i32); N_ACTIVATIONS];
    for t in Tap::all(spec.encoder.n_conv) {
        let i = t.id();
        if r.lo[i].is_finite() && r.hi[i].is_finite() {
            q[i] = qparams(r.lo[i], r.hi[i]);
        }
    }
    q
}

/// The int8 blob of the f32 policy `blob` with the ranges `r`.
///
/// # Errors
/// A blob that is not an f32 `spec` policy, a range never observed, or a bias that does not fit
/// int32.
pub fn quantize(spec: &'static PolicySpec, blob: &Blob<'_>, r: &Ranges) -> Result<Vec<u8>> {
    blob.check_spec(spec).context("the f32 blob")?;
    for t in Tap::all(spec.encoder.n_conv) {
        if !(r.lo[t.id()].is_finite() && r.hi[t.id()].is_finite()) {
            bail!("activation {t:?} was never observed");
        }
    }
    let f = |name: &str| -> Result<&[f32]> {
        blob.tensor(name).and_then(|t| t.as_f32()).with_context(|| name.to_string())
    };
    let q = activation_qparams(spec, r);
    let qp = |t: Tap| q[t.id()];
    let (table, n) = tensors(spec);
    let len = blob_len(spec);
    let mut store = vec![0u128; len.div_ceil(16)];
    let buf: &mut [u8] = &mut bytemuck::cast_slice_mut(&mut store)[..len];
    let mut w = BlobWriter::new(buf, spec.fingerprint(), n)?;
    let mut descs = table.iter().take(n);
    let mut put = |bytes: &[u8]| -> Result<()> {
        let d = descs.next().context("tensor table")?;
        w.add_raw(d.name, d.dtype, d.dims(), bytes).context(d.name)
    };
    let i32b = |v: &[i32]| bytemuck::cast_slice::<i32, u8>(v).to_vec();
    let i8b = |v: &[i8]| bytemuck::cast_slice::<i8, u8>(v).to_vec();
    let f32b = |v: &[f32]| bytemuck::cast_slice::<f32, u8>(v).to_vec();
    let put_layer = |put: &mut dyn FnMut(&[u8]) -> Result<()>, l: &QLayer, t: Option<[i8; 256]>| {
        put(&i8b(&l.weight))?;
        put(&i32b(&l.bias))?;
        put(&i32b(&l.multiplier))?;
        put(&i32b(&l.shift))?;
        if let Some(t) = t {
            put(&i8b(&t))?;
        }
        Ok::<(), anyhow::Error>(())
    };

    put(&f32b(f("obs_norm.mean")?))?;
    put(&f32b(f("obs_norm.std")?))?;
    put(&f32b(&q.map(|(s, _)| s)))?;
    put(&i32b(&q.map(|(_, z)| z)))?;
    let enc = &spec.encoder;
    let conv_names = spec.tensors().0;
    for i in 0..enc.n_conv {
        let (ci, _, _) = enc.conv_in(i);
        let c = &enc.convs[i];
        let taps = ci * c.kernel_h * c.kernel_w;
        let input = if i == 0 { qp(Tap::Image) } else { qp(Tap::ConvPost(i - 1)) };
        let (wn, bn) = (conv_names[2 + 2 * i].name, conv_names[3 + 2 * i].name);
        let l = layer(f(wn)?, f(bn)?, taps, input, Some(qp(Tap::ConvPre(i)).0), wn)?;
        put_layer(&mut put, &l, Some(elu_table(qp(Tap::ConvPre(i)), qp(Tap::ConvPost(i)))))?;
    }
    let fc_in = qp(Tap::ConvPost(enc.n_conv - 1));
    let l = layer(
        f("encoder.fc.weight")?,
        f("encoder.fc.bias")?,
        enc.flat_len(),
        fc_in,
        Some(qp(Tap::FcPre).0),
        "encoder.fc",
    )?;
    put_layer(&mut put, &l, Some(elu_table(qp(Tap::FcPre), qp(Tap::LstmIn))))?;

    // LSTM: both products requantised to the Q3.12 gate scale.
    let gate_scale = 1.0f32 / 4096.0;
    let b_ih = f("lstm.bias_ih")?;
    let b_hh = f("lstm.bias_hh")?;
    let folded: Vec<f32> = b_ih.iter().zip(b_hh).map(|(a, b)| a + b).collect();
    let zeros = vec![0.0f32; spec.gates()];
    let (x, hq) = (qp(Tap::LstmIn), qp(Tap::Hidden));
    let ih = layer(f("lstm.weight_ih")?, &folded, spec.lstm_input(), x, Some(gate_scale), "ih")?;
    let hh = layer(f("lstm.weight_hh")?, &zeros, spec.hidden, hq, Some(gate_scale), "hh")?;
    put(&i8b(&ih.weight))?;
    put(&i8b(&hh.weight))?;
    put(&i32b(&ih.bias))?;
    put(&i32b(&hh.bias))?;
    put(&i32b(&ih.multiplier))?;
    put(&i32b(&ih.shift))?;
    put(&i32b(&hh.multiplier))?;
    put(&i32b(&hh.shift))?;
    let frac = cell_frac(r.cell);
    let (hm, hs) = quantize_multiplier((-30f64).exp2() / f64::from(hq.0));
    put(&i32b(&[frac, hm, hs]))?;
    put(&i8b(&elu_table(hq, qp(Tap::MlpIn(0)))))?;

    for k in 0..2 {
        let (inputs, wn, bn) = (
            if k == 0 { spec.hidden } else { spec.mlp[0] },
            format!("mlp.{k}.weight"),
            format!("mlp.{k}.bias"),
        );
        let l =
            layer(f(&wn)?, f(&bn)?, inputs, qp(Tap::MlpIn(k)), Some(qp(Tap::MlpPre(k)).0), &wn)?;
        put_layer(&mut put, &l, Some(elu_table(qp(Tap::MlpPre(k)), qp(Tap::MlpIn(k + 1)))))?;
    }
    let l =
        layer(f("mlp.2.weight")?, f("mlp.2.bias")?, spec.mlp[1], qp(Tap::MlpIn(2)), None, "mlp.2")?;
    put(&i8b(&l.weight))?;
    put(&i32b(&l.bias))?;
    put(&f32b(&l.acc_scale.iter().map(|&s| s as f32).collect::<Vec<_>>()))?;
    let used = w.finish()?;
    let bytes = bytemuck::cast_slice::<u128, u8>(&store)[..used].to_vec();
    Blob::parse(&bytes).context("written int8 blob")?;
    Ok(bytes)
}

/// Error of the int8 network against the f32 one over recorded episodes.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Errors {
    /// Largest |int8 − quantise(f32)| per activation, in LSBs of that activation.
    pub lsb_max: [u32; N_ACTIVATIONS],
    /// Sum of the same (for the mean).
    pub lsb_sum: [u64; N_ACTIVATIONS],
    /// Elements compared per activation.
    pub count: [u64; N_ACTIVATIONS],
    /// Largest absolute action error, per action.
    pub action_max: Vec<f64>,
    /// Sum of absolute action errors, per action.
    pub action_sum: Vec<f64>,
    /// Largest absolute f32 action, per action (for scale).
    pub action_abs: Vec<f64>,
    /// Steps compared.
    pub steps: u64,
}

impl Errors {
    fn new(actions: usize) -> Self {
        Self {
            action_max: vec![0.0; actions],
            action_sum: vec![0.0; actions],
            action_abs: vec![0.0; actions],
            ..Default::default()
        }
    }
    fn merge(mut self, o: &Errors) -> Self {
        for i in 0..N_ACTIVATIONS {
            self.lsb_max[i] = self.lsb_max[i].max(o.lsb_max[i]);
            self.lsb_sum[i] += o.lsb_sum[i];
            self.count[i] += o.count[i];
        }
        for a in 0..self.action_max.len() {
            self.action_max[a] = self.action_max[a].max(o.action_max[a]);
            self.action_sum[a] += o.action_sum[a];
            self.action_abs[a] = self.action_abs[a].max(o.action_abs[a]);
        }
        self.steps += o.steps;
        self
    }
    /// Mean LSB error of activation `t`.
    pub fn lsb_mean(&self, t: Tap) -> f64 {
        self.lsb_sum[t.id()] as f64 / self.count[t.id()].max(1) as f64
    }
    /// Mean absolute error of action `a`.
    pub fn action_mean(&self, a: usize) -> f64 {
        self.action_sum[a] / self.steps.max(1) as f64
    }
}

/// Steps the f32 policy `f32_blob` and the int8 policy `q_blob` in lockstep over the episodes of
/// `rec` (recorded with `driver`, as for [`calibrate`]) and measures their differences.
///
/// # Errors
/// Blobs that do not load as `spec`, or an episode that fails.
pub fn compare(
    spec: &'static PolicySpec,
    f32_blob: &Blob<'_>,
    q_blob: &Blob<'_>,
    driver: &Blob<'_>,
    rec: &Recording,
) -> Result<Errors> {
    let per: Vec<Errors> = (0..rec.episodes)
        .into_par_iter()
        .map(|k| {
            let episode = rec.record(driver, k)?;
            let (mut b0, mut b1) = (PolicyBuffers::new(spec), PolicyBuffers::new(spec));
            let mut pf = b0.policy(f32_blob).context(spec.name())?;
            let mut pq = b1.policy(q_blob).context(spec.name())?;
            if pq.format() != Format::Int8 {
                bail!("the second blob is not int8");
            }
            let mut qparams = [(1.0f32, 0i32); N_ACTIVATIONS];
            for t in Tap::all(spec.encoder.n_conv) {
                qparams[t.id()] = pq.qparams(t).context("int8 policy")?;
            }
            let mut e = Errors::new(spec.actions);
            let mut taps: Vec<Vec<f32>> = vec![Vec::new(); N_ACTIVATIONS];
            let (mut af, mut aq) = (vec![0.0; spec.actions], vec![0.0; spec.actions]);
            for obs in &episode {
                pf.step_observed(
                    obs,
                    &mut af,
                    |t, xs| {
                        let v = &mut taps[t.id()];
                        v.clear();
                        v.extend_from_slice(xs);
                    },
                    |_, _| {},
                )?;
                pq.step_observed(
                    obs,
                    &mut aq,
                    |_, _| {},
                    |t, qs| {
                        let i = t.id();
                        let (s, z) = qparams[i];
                        for (&q, &x) in qs.iter().zip(&taps[i]) {
                            let r = ((f64::from(x) / f64::from(s)).round() + f64::from(z))
                                .clamp(-128.0, 127.0) as i32;
                            let d = (i32::from(q) - r).unsigned_abs();
                            e.lsb_max[i] = e.lsb_max[i].max(d);
                            e.lsb_sum[i] += u64::from(d);
                            e.count[i] += 1;
                        }
                    },
                )?;
                for (a, (&x, &y)) in af.iter().zip(&aq).enumerate() {
                    let d = f64::from(x - y).abs();
                    e.action_max[a] = e.action_max[a].max(d);
                    e.action_sum[a] += d;
                    e.action_abs[a] = e.action_abs[a].max(f64::from(x).abs());
                }
                e.steps += 1;
            }
            Ok(e)
        })
        .collect::<Result<_>>()?;
    Ok(per.iter().fold(Errors::new(spec.actions), |a, e| a.merge(e)))
}
