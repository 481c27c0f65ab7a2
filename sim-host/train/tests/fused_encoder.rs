//! The fused encoder (`train::convs`, the convolutions in Rust) against its references: the
//! core's convolution and ELU for the forward pass (same bits), libtorch's autograd for the
//! gradients, and itself on another thread count. Built with the `train` feature only.
#![cfg(feature = "torch")]

mod torch_support;

use ramm_core::arch::{ALL, ConvSpec, EncoderSpec};
use ramm_core::kernels::Kernels;
use ramm_core::nn::Conv2d;
use ramm_core::nn::activation::Activation;
use ramm_core::obs::Image;
use ramm_train::convs::ConvStack;
use ramm_train::model::Encoder;
use tch::{Kind, Tensor, nn};
use torch_support::{random, vec};

/// Every distinct encoder of the shipped specs (height scans and depth, both profiles), and
/// one with channel counts no vector kernel takes (5, 6: the plain loops on every machine) and
/// zero padding (which no shipped encoder has).
fn encoders() -> Vec<EncoderSpec> {
    let mut out: Vec<EncoderSpec> = Vec::new();
    for s in ALL {
        if !out.contains(&s.encoder) {
            out.push(s.encoder);
        }
    }
    let conv = |out_channels, k, stride, padding| ConvSpec {
        out_channels,
        kernel_h: k,
        kernel_w: k,
        stride,
        padding,
    };
    out.push(EncoderSpec {
        image: Image::HeightScan,
        // 1×11×11 → 5×6×6 (3×3/2, pad 1) → 6×6×6 (3×3, pad 1) = 216 → 10
        convs: [conv(5, 3, 2, 1), conv(6, 3, 1, 1), ALL[0].encoder.convs[2]],
        n_conv: 2,
        out: 10,
    });
    out
}

fn random_stack(spec: &EncoderSpec, seed: &mut u64) -> (Vec<Vec<f32>>, Vec<Vec<f32>>) {
    (0..spec.n_conv)
        .map(|i| {
            let c = &spec.convs[i];
            let (ci, _, _) = spec.conv_in(i);
            let fan = (ci * c.kernel_h * c.kernel_w) as f32;
            let w = random(seed, c.out_channels * ci * c.kernel_h * c.kernel_w, 1.5 / fan.sqrt());
            (w, random(seed, c.out_channels, 0.3))
        })
        .unzip()
}

/// The core's forward pass of one sample: conv, ELU per layer, channel-major.
fn core_forward(spec: &EncoderSpec, w: &[Vec<f32>], b: &[Vec<f32>], image: &[f32]) -> Vec<f32> {
    let mut x = image.to_vec();
    for i in 0..spec.n_conv {
        let conv = Conv2d::new(&w[i], &b[i], spec.convs[i], spec.conv_in(i)).unwrap();
        let (c, h, wd) = conv.output();
        let mut y = vec![0.0; c * h * wd];
        let mut scratch = vec![0.0; conv.scratch_len()];
        conv.forward(Kernels::detect(), &x, &mut y, &mut scratch).unwrap();
        Activation::Elu.apply_slice(Kernels::detect(), &mut y);
        x = y;
    }
    x
}

#[test]
fn the_forward_pass_is_the_cores_to_the_bit_for_every_encoder() {
    let mut seed = 3;
    for spec in encoders() {
        let (w, b) = random_stack(&spec, &mut seed);
        let stack = ConvStack::new(&spec, &w, &b);
        let n = 37; // not a multiple of the chunk size
        let images = random(&mut seed, n * stack.input_len(), 2.0);
        let (flat, tape) = stack.forward(&images, false);
        assert!(tape.is_none());
        let outl = stack.output_len();
        assert_eq!(outl, spec.flat_len());
        for j in 0..n {
            let want =
                core_forward(&spec, &w, &b, &images[j * stack.input_len()..][..stack.input_len()]);
            let got = &flat[j * outl..(j + 1) * outl];
            for (k, (&g, &e)) in got.iter().zip(&want).enumerate() {
                // Equal up to the sign of zero (the core's contract between its kernels).
                assert!(g == e, "{spec:?} sample {j} feature {k}: {g} vs the core's {e}");
            }
        }
    }
}

/// The encoder's output and every parameter's gradient under `loss = Σ R ⊙ features`, with
/// the convolutions in libtorch or fused.
fn grads(
    fused: bool,
    spec: &EncoderSpec,
    images: &Tensor,
    r: &Tensor,
) -> (Vec<f32>, Vec<(String, Vec<f32>)>) {
    tch::manual_seed(5);
    let vs = nn::VarStore::new(tch::Device::Cpu);
    let mut enc = Encoder::new(&(vs.root() / "enc"), spec);
    if fused {
        enc.fuse();
    }
    let y = enc.forward(images);
    (&y * r).sum(Kind::Float).backward();
    enc.backward();
    let mut out: Vec<(String, Vec<f32>)> =
        vs.variables().into_iter().map(|(k, t)| (k, vec(&t.grad()))).collect();
    out.sort_by(|a, b| a.0.cmp(&b.0));
    (vec(&y), out)
}

#[test]
fn fused_gradients_equal_libtorchs_autograd_for_every_encoder() {
    tch::set_num_threads(1);
    let mut seed = 9;
    for spec in encoders() {
        let n = 45;
        let len = spec.image.len();
        let images =
            Tensor::from_slice(&random(&mut seed, n * len, 2.0)).view([n as i64, len as i64]);
        let r = Tensor::from_slice(&random(&mut seed, n * spec.out, 1.0))
            .view([n as i64, spec.out as i64]);
        let (y_ref, g_ref) = grads(false, &spec, &images, &r);
        let (y, g) = grads(true, &spec, &images, &r);
        let err = y.iter().zip(&y_ref).map(|(a, b)| (a - b).abs()).fold(0.0f32, f32::max);
        assert!(err < 1e-5, "{spec:?}: features differ from libtorch's by {err}");
        assert_eq!(g.len(), g_ref.len());
        assert_eq!(
            g.len(),
            2 * spec.n_conv + 2,
            "every conv weight and bias and the fc have a gradient"
        );
        for ((name, a), (name_ref, b)) in g.iter().zip(&g_ref) {
            assert_eq!(name, name_ref);
            assert_eq!(a.len(), b.len(), "{name}");
            let scale = b.iter().map(|v| v.abs()).fold(0.0f32, f32::max);
            assert!(scale > 0.0, "{name}: the reference gradient is zero");
            let err = a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0f32, f32::max);
            assert!(
                err <= 1e-4 * scale,
                "{spec:?} {name}: gradient differs by {err} (scale {scale})"
            );
        }
    }
}

#[test]
fn the_gradients_do_not_depend_on_the_thread_count() {
    let spec = ALL[0].encoder;
    let mut seed = 21;
    let (w, b) = random_stack(&spec, &mut seed);
    let stack = ConvStack::new(&spec, &w, &b);
    let n = 301;
    let images = random(&mut seed, n * stack.input_len(), 2.0);
    let d = random(&mut seed, n * stack.output_len(), 1.0);
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| {
            let (flat, tape) = stack.forward(&images, true);
            (flat, stack.backward(&tape.unwrap(), &d))
        })
    };
    let (f1, g1) = run(1);
    let (f2, g2) = run(2);
    assert_eq!(f1, f2);
    assert_eq!(g1, g2);
}

#[test]
#[should_panic(expected = "Encoder::backward must follow")]
fn a_fused_forward_whose_backward_is_skipped_is_refused() {
    let spec = ALL[0].encoder;
    let vs = nn::VarStore::new(tch::Device::Cpu);
    let mut enc = Encoder::new(&(vs.root() / "enc"), &spec);
    enc.fuse();
    let images = Tensor::zeros([4, spec.image.len() as i64], (Kind::Float, tch::Device::Cpu));
    let _ = enc.forward(&images).sum(Kind::Float);
    // A second forward with gradients, the first one's convolution gradients never taken.
    let _ = enc.forward(&images);
}

#[test]
fn without_gradients_the_fused_encoder_records_nothing() {
    let spec = ALL[0].encoder;
    let vs = nn::VarStore::new(tch::Device::Cpu);
    let mut enc = Encoder::new(&(vs.root() / "enc"), &spec);
    enc.fuse();
    let images = Tensor::ones([3, spec.image.len() as i64], (Kind::Float, tch::Device::Cpu));
    let a = tch::no_grad(|| enc.forward(&images));
    let b = tch::no_grad(|| enc.forward(&images));
    assert!(!a.requires_grad());
    assert_eq!(vec(&a), vec(&b));
}
