//! The policy against a naive forward pass built from the reference kernels, and its loading
//! errors.

mod common;

use common::{Tol, random_blob, values};
use ramm_core::arch::{self, NAV_STUDENT_CPU, NAV_TEACHER_CPU, PolicySpec};
use ramm_core::nn::reference;
use ramm_core::obs::NORM_EPS;
use ramm_core::policy::{Policy, PolicyError};
use ramm_core::weights::{Blob, WeightsError};

/// The whole network, naive: reference conv / linear / LSTM / libm ELU.
struct Naive<'a> {
    spec: &'a PolicySpec,
    blob: Blob<'a>,
    h: Vec<f32>,
    c: Vec<f32>,
}

impl<'a> Naive<'a> {
    fn t(&self, name: &str) -> &'a [f32] {
        self.blob.tensor(name).unwrap().as_f32().unwrap()
    }
    fn step(&mut self, obs: &[f32]) -> Vec<f32> {
        let s = self.spec;
        let (proprio, image) = obs.split_at(s.proprio);
        let mut x = image.to_vec();
        for i in 0..s.encoder.n_conv {
            let input = s.encoder.conv_in(i);
            let (c, h, w) = s.encoder.conv_in(i + 1);
            let mut y = vec![0.0; c * h * w];
            let names = [format!("encoder.conv{i}.weight"), format!("encoder.conv{i}.bias")];
            reference::conv2d(self.t(&names[0]), self.t(&names[1]), s.encoder.convs[i], input, &x, &mut y);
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
            reference::linear(self.t(&format!("mlp.{i}.weight")), self.t(&format!("mlp.{i}.bias")), &y, &mut z);
            if i < 2 {
                reference::elu(&mut z);
            }
            y = z;
        }
        y
    }
}

fn obs_at(spec: &PolicySpec, t: u64) -> Vec<f32> {
    let mut o = values(1000 + t, spec.proprio, 2.0);
    // Image: plausible depth / heights in [0.1, 3].
    o.extend(values(2000 + t, spec.encoder.image.len(), 1.0).into_iter().map(|v| 1.5 + 1.4 * v));
    o
}

fn parity(spec: &'static PolicySpec, steps: u64) {
    let buf = random_blob(spec, 7);
    let blob = Blob::parse(buf.bytes()).unwrap();
    let (mut mem, mut scr) = (vec![0.0; spec.memory_len()], vec![0.0; spec.scratch_len()]);
    let mut p = Policy::new(spec, &blob, &mut mem, &mut scr).unwrap();
    let mut naive = Naive { spec, blob, h: vec![0.0; spec.hidden], c: vec![0.0; spec.hidden] };
    let mut a = vec![0.0; spec.actions];
    for t in 0..steps {
        if t == steps / 2 {
            p.reset();
            naive.h.fill(0.0);
            naive.c.fill(0.0);
        }
        let o = obs_at(spec, t);
        p.step(&o, &mut a).unwrap();
        let want = naive.step(&o);
        // Reordered sums through ~10 layers of a few hundred terms, ELU/σ/tanh approximations.
        Tol::Mixed { abs: 2e-5, rel: 1e-4 }
            .check(&a, &want)
            .unwrap_or_else(|e| panic!("{} step {t}: {e}", spec.name()));
    }
}

#[test]
fn student_cpu_matches_naive_forward_with_reset() {
    parity(&NAV_STUDENT_CPU, 8);
}

#[test]
fn teacher_cpu_matches_naive_forward_with_reset() {
    parity(&NAV_TEACHER_CPU, 8);
}

#[test]
fn every_spec_loads_and_steps() {
    for spec in arch::ALL.iter() {
        // Leak one spec per test run so it is 'static, as in firmware.
        let spec: &'static PolicySpec = Box::leak(Box::new(*spec));
        let buf = random_blob(spec, 3);
        let blob = Blob::parse(buf.bytes()).unwrap();
        let (mut mem, mut scr) = (vec![0.0; spec.memory_len()], vec![0.0; spec.scratch_len()]);
        let mut p = Policy::new(spec, &blob, &mut mem, &mut scr).unwrap();
        let mut a = vec![0.0; spec.actions];
        p.step(&obs_at(spec, 0), &mut a).unwrap();
        assert!(a.iter().all(|v| v.is_finite()), "{}", spec.name());
    }
}

#[test]
fn steps_are_deterministic_and_reset_restores_the_start() {
    let spec = &NAV_STUDENT_CPU;
    let buf = random_blob(spec, 11);
    let blob = Blob::parse(buf.bytes()).unwrap();
    let (mut mem, mut scr) = (vec![0.0; spec.memory_len()], vec![0.0; spec.scratch_len()]);
    let mut p = Policy::new(spec, &blob, &mut mem, &mut scr).unwrap();
    let o = obs_at(spec, 0);
    let (mut a0, mut a1, mut a2) = (vec![0.0; 8], vec![0.0; 8], vec![0.0; 8]);
    p.step(&o, &mut a0).unwrap();
    p.step(&o, &mut a1).unwrap();
    assert_ne!(a0, a1, "the recurrent state carries over");
    p.reset();
    p.step(&o, &mut a2).unwrap();
    Tol::Exact.check(&a2, &a0).unwrap();
}

#[test]
fn wrong_lengths_are_errors_and_leave_the_state_alone() {
    let spec = &NAV_STUDENT_CPU;
    let buf = random_blob(spec, 5);
    let blob = Blob::parse(buf.bytes()).unwrap();
    let (mut mem, mut scr) = (vec![0.0; spec.memory_len()], vec![0.0; spec.scratch_len()]);
    let mut p = Policy::new(spec, &blob, &mut mem, &mut scr).unwrap();
    let mut a = vec![0.0; 8];
    assert!(matches!(p.step(&[0.0; 10], &mut a), Err(PolicyError::Shape(_))));
    assert!(matches!(p.step(&obs_at(spec, 0), &mut [0.0; 3]), Err(PolicyError::Shape(_))));
    assert!(p.state().0.iter().all(|&h| h == 0.0));
}

#[test]
fn loading_errors_are_typed() {
    let spec = &NAV_STUDENT_CPU;
    let buf = random_blob(&NAV_TEACHER_CPU, 5);
    let blob = Blob::parse(buf.bytes()).unwrap();
    let (mut mem, mut scr) = (vec![0.0; spec.memory_len()], vec![0.0; spec.scratch_len()]);
    let err = Policy::new(spec, &blob, &mut mem, &mut scr).unwrap_err();
    assert!(matches!(err, PolicyError::Weights(WeightsError::WrongArchitecture { .. })), "{err:?}");

    let buf = random_blob(spec, 5);
    let blob = Blob::parse(buf.bytes()).unwrap();
    let mut small = vec![0.0; spec.scratch_len() - 1];
    let err = Policy::new(spec, &blob, &mut mem, &mut small).unwrap_err();
    assert!(matches!(err, PolicyError::BufferTooSmall { which: "scratch", .. }), "{err:?}");
    let mut small = vec![0.0; spec.memory_len() - 1];
    let err = Policy::new(spec, &blob, &mut small, &mut scr).unwrap_err();
    assert!(matches!(err, PolicyError::BufferTooSmall { which: "memory", .. }), "{err:?}");

    let nan = common::blob_for(spec, |i, name, n| {
        let mut v = values(i as u64, n, 0.1);
        if name == "lstm.weight_hh" {
            v[17] = f32::NAN;
        }
        if name == "obs_norm.std" {
            v.iter_mut().for_each(|x| *x = x.abs());
        }
        v
    });
    let blob = Blob::parse(nan.bytes()).unwrap();
    let err = Policy::new(spec, &blob, &mut mem, &mut scr).unwrap_err();
    assert_eq!(err, PolicyError::NonFiniteWeight { tensor: "lstm.weight_hh" });

    let neg = common::blob_for(spec, |i, name, n| {
        let v = values(i as u64, n, 0.1);
        if name == "obs_norm.std" { v.iter().map(|x| -x.abs() - 0.1).collect() } else { v }
    });
    let blob = Blob::parse(neg.bytes()).unwrap();
    assert_eq!(Policy::new(spec, &blob, &mut mem, &mut scr).unwrap_err(), PolicyError::BadNormaliser);
}
