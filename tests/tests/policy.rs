//! The policy against the naive forward pass built from the reference kernels
//! (`ramm_testkit::NaivePolicy`), and its loading errors.

use ramm_core::arch::{self, NAV_STUDENT_CPU, NAV_TEACHER_CPU, PolicySpec};
use ramm_core::policy::{Policy, PolicyError};
use ramm_core::weights::{Blob, WeightsError};
use ramm_testkit::{NaivePolicy, Tol, obs_at, random_blob, values};

fn parity(spec: &'static PolicySpec, steps: u64) {
    let buf = random_blob(spec, 7);
    let blob = Blob::parse(buf.bytes()).unwrap();
    let (mut mem, mut scr) = (vec![0.0; spec.memory_len()], vec![0.0; spec.scratch_len()]);
    let mut p = Policy::new(spec, &blob, &mut mem, &mut scr).unwrap();
    let mut naive = NaivePolicy::new(spec, blob);
    let mut a = vec![0.0; spec.actions];
    for t in 0..steps {
        if t == steps / 2 {
            p.reset();
            naive.reset();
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
    let (mut h, mut c) = (vec![0.0; spec.hidden], vec![0.0; spec.hidden]);
    p.state(&mut h, &mut c).unwrap();
    assert!(h.iter().all(|&h| h == 0.0));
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

    let nan = ramm_testkit::blob_for(spec, |i, name, n| {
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

    let neg = ramm_testkit::blob_for(spec, |i, name, n| {
        let v = values(i as u64, n, 0.1);
        if name == "obs_norm.std" { v.iter().map(|x| -x.abs() - 0.1).collect() } else { v }
    });
    let blob = Blob::parse(neg.bytes()).unwrap();
    assert_eq!(
        Policy::new(spec, &blob, &mut mem, &mut scr).unwrap_err(),
        PolicyError::BadNormaliser
    );
}
