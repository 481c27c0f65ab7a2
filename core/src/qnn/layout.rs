//! The tensor table of an int8 policy blob: one [`QDesc`] per tensor, from the architecture.
//!
//! The exporter writes these tensors and the loader reads them, both from [`tensors`].

// The const fns below index fixed-size arrays with counters bounded by the array lengths; they
// are evaluated by the compiler for every shipped spec, where an out-of-range index is a compile
// error, not a run-time panic.
#![allow(clippy::indexing_slicing)]

use crate::arch::{MAX_CONV, PolicySpec};
use crate::weights::DType;

/// Entries of the activation quantisation table (see [`Tap::id`](crate::policy::Tap::id)).
pub const N_ACTIVATIONS: usize = 15;
/// Most tensors of a quantised blob.
pub const MAX_QTENSORS: usize = 48;

/// A tensor of a quantised blob: name, element type and shape.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct QDesc {
    /// Stable name.
    pub name: &'static str,
    /// Element type.
    pub dtype: DType,
    /// Shape, outermost first; unused trailing dimensions are 0.
    pub shape: [usize; 4],
    /// Used dimensions.
    pub ndim: usize,
}

impl QDesc {
    const fn new(name: &'static str, dtype: DType, shape: &[usize]) -> Self {
        let mut s = [0; 4];
        let mut i = 0;
        while i < shape.len() && i < 4 {
            s[i] = shape[i];
            i += 1;
        }
        Self { name, dtype, shape: s, ndim: shape.len() }
    }
    /// Number of elements.
    pub const fn numel(&self) -> usize {
        let mut n = 1;
        let mut i = 0;
        while i < self.ndim && i < 4 {
            n *= self.shape[i];
            i += 1;
        }
        n
    }
    /// The used dimensions.
    pub fn dims(&self) -> &[usize] {
        self.shape.get(..self.ndim).unwrap_or_default()
    }
}

/// Names of one dense layer's five tensors: weight, bias, multiplier, shift, ELU table.
type LayerNames = [&'static str; 5];

pub(crate) const CONV_Q: [LayerNames; MAX_CONV] = [
    [
        "encoder.conv0.weight",
        "encoder.conv0.bias",
        "encoder.conv0.multiplier",
        "encoder.conv0.shift",
        "encoder.conv0.elu",
    ],
    [
        "encoder.conv1.weight",
        "encoder.conv1.bias",
        "encoder.conv1.multiplier",
        "encoder.conv1.shift",
        "encoder.conv1.elu",
    ],
    [
        "encoder.conv2.weight",
        "encoder.conv2.bias",
        "encoder.conv2.multiplier",
        "encoder.conv2.shift",
        "encoder.conv2.elu",
    ],
];
const FC_Q: LayerNames = [
    "encoder.fc.weight",
    "encoder.fc.bias",
    "encoder.fc.multiplier",
    "encoder.fc.shift",
    "encoder.fc.elu",
];
pub(crate) const MLP_Q: [LayerNames; 2] = [
    ["mlp.0.weight", "mlp.0.bias", "mlp.0.multiplier", "mlp.0.shift", "mlp.0.elu"],
    ["mlp.1.weight", "mlp.1.bias", "mlp.1.multiplier", "mlp.1.shift", "mlp.1.elu"],
];

/// Appends a dense layer's five tensors for `shape` (weight shape, outputs first).
const fn push_layer(
    t: &mut [QDesc; MAX_QTENSORS],
    n: &mut usize,
    names: &LayerNames,
    shape: &[usize],
) {
    let out = shape[0];
    t[*n] = QDesc::new(names[0], DType::I8, shape);
    t[*n + 1] = QDesc::new(names[1], DType::I32, &[out]);
    t[*n + 2] = QDesc::new(names[2], DType::I32, &[out]);
    t[*n + 3] = QDesc::new(names[3], DType::I32, &[out]);
    t[*n + 4] = QDesc::new(names[4], DType::I8, &[256]);
    *n += 5;
}

/// The tensors of the int8 blob of `spec`, in blob order, and the number used.
pub const fn tensors(spec: &PolicySpec) -> ([QDesc; MAX_QTENSORS], usize) {
    const EMPTY: QDesc = QDesc { name: "", dtype: DType::I8, shape: [0; 4], ndim: 0 };
    let mut t = [EMPTY; MAX_QTENSORS];
    let mut n = 0;
    t[0] = QDesc::new("obs_norm.mean", DType::F32, &[spec.proprio]);
    t[1] = QDesc::new("obs_norm.std", DType::F32, &[spec.proprio]);
    t[2] = QDesc::new("quant.scale", DType::F32, &[N_ACTIVATIONS]);
    t[3] = QDesc::new("quant.zero_point", DType::I32, &[N_ACTIVATIONS]);
    n += 4;
    let enc = &spec.encoder;
    let mut i = 0;
    while i < enc.n_conv && i < MAX_CONV {
        let (ci, _, _) = enc.conv_in(i);
        let c = &enc.convs[i];
        push_layer(&mut t, &mut n, &CONV_Q[i], &[c.out_channels, ci, c.kernel_h, c.kernel_w]);
        i += 1;
    }
    push_layer(&mut t, &mut n, &FC_Q, &[enc.out, enc.flat_len()]);
    let g = spec.gates();
    t[n] = QDesc::new("lstm.weight_ih", DType::I8, &[g, spec.lstm_input()]);
    t[n + 1] = QDesc::new("lstm.weight_hh", DType::I8, &[g, spec.hidden]);
    t[n + 2] = QDesc::new("lstm.bias_ih", DType::I32, &[g]);
    t[n + 3] = QDesc::new("lstm.bias_hh", DType::I32, &[g]);
    t[n + 4] = QDesc::new("lstm.multiplier_ih", DType::I32, &[g]);
    t[n + 5] = QDesc::new("lstm.shift_ih", DType::I32, &[g]);
    t[n + 6] = QDesc::new("lstm.multiplier_hh", DType::I32, &[g]);
    t[n + 7] = QDesc::new("lstm.shift_hh", DType::I32, &[g]);
    t[n + 8] = QDesc::new("lstm.cell", DType::I32, &[3]);
    t[n + 9] = QDesc::new("lstm.elu", DType::I8, &[256]);
    n += 10;
    push_layer(&mut t, &mut n, &MLP_Q[0], &[spec.mlp[0], spec.hidden]);
    push_layer(&mut t, &mut n, &MLP_Q[1], &[spec.mlp[1], spec.mlp[0]]);
    t[n] = QDesc::new("mlp.2.weight", DType::I8, &[spec.actions, spec.mlp[1]]);
    t[n + 1] = QDesc::new("mlp.2.bias", DType::I32, &[spec.actions]);
    t[n + 2] = QDesc::new("mlp.2.scale", DType::F32, &[spec.actions]);
    n += 3;
    (t, n)
}

/// Bytes of the int8 blob of `spec` (header, table, 16-aligned tensors).
pub const fn blob_len(spec: &PolicySpec) -> usize {
    let (t, n) = tensors(spec);
    let mut len = crate::weights::HEADER_LEN + crate::weights::ENTRY_LEN * n;
    let mut i = 0;
    while i < n && i < MAX_QTENSORS {
        let bytes = t[i].numel() * t[i].dtype.size();
        len += bytes.div_ceil(crate::weights::ALIGN) * crate::weights::ALIGN;
        i += 1;
    }
    len
}

const fn max(a: usize, b: usize) -> usize {
    if a > b { a } else { b }
}

/// Widened (int16) input of the widest dense layer: the encoder's fc, the LSTM (`x` then `h`)
/// or an MLP layer.
pub const fn dense_input(spec: &PolicySpec) -> usize {
    let m = max(spec.encoder.flat_len(), spec.lstm_input() + spec.hidden);
    max(m, max(spec.hidden, max(spec.mlp[0], spec.mlp[1])))
}

/// `(columns, one filter)` int16 elements of the widest convolution: the larger of
/// `h'·w'·padded(taps)` and the AVX2 path's phase scratch (x86-64), and `padded(taps)`.
pub const fn conv_scratch(spec: &PolicySpec) -> (usize, usize) {
    let enc = &spec.encoder;
    let (mut cols, mut filter) = (0, 0);
    let mut i = 0;
    while i < enc.n_conv && i < MAX_CONV {
        let (c, _, _) = enc.conv_in(i);
        let (_, ho, wo) = enc.conv_in(i + 1);
        let taps = crate::qnn::dot::padded(c * enc.convs[i].kernel_h * enc.convs[i].kernel_w);
        cols = max(cols, taps * ho * wo);
        cols = max(cols, crate::qnn::phase_scratch(&enc.convs[i], enc.conv_in(i)));
        filter = max(filter, taps);
        i += 1;
    }
    (cols, filter)
}

/// int16 elements of the int8 network's scratch: the gates, the widened dense input, the
/// widened columns and one widened filter.
pub const fn scratch_i16(spec: &PolicySpec) -> usize {
    let (cols, filter) = conv_scratch(spec);
    spec.gates() + dense_input(spec) + cols + filter
}

/// Bytes of scratch the int8 network needs: [`scratch_i16`] int16s, then two int8 ping-pong
/// activations and the int8 LSTM input. It must fit the f32 scratch of the same spec
/// (`4 · scratch_len` bytes), which the loader checks.
pub const fn scratch_bytes(spec: &PolicySpec) -> usize {
    2 * scratch_i16(spec) + 2 * spec.activation_len() + spec.lstm_input()
}
