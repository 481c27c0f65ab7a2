//! Each optimised kernel against its naive reference, at the shapes of the cpu-profile student.
//! Throughput is in multiply-accumulates.

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use ramm_core::arch::NAV_STUDENT_CPU;
use ramm_core::kernels::Kernels;
use ramm_core::nn::{Conv2d, Linear, Lstm, reference};
use ramm_testkit::values;
use std::hint::black_box;

fn linear(c: &mut Criterion) {
    let mut g = c.benchmark_group("linear");
    let kernels = Kernels::detect();
    for (i, o) in [(288, 64), (128, 128), (1344, 512)] {
        let (w, b, x) = (values(1, i * o, 0.1), values(2, o, 0.1), values(3, i, 1.0));
        let l = Linear::new(&w, &b, i, o).unwrap();
        let mut y = vec![0.0; o];
        g.throughput(Throughput::Elements((i * o) as u64));
        let id = format!("{i}x{o}");
        g.bench_function(BenchmarkId::new("optimised", &id), |bch| {
            bch.iter(|| l.forward(kernels, black_box(&x), &mut y).unwrap())
        });
        g.bench_function(BenchmarkId::new("reference", &id), |bch| {
            bch.iter(|| reference::linear(&w, &b, black_box(&x), &mut y))
        });
    }
    g.finish();
}

fn conv2d(c: &mut Criterion) {
    let mut g = c.benchmark_group("conv2d");
    let kernels = Kernels::detect();
    let enc = NAV_STUDENT_CPU.encoder;
    for i in 0..enc.n_conv {
        let spec = enc.convs[i];
        let input = enc.conv_in(i);
        let (co, ho, wo) = enc.conv_in(i + 1);
        let k = input.0 * spec.kernel_h * spec.kernel_w;
        let (w, b) = (values(1, co * k, 0.1), values(2, co, 0.1));
        let x = values(3, input.0 * input.1 * input.2, 1.0);
        let conv = Conv2d::new(&w, &b, spec, input).unwrap();
        let (mut y, mut cols) = (vec![0.0; co * ho * wo], vec![0.0; conv.scratch_len()]);
        g.throughput(Throughput::Elements((co * ho * wo * k) as u64));
        let id = format!("conv{i}_{}x{}x{}", input.0, input.1, input.2);
        g.bench_function(BenchmarkId::new("optimised", &id), |bch| {
            bch.iter(|| conv.forward(kernels, black_box(&x), &mut y, &mut cols).unwrap())
        });
        g.bench_function(BenchmarkId::new("reference", &id), |bch| {
            bch.iter(|| reference::conv2d(&w, &b, spec, input, black_box(&x), &mut y))
        });
    }
    g.finish();
}

fn lstm(c: &mut Criterion) {
    let mut g = c.benchmark_group("lstm");
    let kernels = Kernels::detect();
    let (i, hn) = (NAV_STUDENT_CPU.lstm_input(), NAV_STUDENT_CPU.hidden);
    let (w_ih, w_hh) = (values(1, 4 * hn * i, 0.1), values(2, 4 * hn * hn, 0.1));
    let (b_ih, b_hh, x) = (values(3, 4 * hn, 0.1), values(4, 4 * hn, 0.1), values(5, i, 1.0));
    let cell = Lstm::new(&w_ih, &w_hh, i, hn).unwrap();
    let mut bias = vec![0.0; 4 * hn];
    cell.fold_bias(&b_ih, &b_hh, &mut bias).unwrap();
    let (mut h, mut cs, mut gates) = (vec![0.0; hn], vec![0.0; hn], vec![0.0; 4 * hn]);
    g.throughput(Throughput::Elements((4 * hn * (i + hn)) as u64));
    let id = format!("{i}x{hn}");
    g.bench_function(BenchmarkId::new("optimised", &id), |bch| {
        bch.iter(|| cell.step(kernels, black_box(&x), &bias, &mut h, &mut cs, &mut gates).unwrap())
    });
    g.bench_function(BenchmarkId::new("reference", &id), |bch| {
        bch.iter(|| reference::lstm(&w_ih, &w_hh, &b_ih, &b_hh, black_box(&x), &mut h, &mut cs))
    });
    g.finish();
}

criterion_group!(benches, linear, conv2d, lstm);
criterion_main!(benches);
