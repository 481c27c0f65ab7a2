//! The int8 policy network: the blob layout of a quantised policy and its forward pass.
//!
//! Same architecture as the f32 network ([`crate::policy`]), same data flow:
//!
//! ```text
//! image ─q─conv─T─…─conv─T─fc─T─▶ x[..E] ┐
//! proprio ─(x − μ)/(σ + ε)─q──▶ x[E..]   ┴▶ LSTM ─▶ h ─T─fc─T─fc─T─fc─▶ acc · s ─▶ action
//! ```
//!
//! `q` quantises f32 to int8, `T` is an ELU table. The activation quantisations live in two
//! tensors indexed by [`Tap::id`]: `quant.scale` (f32) and `quant.zero_point` (i32).
//!
//! Buffers are the f32 policy's, reinterpreted: `memory` holds the int16 cell and the int8
//! hidden state, `scratch` the int16 gates and the int8 activations, columns and LSTM input.

use super::{PolicyError, Tap};
use crate::arch::{MAX_CONV, PolicySpec};
use crate::kernels::Kernels;
use crate::obs::NORM_EPS;
use crate::qnn::dot::{dot_i8_i16, widen};
use crate::qnn::layout::{self, CONV_Q, MAX_QTENSORS, MLP_Q, QDesc, tensors};
use crate::qnn::{CellParams, QConv2d, QLinear, QLstm, QuantError, Requant, Table};
use crate::weights::{Blob, TensorView, WeightsError};

/// A loaded int8 network (weights borrowed from the blob).
#[derive(Clone, Copy, Debug)]
pub struct QNet<'w> {
    norm_mean: &'w [f32],
    norm_std: &'w [f32],
    scale: &'w [f32],
    zero_point: &'w [i32],
    convs: [Option<(QConv2d<'w>, Table<'w>)>; MAX_CONV],
    fc: (QLinear<'w>, Table<'w>),
    lstm: QLstm<'w>,
    lstm_elu: Table<'w>,
    mlp: [(QLinear<'w>, Table<'w>); 2],
    /// The output layer, never requantised: `action = (b + W x) · scale` in f32.
    out_weight: &'w [i8],
    out_bias: &'w [i32],
    out_scale: &'w [f32],
    /// `1/scale` of the image and of the LSTM input, for the f32 → int8 quantisation.
    inv_image: f32,
    inv_lstm_in: f32,
}

fn bad(tensor: &'static str, reason: &'static str) -> PolicyError {
    PolicyError::Quantisation(QuantError { tensor, reason })
}

/// Reads the tensors of a quantised blob in table order, checking each one's dtype and shape.
struct Reader<'w, 'b> {
    blob: &'b Blob<'w>,
    it: core::iter::Take<core::array::IntoIter<QDesc, MAX_QTENSORS>>,
}

impl<'w> Reader<'w, '_> {
    fn next(&mut self) -> Result<(&'static str, TensorView<'w>), PolicyError> {
        let d = self.it.next().ok_or(PolicyError::Weights(WeightsError::BadTable))?;
        Ok((d.name, self.blob.checked_tensor(d.name, d.dtype, &d.shape, d.ndim)?))
    }
    fn f32s(&mut self) -> Result<&'w [f32], PolicyError> {
        let (name, t) = self.next()?;
        let v = t.as_f32()?;
        if v.iter().all(|x| x.is_finite()) {
            Ok(v)
        } else {
            Err(PolicyError::NonFiniteWeight { tensor: name })
        }
    }
    fn i32s(&mut self) -> Result<&'w [i32], PolicyError> {
        Ok(self.next()?.1.as_i32()?)
    }
    fn i8s(&mut self) -> Result<&'w [i8], PolicyError> {
        Ok(self.next()?.1.as_i8()?)
    }
    fn table(&mut self) -> Result<Table<'w>, PolicyError> {
        let (name, t) = self.next()?;
        t.as_i8()?.as_array::<256>().map(Table).ok_or(bad(name, "a table has 256 entries"))
    }
    fn requant(&mut self, name: &'static str) -> Result<Requant<'w>, PolicyError> {
        let multiplier = self.i32s()?;
        let shift = self.i32s()?;
        if multiplier.iter().any(|&m| m < 0) {
            return Err(bad(name, "negative multiplier"));
        }
        if shift.iter().any(|&s| !(-31..=30).contains(&s)) {
            return Err(bad(name, "shift outside -31..=30"));
        }
        Ok(Requant { multiplier, shift })
    }
}

fn zp_ok(z: i32) -> bool {
    (-128..=127).contains(&z)
}

impl<'w> QNet<'w> {
    /// Loads and validates the int8 network of `spec` from `blob`.
    ///
    /// # Errors
    /// [`PolicyError::Weights`] for a missing tensor, a wrong dtype or shape or extra tensors;
    /// [`PolicyError::Quantisation`] for an out-of-range zero point, shift, multiplier or cell
    /// format, or a scale that is not finite and positive; [`PolicyError::NonFiniteWeight`],
    /// [`PolicyError::BadNormaliser`] as for f32.
    pub fn new(spec: &'static PolicySpec, blob: &Blob<'w>) -> Result<Self, PolicyError> {
        blob.check_arch(spec)?;
        let (need, have) = (layout::scratch_bytes(spec), 4 * spec.scratch_len());
        if need > have {
            // A spec whose int8 layout does not fit the f32 scratch (none of the shipped ones).
            return Err(PolicyError::BufferTooSmall {
                which: "scratch",
                needed: need.div_ceil(4),
                have: spec.scratch_len(),
            });
        }
        let (table, n) = tensors(spec);
        if blob.tensor_count() != n {
            return Err(PolicyError::Weights(WeightsError::WrongTensorCount {
                expected: n,
                found: blob.tensor_count(),
            }));
        }
        let mut r = Reader { blob, it: table.into_iter().take(n) };
        let norm_mean = r.f32s()?;
        let norm_std = r.f32s()?;
        if norm_std.iter().any(|&s| s < 0.0) {
            return Err(PolicyError::BadNormaliser);
        }
        let scale = r.f32s()?;
        let zero_point = r.i32s()?;
        if scale.iter().any(|&s| s <= 0.0) {
            return Err(bad("quant.scale", "scales must be positive"));
        }
        if !zero_point.iter().all(|&z| zp_ok(z)) {
            return Err(bad("quant.zero_point", "zero point outside -128..=127"));
        }
        let zp = |t: Tap| zero_point.get(t.id()).copied().unwrap_or(0);
        let sc = |t: Tap| scale.get(t.id()).copied().unwrap_or(1.0);

        let enc = &spec.encoder;
        let mut convs = [None; MAX_CONV];
        for (i, (slot, cs)) in convs.iter_mut().zip(enc.convs.iter()).take(enc.n_conv).enumerate() {
            let w = r.i8s()?;
            let b = r.i32s()?;
            let rq = r.requant(CONV_Q.get(i).map_or("conv", |n| n[2]))?;
            let t = r.table()?;
            let in_zp = zp(if i == 0 { Tap::Image } else { Tap::ConvPost(i - 1) }) as i8;
            let conv = QConv2d::new(w, b, rq, *cs, enc.conv_in(i), in_zp, zp(Tap::ConvPre(i)))?;
            *slot = Some((conv, t));
        }
        let w = r.i8s()?;
        let b = r.i32s()?;
        let rq = r.requant("encoder.fc.multiplier")?;
        let fc = (QLinear::new(w, b, rq, enc.flat_len(), enc.out, zp(Tap::FcPre))?, r.table()?);

        let w_ih = r.i8s()?;
        let w_hh = r.i8s()?;
        let b_ih = r.i32s()?;
        let b_hh = r.i32s()?;
        let rq_ih = r.requant("lstm.multiplier_ih")?;
        let rq_hh = r.requant("lstm.multiplier_hh")?;
        let cell = r.i32s()?;
        let [cell_frac, h_multiplier, h_shift] = cell.as_array::<3>().copied().unwrap_or([-1; 3]);
        if !(0..=15).contains(&cell_frac) {
            return Err(bad("lstm.cell", "cell fraction bits outside 0..=15"));
        }
        if h_multiplier < 0 || !(-31..=30).contains(&h_shift) {
            return Err(bad("lstm.cell", "hidden-state requantisation out of range"));
        }
        let cell = CellParams { cell_frac, h_multiplier, h_shift, h_zp: zp(Tap::Hidden) };
        let lstm =
            QLstm::new(w_ih, w_hh, b_ih, b_hh, rq_ih, rq_hh, cell, spec.lstm_input(), spec.hidden)?;
        let lstm_elu = r.table()?;

        let dense = |r: &mut Reader<'w, '_>,
                     k: usize,
                     inputs: usize,
                     outputs: usize|
         -> Result<_, PolicyError> {
            let w = r.i8s()?;
            let b = r.i32s()?;
            let rq = r.requant(MLP_Q.get(k).map_or("mlp", |n| n[2]))?;
            Ok((QLinear::new(w, b, rq, inputs, outputs, zp(Tap::MlpPre(k)))?, r.table()?))
        };
        let m0 = dense(&mut r, 0, spec.hidden, spec.mlp[0])?;
        let m1 = dense(&mut r, 1, spec.mlp[0], spec.mlp[1])?;
        let w = r.i8s()?;
        let b = r.i32s()?;
        let out_scale = r.f32s()?;
        crate::nn::check_len("mlp.2.weight", spec.actions * spec.mlp[1], w.len())?;
        crate::nn::check_len("mlp.2.bias", spec.actions, b.len())?;
        crate::nn::check_len("mlp.2.scale", spec.actions, out_scale.len())?;
        Ok(Self {
            norm_mean,
            norm_std,
            scale,
            zero_point,
            convs,
            fc,
            lstm,
            lstm_elu,
            mlp: [m0, m1],
            out_weight: w,
            out_bias: b,
            out_scale,
            inv_image: 1.0 / sc(Tap::Image),
            inv_lstm_in: 1.0 / sc(Tap::LstmIn),
        })
    }

    /// `(scale, zero point)` of an activation.
    pub fn qparams(&self, tap: Tap) -> (f32, i32) {
        (
            self.scale.get(tap.id()).copied().unwrap_or(1.0),
            self.zero_point.get(tap.id()).copied().unwrap_or(0),
        )
    }
    /// Fraction bits of the int16 cell state.
    pub fn cell_frac(&self) -> i32 {
        self.lstm.cell().cell_frac
    }

    /// One step (see [`crate::policy::Policy::step`]); `observe` sees every int8 activation.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn step<F: FnMut(Tap, &[i8])>(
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
        let (c, h) = state_mut(memory, hn);
        let (wide, bytes) = split_i16(scratch, layout::scratch_i16(spec));
        let (gates, rest) = wide.split_at_mut_checked(spec.gates()).unwrap_or_default();
        let (xw, rest) = rest.split_at_mut_checked(layout::dense_input(spec)).unwrap_or_default();
        let (cols_len, _) = layout::conv_scratch(spec);
        let (cols, filter) = rest.split_at_mut_checked(cols_len).unwrap_or_default();
        let (buf_a, rest) = bytes.split_at_mut_checked(act).unwrap_or_default();
        let (buf_b, rest) = rest.split_at_mut_checked(act).unwrap_or_default();
        let lstm_in = rest.get_mut(..spec.lstm_input()).unwrap_or_default();

        // The image, quantised into buf_b; the convs ping-pong b → a → b ….
        let (_, img_z) = self.qparams(Tap::Image);
        let img = buf_b.get_mut(..image.len()).unwrap_or_default();
        crate::qnn::quantize_slice(k, image, img, self.inv_image, img_z);
        observe(Tap::Image, img);
        let mut in_b = true;
        let mut len = image.len();
        for (i, (conv, elu)) in self.convs.iter().flatten().enumerate() {
            let (co, ho, wo) = conv.output();
            let out_len = co * ho * wo;
            let (src, dst) = if in_b { (&*buf_b, &mut *buf_a) } else { (&*buf_a, &mut *buf_b) };
            let dst = dst.get_mut(..out_len).unwrap_or_default();
            conv.forward(k, src.get(..len).unwrap_or_default(), dst, cols, filter)?;
            observe(Tap::ConvPre(i), dst);
            elu.apply(k, dst);
            observe(Tap::ConvPost(i), dst);
            in_b = !in_b;
            len = out_len;
        }
        let flat: &[i8] = if in_b { buf_b } else { buf_a };
        let (features, normed) = lstm_in.split_at_mut_checked(enc.out).unwrap_or_default();
        let (fc, fc_elu) = &self.fc;
        fc.forward(k, flat.get(..len).unwrap_or_default(), features, xw)?;
        observe(Tap::FcPre, features);
        fc_elu.apply(k, features);

        let (_, x_z) = self.qparams(Tap::LstmIn);
        for (((o, &x), &m), &s) in
            normed.iter_mut().zip(proprio).zip(self.norm_mean).zip(self.norm_std)
        {
            *o = crate::qnn::quantize_f32((x - m) / (s + NORM_EPS), self.inv_lstm_in, x_z);
        }
        observe(Tap::LstmIn, lstm_in);

        self.lstm.step(k, lstm_in, h, c, gates, xw)?;
        observe(Tap::Hidden, h);

        let [(m0, e0), (m1, e1)] = &self.mlp;
        let x0 = buf_a.get_mut(..hn).unwrap_or_default();
        x0.iter_mut().zip(h.iter()).for_each(|(x, &v)| *x = v);
        self.lstm_elu.apply(k, x0);
        observe(Tap::MlpIn(0), x0);
        let x1 = buf_b.get_mut(..m0.outputs()).unwrap_or_default();
        m0.forward(k, x0, x1, xw)?;
        observe(Tap::MlpPre(0), x1);
        e0.apply(k, x1);
        observe(Tap::MlpIn(1), x1);
        let x2 = buf_a.get_mut(..m1.outputs()).unwrap_or_default();
        m1.forward(k, x1, x2, xw)?;
        observe(Tap::MlpPre(1), x2);
        e1.apply(k, x2);
        observe(Tap::MlpIn(2), x2);
        let x2w = xw.get_mut(..x2.len()).unwrap_or_default();
        widen(x2, x2w);
        let x2w: &[i16] = x2w;
        let rows = self.out_weight.chunks_exact(spec.mlp[1].max(1));
        for (((a, row), &b), &s) in
            action.iter_mut().zip(rows).zip(self.out_bias).zip(self.out_scale)
        {
            *a = b.wrapping_add(dot_i8_i16(row, x2w)) as f32 * s;
        }
        Ok(())
    }
}

/// `(c, h)`: the int16 cell and the int8 hidden state inside the f32 `memory`.
pub(crate) fn state_mut(memory: &mut [f32], hidden: usize) -> (&mut [i16], &mut [i8]) {
    let (cm, hm) = memory.split_at_mut_checked(hidden.div_ceil(2)).unwrap_or_default();
    let c = bytemuck::cast_slice_mut::<f32, i16>(cm);
    let h = bytemuck::cast_slice_mut::<f32, i8>(hm);
    (c.get_mut(..hidden).unwrap_or_default(), h.get_mut(..hidden).unwrap_or_default())
}

/// The int16 cell and int8 hidden state, read-only.
pub(crate) fn state(memory: &[f32], hidden: usize) -> (&[i16], &[i8]) {
    let (cm, hm) = memory.split_at_checked(hidden.div_ceil(2)).unwrap_or_default();
    let c = bytemuck::cast_slice::<f32, i16>(cm);
    let h = bytemuck::cast_slice::<f32, i8>(hm);
    (c.get(..hidden).unwrap_or_default(), h.get(..hidden).unwrap_or_default())
}

/// `n` int16s at the front of `scratch`, and the rest as bytes.
fn split_i16(scratch: &mut [f32], n: usize) -> (&mut [i16], &mut [i8]) {
    let (a, b) = scratch.split_at_mut_checked(n.div_ceil(2)).unwrap_or_default();
    let g = bytemuck::cast_slice_mut::<f32, i16>(a);
    (g.get_mut(..n).unwrap_or_default(), bytemuck::cast_slice_mut::<f32, i8>(b))
}
