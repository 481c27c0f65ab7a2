//! Optimised kernels against their naive references (`ramm_core::nn::reference`), over random
//! shapes and values, with named tolerances. Edge cases: lengths that are not multiples of the
//! 8-lane accumulator (SIMD tails), H ≠ W, strides, padding, 1×1 kernels.

use proptest::prelude::*;
use ramm_core::arch::ConvSpec;
use ramm_core::kernels::{self, Kernels, Level};
use ramm_core::nn::{self, Conv2d, Linear, Lstm, reference};
use ramm_testkit::{Tol, values};

/// Every kernel family this processor runs, the portable one first (what a Cortex-M runs):
/// each must give the portable one's bits.
fn kernels_here() -> impl Iterator<Item = Kernels> {
    Level::ALL.into_iter().filter(|&l| l <= kernels::detected()).map(Kernels::at_most)
}

/// `a` and `b` hold the same bits.
fn same_bits(a: &[f32], b: &[f32]) -> bool {
    a.iter().map(|x| x.to_bits()).eq(b.iter().map(|x| x.to_bits()))
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 96, ..ProptestConfig::default() })]

    #[test]
    fn dot_matches_sequential_sum(n in 0usize..100, seed in any::<u64>()) {
        let a = values(seed, n, 2.0);
        let b = values(seed ^ 1, n, 2.0);
        let want: f32 = a.iter().zip(&b).map(|(x, y)| x * y).fold(0.0, |s, p| s + p);
        let got = nn::dot(&a, &b);
        Tol::reordered_sum(n, 4.0).check(&[got], &[want]).map_err(TestCaseError::fail)?;
    }

    #[test]
    fn linear_matches_reference(i in 1usize..70, o in 1usize..40, seed in any::<u64>()) {
        let w = values(seed, i * o, 1.0);
        let b = values(seed ^ 2, o, 1.0);
        let x = values(seed ^ 3, i, 1.0);
        let (mut got, mut want, mut portable) = (vec![0.0; o], vec![0.0; o], vec![0.0; o]);
        let layer = Linear::new(&w, &b, i, o).unwrap();
        reference::linear(&w, &b, &x, &mut want);
        layer.forward(Kernels::PORTABLE, &x, &mut portable).unwrap();
        for k in kernels_here() {
            layer.forward(k, &x, &mut got).unwrap();
            Tol::reordered_sum(i, 1.0).check(&got, &want).map_err(TestCaseError::fail)?;
            prop_assert!(same_bits(&got, &portable), "{}", k.level().name());
        }
    }

    #[test]
    fn conv2d_matches_reference(
        c in 1usize..4, h in 1usize..20, w in 1usize..23, oc in 1usize..10,
        k in 1usize..6, kw in 1usize..6, stride in 1usize..5, pad in 0usize..3, seed in any::<u64>(),
    ) {
        prop_assume!(k <= h + 2 * pad && kw <= w + 2 * pad);
        let spec = ConvSpec { out_channels: oc, kernel_h: k, kernel_w: kw, stride, padding: pad };
        let wt = values(seed, oc * c * k * kw, 1.0);
        let b = values(seed ^ 2, oc, 1.0);
        let x = values(seed ^ 3, c * h * w, 1.0);
        let conv = Conv2d::new(&wt, &b, spec, (c, h, w)).unwrap();
        let (co, ho, wo) = conv.output();
        let n = co * ho * wo;
        let (mut got, mut want, mut portable) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        reference::conv2d(&wt, &b, spec, (c, h, w), &x, &mut want);
        // NaN scratch: an element read before it is written would show in the output.
        let mut cols = vec![f32::NAN; conv.scratch_len()];
        conv.forward(Kernels::PORTABLE, &x, &mut portable, &mut cols).unwrap();
        for k in kernels_here() {
            cols.fill(f32::NAN);
            conv.forward(k, &x, &mut got, &mut cols).unwrap();
            // Same accumulation order as the reference: equal up to the sign of zero.
            Tol::Ulp(0).check(&got, &want).map_err(TestCaseError::fail)?;
            prop_assert!(same_bits(&got, &portable), "{}", k.level().name());
        }
    }

    #[test]
    fn lstm_matches_reference(i in 1usize..40, hn in 1usize..33, steps in 1usize..5, seed in any::<u64>()) {
        let w_ih = values(seed, 4 * hn * i, 0.5);
        let w_hh = values(seed ^ 1, 4 * hn * hn, 0.5);
        let b_ih = values(seed ^ 2, 4 * hn, 0.5);
        let b_hh = values(seed ^ 3, 4 * hn, 0.5);
        let cell = Lstm::new(&w_ih, &w_hh, i, hn).unwrap();
        let mut bias = vec![0.0; 4 * hn];
        cell.fold_bias(&b_ih, &b_hh, &mut bias).unwrap();
        let (mut h, mut c, mut gates) = (vec![0.0; hn], vec![0.0; hn], vec![0.0; 4 * hn]);
        let (mut hr, mut cr) = (vec![0.0; hn], vec![0.0; hn]);
        for t in 0..steps {
            let x = values(seed ^ (10 + t as u64), i, 1.0);
            cell.step(Kernels::detect(), &x, &bias, &mut h, &mut c, &mut gates).unwrap();
            reference::lstm(&w_ih, &w_hh, &b_ih, &b_hh, &x, &mut hr, &mut cr);
        }
        // Sums of ~(i + H) products of magnitude ≤ 0.5, then σ/tanh (≤ 4e-7 each), per step.
        let tol = Tol::Mixed { abs: steps as f32 * ((i + hn) as f32 * f32::EPSILON + 1e-6), rel: 0.0 };
        tol.check(&h, &hr).map_err(TestCaseError::fail)?;
        tol.check(&c, &cr).map_err(TestCaseError::fail)?;
    }
}

#[test]
fn conv2d_rectangular_stride_example() {
    // 1×2×3 input, one 2×2 filter of ones, stride 1, no padding:
    // x = [[1 2 3] [4 5 6]] → y = [[1+2+4+5, 2+3+5+6]] = [[12, 16]] (+ bias 0.5).
    let x = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0];
    let w = [1.0; 4];
    let spec = ConvSpec { out_channels: 1, kernel_h: 2, kernel_w: 2, stride: 1, padding: 0 };
    let conv = Conv2d::new(&w, &[0.5], spec, (1, 2, 3)).unwrap();
    assert_eq!(conv.output(), (1, 1, 2));
    let mut y = [0.0; 2];
    conv.forward(Kernels::detect(), &x, &mut y, &mut vec![0.0; conv.scratch_len()]).unwrap();
    assert_eq!(y, [12.5, 16.5]);
}

/// Hand calculation, H = 1, zero state, all weights 0 except the biases:
/// z = (0, 0, 0, 0) + b with b_i = 0, b_f = 0, b_g = ln 3 / 2 (tanh = 0.5), b_o = 0
/// → c = σ(0)·0.5 = 0.25, h = σ(0)·tanh(0.25) = 0.5·0.244919 = 0.1224596.
#[test]
fn lstm_hand_calculated_step() {
    let half_ln3 = 0.5 * 3.0f32.ln();
    let cell = Lstm::new(&[0.0; 4], &[0.0; 4], 1, 1).unwrap();
    let mut bias = [0.0; 4];
    cell.fold_bias(&[0.0, 0.0, half_ln3, 0.0], &[0.0; 4], &mut bias).unwrap();
    let (mut h, mut c) = ([0.0], [0.0]);
    cell.step(Kernels::detect(), &[1.0], &bias, &mut h, &mut c, &mut [0.0; 4]).unwrap();
    assert!((c[0] - 0.25).abs() < 1e-6, "c = {}", c[0]);
    assert!((h[0] - 0.122_459_6).abs() < 1e-6, "h = {}", h[0]);
}

#[test]
fn shape_errors_are_reported_not_panics() {
    assert!(Linear::new(&[0.0; 5], &[0.0; 2], 3, 2).is_err());
    let l = Linear::new(&[0.0; 6], &[0.0; 2], 3, 2).unwrap();
    assert!(l.forward(Kernels::detect(), &[0.0; 2], &mut [0.0; 2]).is_err());
    assert!(l.forward(Kernels::detect(), &[0.0; 3], &mut [0.0; 3]).is_err());
    let spec = ConvSpec { out_channels: 1, kernel_h: 5, kernel_w: 5, stride: 1, padding: 0 };
    assert!(Conv2d::new(&[0.0; 25], &[0.0], spec, (1, 3, 3)).is_err(), "kernel larger than image");
    let spec = ConvSpec { stride: 0, ..spec };
    assert!(Conv2d::new(&[0.0; 25], &[0.0], spec, (1, 9, 9)).is_err(), "stride 0");
    let cell = Lstm::new(&[0.0; 16], &[0.0; 16], 2, 2).unwrap();
    assert!(
        cell.step(
            Kernels::detect(),
            &[0.0; 3],
            &[0.0; 8],
            &mut [0.0; 2],
            &mut [0.0; 2],
            &mut [0.0; 8]
        )
        .is_err()
    );
}
