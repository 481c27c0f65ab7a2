//! The policies: encoder + LSTM + MLP over borrowed weights, with caller-owned state and scratch.
//!
//! A [`Policy`] is built once from a parsed blob ([`Policy::new`]: architecture, every shape and
//! every weight checked) and then stepped at the control rate ([`Policy::step`]) with no
//! allocation, no panicking path and a data-independent instruction stream. It returns the
//! deterministic action mean; exploration noise exists only in training.
//!
//! ```text
//! obs = [proprio | image]
//! image ──conv─ELU─…─flatten─fc─ELU──▶ f ┐
//! proprio ──(x − μ)/(σ + ε)──────────▶ p ┴▶ LSTM ─▶ h ─ELU─fc─ELU─fc─ELU─fc─▶ action
//! ```
//!
//! Buffers, sized by `const fn`s of the spec so they can be statics:
//! - `memory` — [`PolicySpec::memory_len`] floats that persist between steps: `h`, `c` and the
//!   folded LSTM bias;
//! - `scratch` — [`PolicySpec::scratch_len`] floats reused within a step.

use crate::arch::{MAX_CONV, PolicySpec};
use crate::nn::activation::Activation;
use crate::nn::{Conv2d, Linear, Lstm, ShapeError};
use crate::obs::NORM_EPS;
use crate::quant::net::{self as qnet, QNet};
use crate::weights::{Blob, WeightsError};

/// Why a policy could not be built or stepped.
#[derive(Clone, Copy, Debug, PartialEq)]
#[non_exhaustive]
pub enum PolicyError {
    /// The blob is malformed or does not match the spec.
    Weights(WeightsError),
    /// A layer's shapes do not fit (a spec/blob inconsistency or a wrong-length argument).
    Shape(ShapeError),
    /// A caller buffer is too small.
    BufferTooSmall {
        /// `"memory"` or `"scratch"`.
        which: &'static str,
        /// Floats needed.
        needed: usize,
        /// Floats given.
        have: usize,
    },
    /// A weight is NaN or infinite (corrupt or diverged weights).
    NonFiniteWeight {
        /// The tensor holding it.
        tensor: &'static str,
    },
    /// A normaliser standard deviation is negative.
    BadNormaliser,
    /// A quantised blob's scales, zero points or fixed-point parameters are out of range.
    Quantisation(crate::quant::QuantError),
}

impl From<WeightsError> for PolicyError {
    fn from(e: WeightsError) -> Self {
        PolicyError::Weights(e)
    }
}

impl From<ShapeError> for PolicyError {
    fn from(e: ShapeError) -> Self {
        PolicyError::Shape(e)
    }
}

impl core::fmt::Display for PolicyError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            PolicyError::Weights(e) => write!(f, "weights: {e}"),
            PolicyError::Shape(e) => write!(f, "shape: {e}"),
            PolicyError::BufferTooSmall { which, needed, have } => {
                write!(f, "{which} buffer too small: need {needed} floats, have {have}")
            }
            PolicyError::NonFiniteWeight { tensor } => write!(f, "non-finite weight in {tensor}"),
            PolicyError::BadNormaliser => write!(f, "negative normaliser standard deviation"),
            PolicyError::Quantisation(e) => write!(f, "quantisation: {e}"),
        }
    }
}

impl core::error::Error for PolicyError {}

/// Statically sized buffers for one policy: `Buffers::<{ S.memory_len() }, { S.scratch_len() }>`.
#[derive(Debug)]
pub struct Buffers<const M: usize, const S: usize> {
    /// Persistent state (`h`, `c`, folded bias).
    pub memory: [f32; M],
    /// Per-step scratch.
    pub scratch: [f32; S],
}

impl<const M: usize, const S: usize> Buffers<M, S> {
    /// Zeroed buffers (const, so they can be a `static`).
    pub const fn new() -> Self {
        Self { memory: [0.0; M], scratch: [0.0; S] }
    }
}

impl<const M: usize, const S: usize> Default for Buffers<M, S> {
    fn default() -> Self {
        Self::new()
    }
}

/// A named activation of the network, seen by [`Policy::step_observed`]; its [`Tap::id`] indexes
/// a quantised blob's activation table.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Tap {
    /// The image input.
    Image,
    /// Output of convolution `i`, before its ELU.
    ConvPre(usize),
    /// Output of convolution `i`, after its ELU.
    ConvPost(usize),
    /// The encoder's fc output, before its ELU.
    FcPre,
    /// The LSTM input `[ELU(fc) | normalised proprio]`.
    LstmIn,
    /// The LSTM hidden state after the step.
    Hidden,
    /// Input of MLP layer `k` (after its ELU).
    MlpIn(usize),
    /// Output of MLP layer `k` (`k < 2`), before its ELU.
    MlpPre(usize),
}

impl Tap {
    /// Every tap of a network with `n_conv` convolutions, in forward order.
    pub fn all(n_conv: usize) -> impl Iterator<Item = Tap> {
        let convs = (0..n_conv).flat_map(|i| [Tap::ConvPre(i), Tap::ConvPost(i)]);
        [Tap::Image]
            .into_iter()
            .chain(convs)
            .chain([Tap::FcPre, Tap::LstmIn, Tap::Hidden, Tap::MlpIn(0), Tap::MlpPre(0)])
            .chain([Tap::MlpIn(1), Tap::MlpPre(1), Tap::MlpIn(2)])
    }
    /// Index into the activation table (`0..`[`crate::quant::table::N_ACTIVATIONS`]).
    pub const fn id(self) -> usize {
        match self {
            Tap::Image => 0,
            Tap::ConvPre(i) => 1 + 2 * i,
            Tap::ConvPost(i) => 2 + 2 * i,
            Tap::FcPre => 7,
            Tap::LstmIn => 8,
            Tap::Hidden => 9,
            Tap::MlpIn(k) => 10 + 2 * k,
            Tap::MlpPre(k) => 11 + 2 * k,
        }
    }
}

/// Number format of a loaded policy.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    /// f32 weights and activations.
    F32,
    /// TFLite-style int8 ([`crate::quant`]).
    Int8,
}

/// A loaded policy, ready to step: f32 or int8, as the blob holds.
#[derive(Debug)]
pub struct Policy<'w, 'm> {
    spec: &'static PolicySpec,
    net: Net<'w>,
    memory: &'m mut [f32],
    scratch: &'m mut [f32],
}

#[derive(Debug)]
#[allow(clippy::large_enum_variant)]
enum Net<'w> {
    F32(F32Net<'w>),
    Int8(QNet<'w>),
}

/// The f32 network's layers.
#[derive(Debug)]
struct F32Net<'w> {
    norm_mean: &'w [f32],
    norm_std: &'w [f32],
    convs: [Option<Conv2d<'w>>; MAX_CONV],
    fc: Linear<'w>,
    lstm: Lstm<'w>,
    mlp: [Linear<'w>; 3],
}

fn finite(tensor: &'static str, xs: &[f32]) -> Result<(), PolicyError> {
    if xs.iter().all(|x| x.is_finite()) {
        Ok(())
    } else {
        Err(PolicyError::NonFiniteWeight { tensor })
    }
}

fn split(buf: &mut [f32], at: usize) -> Result<(&mut [f32], &mut [f32]), PolicyError> {
    buf.split_at_mut_checked(at).ok_or(PolicyError::BufferTooSmall {
        which: "scratch",
        needed: at,
        have: 0,
    })
}

impl<'w, 'm> Policy<'w, 'm> {
    /// Loads the policy of `spec` from `blob` into the caller's buffers. The blob's number
    /// format selects the network: an int8 blob ([`crate::quant::table::tensors`]) loads the int8
    /// network, an f32 blob ([`PolicySpec::tensors`]) the f32 one; both use the same buffers.
    ///
    /// # Errors
    /// - [`PolicyError::Weights`]: wrong architecture id, a missing tensor, a wrong dtype or shape;
    /// - [`PolicyError::NonFiniteWeight`], [`PolicyError::BadNormaliser`],
    ///   [`PolicyError::Quantisation`]: corrupt values;
    /// - [`PolicyError::BufferTooSmall`]: `memory` or `scratch` shorter than the spec needs.
    pub fn new(
        spec: &'static PolicySpec,
        blob: &Blob<'w>,
        memory: &'m mut [f32],
        scratch: &'m mut [f32],
    ) -> Result<Self, PolicyError> {
        blob.check_arch(spec)?;
        if memory.len() < spec.memory_len() {
            return Err(PolicyError::BufferTooSmall {
                which: "memory",
                needed: spec.memory_len(),
                have: memory.len(),
            });
        }
        if scratch.len() < spec.scratch_len() {
            return Err(PolicyError::BufferTooSmall {
                which: "scratch",
                needed: spec.scratch_len(),
                have: scratch.len(),
            });
        }
        let memory = memory.get_mut(..spec.memory_len()).unwrap_or_default();
        let scratch = scratch.get_mut(..spec.scratch_len()).unwrap_or_default();
        let net = if qnet::is_quantised(blob) {
            Net::Int8(QNet::new(spec, blob)?)
        } else {
            let (net, b_ih, b_hh) = F32Net::new(spec, blob)?;
            let (_, bias) = split(memory, 2 * spec.hidden)?;
            net.lstm.fold_bias(b_ih, b_hh, bias)?;
            Net::F32(net)
        };
        let mut p = Self { spec, net, memory, scratch };
        p.reset();
        Ok(p)
    }

    /// The architecture.
    pub fn spec(&self) -> &'static PolicySpec {
        self.spec
    }

    /// The number format the blob selected.
    pub fn format(&self) -> Format {
        match self.net {
            Net::F32(_) => Format::F32,
            Net::Int8(_) => Format::Int8,
        }
    }

    /// `(scale, zero point)` of an activation of an int8 policy; `None` for f32.
    pub fn qparams(&self, tap: Tap) -> Option<(f32, i32)> {
        match &self.net {
            Net::F32(_) => None,
            Net::Int8(q) => Some(q.qparams(tap)),
        }
    }

    /// Zeroes the recurrent state `(h, c)` (call at every episode start). For int8 the
    /// hidden state is set to its zero point (real 0).
    pub fn reset(&mut self) {
        let hn = self.spec.hidden;
        match &self.net {
            Net::F32(_) => self.memory.iter_mut().take(2 * hn).for_each(|x| *x = 0.0),
            Net::Int8(q) => {
                let (_, z) = q.qparams(Tap::Hidden);
                let (c, h) = qnet::state_mut(self.memory, hn);
                c.fill(0);
                h.fill(z as i8);
            }
        }
    }

    /// The recurrent state `(h, c)` as reals, written into `h` and `c` (`[H]` each; the int8
    /// state dequantised).
    ///
    /// # Errors
    /// [`PolicyError::Shape`] unless both are `H` long.
    pub fn state(&self, h: &mut [f32], c: &mut [f32]) -> Result<(), PolicyError> {
        let hn = self.spec.hidden;
        crate::nn::check_len("state h", hn, h.len())?;
        crate::nn::check_len("state c", hn, c.len())?;
        match &self.net {
            Net::F32(_) => {
                let m: &[f32] = self.memory;
                h.copy_from_slice(m.get(..hn).unwrap_or_default());
                c.copy_from_slice(m.get(hn..2 * hn).unwrap_or_default());
            }
            Net::Int8(q) => {
                let (s, z) = q.qparams(Tap::Hidden);
                let cs = 1.0 / (1u32 << q.cell_frac()) as f32;
                let (cq, hq) = qnet::state(self.memory, hn);
                h.iter_mut().zip(hq).for_each(|(o, &v)| *o = s * (i32::from(v) - z) as f32);
                c.iter_mut().zip(cq).for_each(|(o, &v)| *o = cs * f32::from(v));
            }
        }
        Ok(())
    }

    /// One step: `obs` (`[proprio | image]`, [`PolicySpec::obs_len`]) → the action mean
    /// (`[PolicySpec::actions]`), advancing the recurrent state.
    ///
    /// # Errors
    /// [`PolicyError::Shape`] if `obs` or `action` has the wrong length (checked before any work;
    /// the state is then unchanged).
    pub fn step(&mut self, obs: &[f32], action: &mut [f32]) -> Result<(), PolicyError> {
        self.step_observed(obs, action, |_, _| {}, |_, _| {})
    }

    /// [`Policy::step`], showing every named activation to `f32_tap` (f32 network) or
    /// `i8_tap` (int8 network) as it is computed — calibration and per-layer error analysis
    /// look through these. With no-op closures it compiles to [`Policy::step`].
    ///
    /// # Errors
    /// As [`Policy::step`].
    pub fn step_observed<F, Q>(
        &mut self,
        obs: &[f32],
        action: &mut [f32],
        f32_tap: F,
        i8_tap: Q,
    ) -> Result<(), PolicyError>
    where
        F: FnMut(Tap, &[f32]),
        Q: FnMut(Tap, &[i8]),
    {
        let spec = self.spec;
        crate::nn::check_len("policy observation", spec.obs_len(), obs.len())?;
        crate::nn::check_len("policy action", spec.actions, action.len())?;
        match &self.net {
            Net::F32(n) => n.step(spec, self.memory, self.scratch, obs, action, f32_tap),
            Net::Int8(q) => q.step(spec, self.memory, self.scratch, obs, action, i8_tap),
        }
    }
}

impl<'w> F32Net<'w> {
    /// The layers, and the two LSTM biases to fold into `memory`.
    fn new(
        spec: &'static PolicySpec,
        blob: &Blob<'w>,
    ) -> Result<(Self, &'w [f32], &'w [f32]), PolicyError> {
        let (table, n) = spec.tensors();
        let mut it = table.iter().take(n);
        let mut next = || -> Result<&'w [f32], PolicyError> {
            let desc = it.next().ok_or(PolicyError::Weights(WeightsError::BadTable))?;
            let t = blob.f32_tensor(desc)?;
            finite(desc.name, t)?;
            Ok(t)
        };
        let norm_mean = next()?;
        let norm_std = next()?;
        if norm_std.iter().any(|&s| s < 0.0) {
            return Err(PolicyError::BadNormaliser);
        }
        let enc = &spec.encoder;
        let mut convs = [None; MAX_CONV];
        for (i, (slot, cs)) in convs.iter_mut().zip(enc.convs.iter()).take(enc.n_conv).enumerate() {
            let w = next()?;
            let b = next()?;
            *slot = Some(Conv2d::new(w, b, *cs, enc.conv_in(i))?);
        }
        let fc = Linear::new(next()?, next()?, enc.flat_len(), enc.out)?;
        let lstm = Lstm::new(next()?, next()?, spec.lstm_input(), spec.hidden)?;
        let (b_ih, b_hh) = (next()?, next()?);
        let m0 = Linear::new(next()?, next()?, spec.hidden, spec.mlp[0])?;
        let m1 = Linear::new(next()?, next()?, spec.mlp[0], spec.mlp[1])?;
        let m2 = Linear::new(next()?, next()?, spec.mlp[1], spec.actions)?;
        if blob.tensor_count() != n {
            return Err(PolicyError::Weights(WeightsError::WrongTensorCount {
                expected: n,
                found: blob.tensor_count(),
            }));
        }
        Ok((Self { norm_mean, norm_std, convs, fc, lstm, mlp: [m0, m1, m2] }, b_ih, b_hh))
    }

    fn step<F: FnMut(Tap, &[f32])>(
        &self,
        spec: &PolicySpec,
        memory: &mut [f32],
        scratch: &mut [f32],
        obs: &[f32],
        action: &mut [f32],
        mut observe: F,
    ) -> Result<(), PolicyError> {
        let (proprio, image) = obs.split_at_checked(spec.proprio).unwrap_or_default();
        let hn = spec.hidden;
        let enc = &spec.encoder;
        let act = spec.activation_len();
        let (buf_a, rest) = split(scratch, act)?;
        let (buf_b, rest) = split(rest, act)?;
        let (cols, rest) = split(rest, enc.max_conv_scratch())?;
        let (lstm_in, gates) = split(rest, spec.lstm_input())?;
        observe(Tap::Image, image);

        // Encoder: conv stack, ping-ponging between buf_a and buf_b; the image is read in place.
        let mut src_is_image = true;
        let mut in_a = false; // where the current activation lives when not the image
        let mut len = image.len();
        for (i, conv) in self.convs.iter().flatten().enumerate() {
            let (c, h, w) = conv.output();
            let out_len = c * h * w;
            let (src, dst): (&[f32], &mut [f32]) = if src_is_image {
                (image, buf_a.get_mut(..out_len).unwrap_or_default())
            } else if in_a {
                (buf_a.get(..len).unwrap_or_default(), buf_b.get_mut(..out_len).unwrap_or_default())
            } else {
                (buf_b.get(..len).unwrap_or_default(), buf_a.get_mut(..out_len).unwrap_or_default())
            };
            conv.forward(src, dst, cols)?;
            observe(Tap::ConvPre(i), dst);
            Activation::Elu.apply_slice(dst);
            observe(Tap::ConvPost(i), dst);
            in_a = src_is_image || !in_a;
            src_is_image = false;
            len = out_len;
        }
        let flat: &[f32] = if in_a { buf_a } else { buf_b };
        let (features, normed) = split(lstm_in, enc.out)?;
        self.fc.forward(flat.get(..len).unwrap_or_default(), features)?;
        observe(Tap::FcPre, features);
        Activation::Elu.apply_slice(features);

        // Frozen observation normaliser.
        for (((o, &x), &m), &s) in
            normed.iter_mut().zip(proprio).zip(self.norm_mean).zip(self.norm_std)
        {
            *o = (x - m) / (s + NORM_EPS);
        }
        observe(Tap::LstmIn, lstm_in);

        // LSTM.
        let (h, rest) = split(memory, hn)?;
        let (c, bias) = split(rest, hn)?;
        self.lstm.step(lstm_in, bias, h, c, gates)?;
        observe(Tap::Hidden, h);

        // MLP head: ELU(h) → fc → ELU → fc → ELU → fc.
        let [m0, m1, m2] = &self.mlp;
        let x0 = buf_a.get_mut(..hn).unwrap_or_default();
        x0.iter_mut().zip(h.iter()).for_each(|(x, &v)| *x = v);
        Activation::Elu.apply_slice(x0);
        observe(Tap::MlpIn(0), x0);
        let x1 = buf_b.get_mut(..m0.outputs()).unwrap_or_default();
        m0.forward(x0, x1)?;
        observe(Tap::MlpPre(0), x1);
        Activation::Elu.apply_slice(x1);
        observe(Tap::MlpIn(1), x1);
        let x2 = buf_a.get_mut(..m1.outputs()).unwrap_or_default();
        m1.forward(x1, x2)?;
        observe(Tap::MlpPre(1), x2);
        Activation::Elu.apply_slice(x2);
        observe(Tap::MlpIn(2), x2);
        m2.forward(x2, action)?;
        Ok(())
    }
}
