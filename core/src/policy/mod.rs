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

mod f32;
pub(crate) mod int8;

use crate::arch::PolicySpec;
use crate::kernels::Kernels;
use crate::nn::ShapeError;
use crate::weights::{Blob, WeightsError};
use f32::F32Net;
use int8::{self as qnet, QNet};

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
    Quantisation(crate::qnn::QuantError),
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
    /// Index into the activation table (`0..`[`crate::qnn::layout::N_ACTIVATIONS`]).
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
    /// TFLite-style int8 ([`crate::qnn`]).
    Int8,
}

/// A loaded policy, ready to step: f32 or int8, as the blob holds.
#[derive(Debug)]
pub struct Policy<'w, 'm> {
    spec: &'static PolicySpec,
    kernels: Kernels,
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

pub(crate) fn split(buf: &mut [f32], at: usize) -> Result<(&mut [f32], &mut [f32]), PolicyError> {
    buf.split_at_mut_checked(at).ok_or(PolicyError::BufferTooSmall {
        which: "scratch",
        needed: at,
        have: 0,
    })
}

impl<'w, 'm> Policy<'w, 'm> {
    /// Loads the policy of `spec` from `blob` into the caller's buffers. The blob's number
    /// format selects the network: an int8 blob ([`crate::qnn::layout::tensors`]) loads the int8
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
        let net = if blob.is_quantised() {
            Net::Int8(QNet::new(spec, blob)?)
        } else {
            let (net, b_ih, b_hh) = F32Net::new(spec, blob)?;
            let (_, bias) = split(memory, 2 * spec.hidden)?;
            net.lstm.fold_bias(b_ih, b_hh, bias)?;
            Net::F32(net)
        };
        let mut p = Self { spec, kernels: Kernels::detect(), net, memory, scratch };
        p.reset();
        Ok(p)
    }

    /// The same policy stepping with `kernels` instead of the widest this processor offers
    /// (benchmarks compare the families of one machine with it): the same bits, other speed.
    pub fn with_kernels(self, kernels: Kernels) -> Self {
        Self { kernels, ..self }
    }

    /// The architecture.
    pub fn spec(&self) -> &'static PolicySpec {
        self.spec
    }

    /// The kernel families the steps run ([`Kernels::detect`] unless
    /// [`Policy::with_kernels`] chose others).
    pub fn kernels(&self) -> Kernels {
        self.kernels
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
            Net::F32(n) => {
                n.step(self.kernels, spec, self.memory, self.scratch, obs, action, f32_tap)
            }
            Net::Int8(q) => {
                q.step(self.kernels, spec, self.memory, self.scratch, obs, action, i8_tap)
            }
        }
    }
}
