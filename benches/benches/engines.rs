//! One student step, batch 1, one thread, on every engine that can run it: `ramm-core` f32 and
//! int8, the naive reference network, tract (the exported ONNX model) and — with the `tch`
//! feature — libtorch (the trainer's own actor, the shipped weights loaded into it).
//! ONNX Runtime is timed by `scripts/onnx-check.sh --bench` (Python). All engines step the same
//! observation from the zero recurrent state, so the work is the same.
//!
//! `cargo bench -p ramm-benches --bench engines` (add `--features tch` after
//! `. scripts/torch-env.sh` for libtorch).

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use ramm_core::arch::NAV_STUDENT_CPU;
use ramm_core::kernels::{Kernels, Level};
use ramm_core::policy::Policy;
use ramm_core::weights::Blob;
use ramm_host::onnx;
use ramm_testkit::NaivePolicy;
use std::hint::black_box;
use tract_onnx::prelude::*;

fn engines(c: &mut Criterion) {
    let spec = &NAV_STUDENT_CPU;
    let obs = onnx::reference_obs(spec, 0);
    let mut g = c.benchmark_group("engines");
    g.throughput(Throughput::Elements(spec.macs() as u64));
    let id = spec.name();

    // `ramm-core` int8 on this processor's best kernels, and capped at AVX2 (what a processor
    // without AVX-512 VNNI runs; the same bits).
    let best = Kernels::detect();
    for (name, bytes, kernels) in [
        ("ramm-core-f32", ramm_weights::NAV_STUDENT_CPU, best),
        ("ramm-core-int8", ramm_weights::NAV_STUDENT_CPU_INT8, best),
        ("ramm-core-int8-avx2", ramm_weights::NAV_STUDENT_CPU_INT8, Kernels::at_most(Level::Avx2)),
    ] {
        let blob = Blob::parse(bytes).unwrap();
        let (mut mem, mut scr) = (vec![0.0; spec.memory_len()], vec![0.0; spec.scratch_len()]);
        let mut p = Policy::new(spec, &blob, &mut mem, &mut scr).unwrap().with_kernels(kernels);
        let mut a = vec![0.0; spec.actions];
        g.bench_function(BenchmarkId::new(name, id), |b| {
            b.iter(|| {
                p.reset();
                p.step(black_box(&obs), &mut a).unwrap()
            })
        });
    }

    let blob = Blob::parse(ramm_weights::NAV_STUDENT_CPU).unwrap();
    let mut naive = NaivePolicy::new(spec, Blob::parse(ramm_weights::NAV_STUDENT_CPU).unwrap());
    g.bench_function(BenchmarkId::new("naive-reference", id), |b| {
        b.iter(|| {
            naive.reset();
            naive.step(black_box(&obs))
        })
    });

    let model = onnx::export(spec, &blob).unwrap();
    let plan = tract_onnx::onnx()
        .model_for_read(&mut std::io::Cursor::new(model))
        .unwrap()
        .into_optimized()
        .unwrap()
        .into_runnable()
        .unwrap();
    let hn = spec.hidden;
    let x =
        tract_ndarray::Array2::from_shape_vec((1, obs.len()), obs.clone()).unwrap().into_tensor();
    let zero = tract_ndarray::Array3::<f32>::zeros((1, 1, hn)).into_tensor();
    g.bench_function(BenchmarkId::new("tract", id), |b| {
        b.iter(|| {
            plan.run(tvec![x.clone().into(), zero.clone().into(), zero.clone().into()]).unwrap()
        })
    });

    #[cfg(feature = "tch")]
    {
        use ramm_train::{export::load_blob, model::Actor};
        tch::set_num_threads(1);
        let vs = tch::nn::VarStore::new(tch::Device::Cpu);
        let actor = Actor::new(&(vs.root() / "student"), *spec, 1.0, [-20.0, 4.0]);
        load_blob(&vs.variables(), "student", spec, &blob).unwrap();
        let x = tch::Tensor::from_slice(&obs).view([1, obs.len() as i64]);
        let _guard = tch::no_grad_guard();
        g.bench_function(BenchmarkId::new("libtorch", id), |b| {
            b.iter(|| actor.step(black_box(&x), &actor.zero_state(1)))
        });
    }
    g.finish();
}

criterion_group!(benches, engines);
criterion_main!(benches);
