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

/// A loaded policy, ready to step.
#[derive(Debug)]
pub struct Policy<'w, 'm> {
    spec: &'static PolicySpec,
    norm_mean: &'w [f32],
    norm_std: &'w [f32],
    convs: [Option<Conv2d<'w>>; MAX_CONV],
    fc: Linear<'w>,
    lstm: Lstm<'w>,
    mlp: [Linear<'w>; 3],
    memory: &'m mut [f32],
    scratch: &'m mut [f32],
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
    /// Loads the policy of `spec` from `blob` into the caller's buffers.
    ///
    /// # Errors
    /// - [`PolicyError::Weights`]: wrong architecture id, a missing tensor, a wrong dtype or shape;
    /// - [`PolicyError::NonFiniteWeight`], [`PolicyError::BadNormaliser`]: corrupt values;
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
        let memory = memory.get_mut(..spec.memory_len()).unwrap_or_default();
        let scratch = scratch.get_mut(..spec.scratch_len()).unwrap_or_default();
        let mut p =
            Self { spec, norm_mean, norm_std, convs, fc, lstm, mlp: [m0, m1, m2], memory, scratch };
        let (_, bias) = split(p.memory, 2 * spec.hidden)?;
        p.lstm.fold_bias(b_ih, b_hh, bias)?;
        p.reset();
        Ok(p)
    }

    /// The architecture.
    pub fn spec(&self) -> &'static PolicySpec {
        self.spec
    }

    /// Zeroes the recurrent state `(h, c)` (call at every episode start).
    pub fn reset(&mut self) {
        self.memory.iter_mut().take(2 * self.spec.hidden).for_each(|x| *x = 0.0);
    }

    /// The recurrent state `(h, c)`.
    pub fn state(&self) -> (&[f32], &[f32]) {
        let hn = self.spec.hidden;
        (self.memory.get(..hn).unwrap_or_default(), self.memory.get(hn..2 * hn).unwrap_or_default())
    }

    /// One step: `obs` (`[proprio | image]`, [`PolicySpec::obs_len`]) → the action mean
    /// (`[PolicySpec::actions]`), advancing the recurrent state.
    ///
    /// # Errors
    /// [`PolicyError::Shape`] if `obs` or `action` has the wrong length (checked before any work;
    /// the state is then unchanged).
    pub fn step(&mut self, obs: &[f32], action: &mut [f32]) -> Result<(), PolicyError> {
        let spec = self.spec;
        crate::nn::check_len("policy observation", spec.obs_len(), obs.len())?;
        crate::nn::check_len("policy action", spec.actions, action.len())?;
        let (proprio, image) = obs.split_at_checked(spec.proprio).unwrap_or_default();
        let hn = spec.hidden;
        let enc = &spec.encoder;
        let act = spec.activation_len();
        let (buf_a, rest) = split(self.scratch, act)?;
        let (buf_b, rest) = split(rest, act)?;
        let (cols, rest) = split(rest, enc.max_cols())?;
        let (lstm_in, gates) = split(rest, spec.lstm_input())?;

        // Encoder: conv stack, ping-ponging between buf_a and buf_b; the image is read in place.
        let mut src_is_image = true;
        let mut in_a = false; // where the current activation lives when not the image
        let mut len = image.len();
        for conv in self.convs.iter().flatten() {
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
            Activation::Elu.apply_slice(dst);
            in_a = src_is_image || !in_a;
            src_is_image = false;
            len = out_len;
        }
        let flat: &[f32] = if in_a { buf_a } else { buf_b };
        let (features, normed) = split(lstm_in, enc.out)?;
        self.fc.forward(flat.get(..len).unwrap_or_default(), features)?;
        Activation::Elu.apply_slice(features);

        // Frozen observation normaliser.
        for (((o, &x), &m), &s) in
            normed.iter_mut().zip(proprio).zip(self.norm_mean).zip(self.norm_std)
        {
            *o = (x - m) / (s + NORM_EPS);
        }

        // LSTM.
        let (h, rest) = split(self.memory, hn)?;
        let (c, bias) = split(rest, hn)?;
        self.lstm.step(lstm_in, bias, h, c, gates)?;

        // MLP head: ELU(h) → fc → ELU → fc → ELU → fc.
        let [m0, m1, m2] = &self.mlp;
        let x0 = buf_a.get_mut(..hn).unwrap_or_default();
        x0.iter_mut().zip(h.iter()).for_each(|(x, &v)| *x = v);
        Activation::Elu.apply_slice(x0);
        let x1 = buf_b.get_mut(..m0.outputs()).unwrap_or_default();
        m0.forward(x0, x1)?;
        Activation::Elu.apply_slice(x1);
        let x2 = buf_a.get_mut(..m1.outputs()).unwrap_or_default();
        m1.forward(x1, x2)?;
        Activation::Elu.apply_slice(x2);
        m2.forward(x2, action)?;
        Ok(())
    }
}
