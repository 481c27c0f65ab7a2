//! The f32 network: its layers ([`crate::nn`]) read off a blob, and one step.

use super::{PolicyError, Tap, split};
use crate::arch::{MAX_CONV, PolicySpec};
use crate::kernels::Kernels;
use crate::nn::activation::Activation;
use crate::nn::{Conv2d, Linear, Lstm};
use crate::obs::NORM_EPS;
use crate::weights::{Blob, WeightsError};

/// The f32 network's layers.
#[derive(Debug)]
pub(super) struct F32Net<'w> {
    norm_mean: &'w [f32],
    norm_std: &'w [f32],
    convs: [Option<Conv2d<'w>>; MAX_CONV],
    fc: Linear<'w>,
    pub(super) lstm: Lstm<'w>,
    mlp: [Linear<'w>; 3],
}

fn finite(tensor: &'static str, xs: &[f32]) -> Result<(), PolicyError> {
    if xs.iter().all(|x| x.is_finite()) {
        Ok(())
    } else {
        Err(PolicyError::NonFiniteWeight { tensor })
    }
}

impl<'w> F32Net<'w> {
    /// The layers, and the two LSTM biases to fold into `memory`.
    pub(super) fn new(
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

    #[allow(clippy::too_many_arguments)]
    pub(super) fn step<F: FnMut(Tap, &[f32])>(
        &self,
        k: Kernels,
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
            conv.forward(k, src, dst, cols)?;
            observe(Tap::ConvPre(i), dst);
            Activation::Elu.apply_slice(k, dst);
            observe(Tap::ConvPost(i), dst);
            in_a = src_is_image || !in_a;
            src_is_image = false;
            len = out_len;
        }
        let flat: &[f32] = if in_a { buf_a } else { buf_b };
        let (features, normed) = split(lstm_in, enc.out)?;
        self.fc.forward(k, flat.get(..len).unwrap_or_default(), features)?;
        observe(Tap::FcPre, features);
        Activation::Elu.apply_slice(k, features);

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
        self.lstm.step(k, lstm_in, bias, h, c, gates)?;
        observe(Tap::Hidden, h);

        // MLP head: ELU(h) → fc → ELU → fc → ELU → fc.
        let [m0, m1, m2] = &self.mlp;
        let x0 = buf_a.get_mut(..hn).unwrap_or_default();
        x0.iter_mut().zip(h.iter()).for_each(|(x, &v)| *x = v);
        Activation::Elu.apply_slice(k, x0);
        observe(Tap::MlpIn(0), x0);
        let x1 = buf_b.get_mut(..m0.outputs()).unwrap_or_default();
        m0.forward(k, x0, x1)?;
        observe(Tap::MlpPre(0), x1);
        Activation::Elu.apply_slice(k, x1);
        observe(Tap::MlpIn(1), x1);
        let x2 = buf_a.get_mut(..m1.outputs()).unwrap_or_default();
        m1.forward(k, x1, x2)?;
        observe(Tap::MlpPre(1), x2);
        Activation::Elu.apply_slice(k, x2);
        observe(Tap::MlpIn(2), x2);
        m2.forward(k, x2, action)?;
        Ok(())
    }
}
