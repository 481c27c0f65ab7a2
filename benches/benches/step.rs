//! One policy step and one control tick: `ramm-core` f32 (cpu and paper profiles) against the
//! naive reference network, batch 1, one thread. Throughput is in multiply-accumulates.

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use ramm_core::arch::{NAV_STUDENT_CPU, NAV_STUDENT_PAPER, PolicySpec};
use ramm_core::obs::DEPTH_LEN;
use ramm_core::policy::Policy;
use ramm_core::weights::Blob;
use ramm_testkit::{NaivePolicy, ShippedStudent, obs_at, random_blob};
use ramm_weights::reference;
use std::hint::black_box;

fn student_step(c: &mut Criterion) {
    let mut g = c.benchmark_group("student_step");
    for spec in [&NAV_STUDENT_CPU, &NAV_STUDENT_PAPER] {
        let spec: &'static PolicySpec = spec;
        let buf = random_blob(spec, 1);
        let blob = Blob::parse(buf.bytes()).unwrap();
        let (mut mem, mut scr) = (vec![0.0; spec.memory_len()], vec![0.0; spec.scratch_len()]);
        let mut p = Policy::new(spec, &blob, &mut mem, &mut scr).unwrap();
        let obs = obs_at(spec, 0);
        let mut a = vec![0.0; spec.actions];
        g.throughput(Throughput::Elements(spec.macs() as u64));
        g.bench_function(BenchmarkId::new("ramm-core-f32", spec.name()), |b| {
            b.iter(|| p.step(black_box(&obs), &mut a).unwrap())
        });
        let mut naive = NaivePolicy::new(spec, Blob::parse(buf.bytes()).unwrap());
        g.bench_function(BenchmarkId::new("naive-reference", spec.name()), |b| {
            b.iter(|| naive.step(black_box(&obs)))
        });
    }
    // The shipped student in both formats, on the same observation.
    let spec = &NAV_STUDENT_CPU;
    let obs = obs_at(spec, 0);
    let mut a = vec![0.0; spec.actions];
    g.throughput(Throughput::Elements(spec.macs() as u64));
    for (name, bytes) in [
        ("shipped-f32", ramm_weights::NAV_STUDENT_CPU),
        ("shipped-int8", ramm_weights::NAV_STUDENT_CPU_INT8),
    ] {
        let blob = Blob::parse(bytes).unwrap();
        let (mut mem, mut scr) = (vec![0.0; spec.memory_len()], vec![0.0; spec.scratch_len()]);
        let mut p = Policy::new(spec, &blob, &mut mem, &mut scr).unwrap();
        g.bench_function(BenchmarkId::new(name, spec.name()), |b| {
            b.iter(|| p.step(black_box(&obs), &mut a).unwrap())
        });
    }
    g.finish();
}

fn control_tick(c: &mut Criterion) {
    let spec = &NAV_STUDENT_CPU;
    let mut student = ShippedStudent::default();
    let mut ctl = student.control_loop(reference::CONFIG);
    // Two frames in turn: every tick a new image, as a live camera's noise makes it (one image
    // re-stamped would be a frozen camera, and the loop would stop for it).
    let mut frames = [vec![0.0; DEPTH_LEN], vec![0.0; DEPTH_LEN]];
    reference::depth(1, &mut frames[0]);
    reference::depth(4, &mut frames[1]);
    let mut g = c.benchmark_group("control_tick");
    g.throughput(Throughput::Elements(spec.macs() as u64));
    let mut step = 1;
    g.bench_function(BenchmarkId::new("ramm-core-f32", spec.name()), |b| {
        b.iter(|| {
            // Stamps advance with the tick so every tick is a valid policy tick.
            let now = reference::now(step);
            let mut frame = reference::sensor_frame(1, &frames[step % 2]);
            frame.proprio_stamp = now;
            frame.depth_stamp = now;
            step += 1;
            let cmd = ctl.tick(now, &frame, 0.5);
            assert_eq!(cmd.mode, ramm_core::control::Mode::Policy, "a policy tick is timed");
            black_box(cmd)
        })
    });
    g.finish();
}

criterion_group!(benches, student_step, control_tick);
criterion_main!(benches);
