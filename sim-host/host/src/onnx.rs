//! The f32 student as a standard ONNX model (opset 13), for stacks that speak ONNX.
//!
//! One control step, the recurrent state carried by the caller:
//!
//! ```text
//! inputs:  obs [1, obs_len]   h [1, 1, H]   c [1, 1, H]
//! obs ─Slice─▶ proprio ─Sub(μ)─Div(σ+ε)──────────────────────────────┐
//! obs ─Slice─▶ image ─Reshape[1,1,58,87]─Conv─Elu─Conv─Elu─Conv─Elu ─Flatten─Gemm─Elu─┤
//!                                                     Concat ─Reshape[1,1,in]─LSTM(h, c)─▶ h', c'
//! h' ─Reshape[1,H]─Elu─Gemm─Elu─Gemm─Elu─Gemm─▶ action [1, A]
//! outputs: action [1, A]   h_out [1, 1, H]   c_out [1, 1, H]
//! ```
//!
//! The weights are the blob's, re-laid only where ONNX differs from PyTorch: the LSTM's gates
//! go from PyTorch's `i, f, g, o` to ONNX's `i, o, f, c`, and its two biases are concatenated.
//! `σ + ε` is computed once in f32, exactly as `ramm-core` computes it each step.
//!
//! The protobuf is written by hand (ONNX's `ModelProto`, the few fields used), so the export
//! needs no code generator.

use anyhow::{Context, Result};
use ramm_core::arch::PolicySpec;
use ramm_core::obs::NORM_EPS;
use ramm_core::weights::Blob;

/// Opset of the exported model.
pub const OPSET: i64 = 13;
/// ONNX IR version written (IR 7 goes with opset 13).
pub const IR_VERSION: i64 = 7;

// --- protobuf wire format ---------------------------------------------------------------------

fn varint(out: &mut Vec<u8>, mut v: u64) {
    while v >= 0x80 {
        out.push((v as u8) | 0x80);
        v >>= 7;
    }
    out.push(v as u8);
}
fn key(out: &mut Vec<u8>, field: u32, wire: u32) {
    varint(out, u64::from(field << 3 | wire));
}
fn int(out: &mut Vec<u8>, field: u32, v: i64) {
    key(out, field, 0);
    varint(out, v as u64);
}
fn bytes(out: &mut Vec<u8>, field: u32, b: &[u8]) {
    key(out, field, 2);
    varint(out, b.len() as u64);
    out.extend_from_slice(b);
}
fn float(out: &mut Vec<u8>, field: u32, v: f32) {
    key(out, field, 5);
    out.extend_from_slice(&v.to_le_bytes());
}

/// Element types (`TensorProto.DataType`).
const FLOAT: i64 = 1;
const INT64: i64 = 7;

/// A `TensorProto` initializer.
fn tensor(name: &str, dims: &[i64], data_type: i64, raw: &[u8]) -> Vec<u8> {
    let mut t = Vec::new();
    for &d in dims {
        int(&mut t, 1, d);
    }
    int(&mut t, 2, data_type);
    bytes(&mut t, 8, name.as_bytes());
    bytes(&mut t, 9, raw);
    t
}

/// An attribute of a node.
enum Attr<'a> {
    Int(&'a str, i64),
    Ints(&'a str, &'a [i64]),
    Float(&'a str, f32),
}

fn attribute(a: &Attr<'_>) -> Vec<u8> {
    let mut o = Vec::new();
    match a {
        Attr::Int(n, v) => {
            bytes(&mut o, 1, n.as_bytes());
            int(&mut o, 3, *v);
            int(&mut o, 20, 2);
        }
        Attr::Ints(n, vs) => {
            bytes(&mut o, 1, n.as_bytes());
            for &v in *vs {
                int(&mut o, 8, v);
            }
            int(&mut o, 20, 7);
        }
        Attr::Float(n, v) => {
            bytes(&mut o, 1, n.as_bytes());
            float(&mut o, 2, *v);
            int(&mut o, 20, 1);
        }
    }
    o
}

/// A `ValueInfoProto` of a float tensor with a fixed shape.
fn value_info(name: &str, dims: &[i64]) -> Vec<u8> {
    let mut shape = Vec::new();
    for &d in dims {
        let mut dim = Vec::new();
        int(&mut dim, 1, d);
        bytes(&mut shape, 1, &dim);
    }
    let mut tt = Vec::new();
    int(&mut tt, 1, FLOAT);
    bytes(&mut tt, 2, &shape);
    let mut ty = Vec::new();
    bytes(&mut ty, 1, &tt);
    let mut v = Vec::new();
    bytes(&mut v, 1, name.as_bytes());
    bytes(&mut v, 2, &ty);
    v
}

/// Graph under construction.
#[derive(Default)]
struct Graph {
    nodes: Vec<Vec<u8>>,
    inits: Vec<Vec<u8>>,
}

impl Graph {
    fn node(&mut self, op: &str, inputs: &[&str], outputs: &[&str], attrs: &[Attr<'_>]) {
        let mut n = Vec::new();
        for i in inputs {
            bytes(&mut n, 1, i.as_bytes());
        }
        for o in outputs {
            bytes(&mut n, 2, o.as_bytes());
        }
        let name = format!("{op}_{}", self.nodes.len());
        bytes(&mut n, 3, name.as_bytes());
        bytes(&mut n, 4, op.as_bytes());
        for a in attrs {
            bytes(&mut n, 5, &attribute(a));
        }
        self.nodes.push(n);
    }
    fn f32s(&mut self, name: &str, dims: &[i64], data: &[f32]) {
        self.inits.push(tensor(name, dims, FLOAT, bytemuck::cast_slice(data)));
    }
    fn i64s(&mut self, name: &str, data: &[i64]) {
        self.inits.push(tensor(name, &[data.len() as i64], INT64, bytemuck::cast_slice(data)));
    }
}

/// PyTorch gate blocks `i, f, g, o` (rows of `4H`) reordered to ONNX's `i, o, f, c`.
fn onnx_gates(w: &[f32]) -> Vec<f32> {
    let block = w.len() / 4;
    let part = |k: usize| &w[k * block..(k + 1) * block];
    [part(0), part(3), part(1), part(2)].concat()
}

/// The ONNX model of the f32 policy `spec` in `blob`.
///
/// # Errors
/// A blob that is not an f32 policy of `spec`.
pub fn export(spec: &PolicySpec, blob: &Blob<'_>) -> Result<Vec<u8>> {
    blob.check_spec(spec).context("the f32 blob")?;
    let t = |name: &str| -> Result<&[f32]> {
        blob.tensor(name).and_then(|t| t.as_f32()).with_context(|| name.to_string())
    };
    let (p, hn, enc) = (spec.proprio, spec.hidden, &spec.encoder);
    let (ih, iw) = enc.image.dims();
    let obs_len = spec.obs_len() as i64;
    let mut g = Graph::default();

    // Split the observation.
    g.i64s("proprio_start", &[0]);
    g.i64s("proprio_end", &[p as i64]);
    g.i64s("image_end", &[obs_len]);
    g.i64s("axis1", &[1]);
    g.node("Slice", &["obs", "proprio_start", "proprio_end", "axis1"], &["proprio"], &[]);
    g.node("Slice", &["obs", "proprio_end", "image_end", "axis1"], &["image_flat"], &[]);

    // Normaliser.
    let std_eps: Vec<f32> = t("obs_norm.std")?.iter().map(|&s| s + NORM_EPS).collect();
    g.f32s("norm_mean", &[1, p as i64], t("obs_norm.mean")?);
    g.f32s("norm_std_eps", &[1, p as i64], &std_eps);
    g.node("Sub", &["proprio", "norm_mean"], &["proprio_centred"], &[]);
    g.node("Div", &["proprio_centred", "norm_std_eps"], &["proprio_normed"], &[]);

    // Encoder.
    g.i64s("image_shape", &[1, 1, ih as i64, iw as i64]);
    g.node("Reshape", &["image_flat", "image_shape"], &["x0"], &[]);
    let mut x = "x0".to_string();
    for i in 0..enc.n_conv {
        let c = &enc.convs[i];
        let (ci, _, _) = enc.conv_in(i);
        let (wn, bn) = (format!("encoder.conv{i}.weight"), format!("encoder.conv{i}.bias"));
        let dims = [c.out_channels as i64, ci as i64, c.kernel_h as i64, c.kernel_w as i64];
        g.f32s(&wn, &dims, t(&wn)?);
        g.f32s(&bn, &[c.out_channels as i64], t(&bn)?);
        let (pre, post) = (format!("conv{i}"), format!("conv{i}_elu"));
        let (s, pd) = (c.stride as i64, c.padding as i64);
        g.node(
            "Conv",
            &[&x, &wn, &bn],
            &[&pre],
            &[
                Attr::Ints("kernel_shape", &[c.kernel_h as i64, c.kernel_w as i64]),
                Attr::Ints("strides", &[s, s]),
                Attr::Ints("pads", &[pd, pd, pd, pd]),
            ],
        );
        g.node("Elu", &[&pre], &[&post], &[Attr::Float("alpha", 1.0)]);
        x = post;
    }
    g.node("Flatten", &[&x], &["flat"], &[Attr::Int("axis", 1)]);
    let gemm = |g: &mut Graph,
                x: &str,
                w: &str,
                b: &str,
                out: &str,
                inputs: usize,
                outputs: usize|
     -> Result<()> {
        g.f32s(w, &[outputs as i64, inputs as i64], t(w)?);
        g.f32s(b, &[outputs as i64], t(b)?);
        g.node("Gemm", &[x, w, b], &[out], &[Attr::Int("transB", 1)]);
        Ok(())
    };
    gemm(&mut g, "flat", "encoder.fc.weight", "encoder.fc.bias", "fc", enc.flat_len(), enc.out)?;
    g.node("Elu", &["fc"], &["features"], &[Attr::Float("alpha", 1.0)]);

    // LSTM over one time step.
    g.node("Concat", &["features", "proprio_normed"], &["lstm_in_2d"], &[Attr::Int("axis", 1)]);
    g.i64s("lstm_in_shape", &[1, 1, spec.lstm_input() as i64]);
    g.node("Reshape", &["lstm_in_2d", "lstm_in_shape"], &["lstm_in"], &[]);
    let (gates, n_in) = (spec.gates() as i64, spec.lstm_input() as i64);
    g.f32s("lstm.W", &[1, gates, n_in], &onnx_gates(t("lstm.weight_ih")?));
    g.f32s("lstm.R", &[1, gates, hn as i64], &onnx_gates(t("lstm.weight_hh")?));
    let bias = [onnx_gates(t("lstm.bias_ih")?), onnx_gates(t("lstm.bias_hh")?)].concat();
    g.f32s("lstm.B", &[1, 2 * gates], &bias);
    g.node(
        "LSTM",
        &["lstm_in", "lstm.W", "lstm.R", "lstm.B", "", "h", "c"],
        &["lstm_y", "h_out", "c_out"],
        &[Attr::Int("hidden_size", hn as i64)],
    );

    // MLP head.
    g.i64s("h_shape", &[1, hn as i64]);
    g.node("Reshape", &["h_out", "h_shape"], &["h_2d"], &[]);
    g.node("Elu", &["h_2d"], &["m0_in"], &[Attr::Float("alpha", 1.0)]);
    gemm(&mut g, "m0_in", "mlp.0.weight", "mlp.0.bias", "m0", hn, spec.mlp[0])?;
    g.node("Elu", &["m0"], &["m1_in"], &[Attr::Float("alpha", 1.0)]);
    gemm(&mut g, "m1_in", "mlp.1.weight", "mlp.1.bias", "m1", spec.mlp[0], spec.mlp[1])?;
    g.node("Elu", &["m1"], &["m2_in"], &[Attr::Float("alpha", 1.0)]);
    gemm(&mut g, "m2_in", "mlp.2.weight", "mlp.2.bias", "action", spec.mlp[1], spec.actions)?;

    // The graph and the model.
    let mut graph = Vec::new();
    for n in &g.nodes {
        bytes(&mut graph, 1, n);
    }
    bytes(&mut graph, 2, spec.name().as_bytes());
    for i in &g.inits {
        bytes(&mut graph, 5, i);
    }
    let state = [1, 1, hn as i64];
    bytes(&mut graph, 11, &value_info("obs", &[1, obs_len]));
    bytes(&mut graph, 11, &value_info("h", &state));
    bytes(&mut graph, 11, &value_info("c", &state));
    bytes(&mut graph, 12, &value_info("action", &[1, spec.actions as i64]));
    bytes(&mut graph, 12, &value_info("h_out", &state));
    bytes(&mut graph, 12, &value_info("c_out", &state));
    let mut opset = Vec::new();
    bytes(&mut opset, 1, b"");
    int(&mut opset, 2, OPSET);
    let mut model = Vec::new();
    int(&mut model, 1, IR_VERSION);
    bytes(&mut model, 2, b"ramm");
    bytes(&mut model, 3, env!("CARGO_PKG_VERSION").as_bytes());
    bytes(&mut model, 7, &graph);
    bytes(&mut model, 8, &opset);
    Ok(model)
}

/// A reference run for checking an exported model elsewhere: `steps` observations (the
/// deterministic reference sequence, β cycling over `[-1, 1]`) and `ramm-core`'s f32 actions and
/// recurrent states after each, as JSON (`{"obs": [[…]], "action": [[…]], "h": [[…]], "c": [[…]]}`).
///
/// # Errors
/// A blob that does not load as `spec`.
pub fn check_data(
    spec: &'static PolicySpec,
    blob: &Blob<'_>,
    steps: usize,
) -> Result<serde_json::Value> {
    let mut buffers = crate::policy_file::PolicyBuffers::new(spec);
    let mut p = buffers.policy(blob)?;
    let (mut obs_all, mut act_all, mut h_all, mut c_all) = (vec![], vec![], vec![], vec![]);
    let (mut h, mut c) = (vec![0.0; spec.hidden], vec![0.0; spec.hidden]);
    for k in 0..steps {
        let obs = reference_obs(spec, k);
        let mut a = vec![0.0; spec.actions];
        p.step(&obs, &mut a)?;
        p.state(&mut h, &mut c)?;
        obs_all.push(obs);
        act_all.push(a);
        h_all.push(h.clone());
        c_all.push(c.clone());
    }
    Ok(serde_json::json!({"obs": obs_all, "action": act_all, "h": h_all, "c": c_all}))
}

/// Observation `k` of the reference sequence: a smooth proprio pattern with β cycling over
/// `[-1, 1]` in its last slot, and a depth image of a slanted wall with a box (0.3–4 m).
pub fn reference_obs(spec: &PolicySpec, k: usize) -> Vec<f32> {
    let (ih, iw) = spec.encoder.image.dims();
    let mut o: Vec<f32> =
        (0..spec.proprio).map(|i| ((i * 7 + k * 3) % 11) as f32 * 0.2 - 1.0).collect();
    if let Some(b) = o.last_mut() {
        *b = (k % 5) as f32 * 0.5 - 1.0;
    }
    for y in 0..ih {
        for x in 0..iw {
            let wall = 1.0 + 3.0 * x as f32 / iw as f32 + 0.1 * k as f32;
            let boxed = (20..40).contains(&x) && (30..50).contains(&y);
            o.push(if boxed { 0.8 } else { wall.min(4.0) });
        }
    }
    o
}
