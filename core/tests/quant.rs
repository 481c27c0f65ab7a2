//! The int8 path: the fixed-point primitives against exact arithmetic, and every optimised
//! integer layer against its naive reference, element for element.

use proptest::prelude::*;
use ramm_core::arch::ConvSpec;
use ramm_core::kernels::{Kernels, Level};
use ramm_core::qnn::{
    CellParams, QConv2d, QLinear, QLstm, Requant, Table, multiply_by_quantized_multiplier,
    quantize_f32, quantize_multiplier, reference, rounding_divide_by_pot,
};

/// `⌊n / d + ½⌋` exactly (nearest, halves up), for `d > 0`.
fn round_div(n: i128, d: i128) -> i128 {
    (2 * n + d).div_euclid(2 * d)
}

proptest! {
    #[test]
    fn multiply_is_the_rounded_product(x in any::<i32>(), m in 0i32..=i32::MAX, shift in -31i32..=30) {
        let exact = round_div(i128::from(x) * i128::from(m), 1i128 << (31 - shift))
            .clamp(i128::from(i32::MIN), i128::from(i32::MAX));
        prop_assert_eq!(i128::from(multiply_by_quantized_multiplier(x, m, shift)), exact);
    }

    #[test]
    fn divide_by_pot_rounds_half_up(x in any::<i32>(), e in 0i32..=31) {
        let exact = round_div(i128::from(x), 1i128 << e);
        prop_assert_eq!(i128::from(rounding_divide_by_pot(x, e)), exact);
    }

    /// `x · M` with the quantised multiplier is within one unit of the real product (two
    /// roundings), for multipliers across the range the layers use.
    #[test]
    fn quantized_multiplier_tracks_the_real_one(x in -1_000_000i32..1_000_000, m in 1e-7f64..20.0) {
        let (q, s) = quantize_multiplier(m);
        prop_assert!((1 << 30..=i32::MAX).contains(&q), "multiplier {}", q);
        let real = m * f64::from(x);
        let got = f64::from(multiply_by_quantized_multiplier(x, q, s));
        prop_assert!((got - real).abs() <= 1.0 + real.abs() * 1e-9, "{} vs {}", got, real);
    }

    /// Nearest integer (a tie within f32 rounding may go either way), saturated to int8.
    #[test]
    fn f32_quantisation_rounds_and_saturates(x in -1e3f32..1e3, inv in 0.01f32..10.0, z in -128i32..=127) {
        let real = f64::from(x) * f64::from(inv) + f64::from(z);
        let got = f64::from(quantize_f32(x, inv, z));
        if (-128.0..=127.0).contains(&real) {
            prop_assert!((got - real).abs() <= 0.5 + 1e-4, "{} for {}", got, real);
        } else {
            prop_assert_eq!(got, real.clamp(-128.0, 127.0).round());
        }
    }
}

#[test]
fn f32_quantisation_of_nan_is_the_zero_point() {
    assert_eq!(quantize_f32(f32::NAN, 3.0, -7), -7);
    assert_eq!(quantize_f32(f32::INFINITY, 3.0, -7), 127);
    assert_eq!(quantize_f32(f32::NEG_INFINITY, 3.0, -7), -128);
}

fn i8s(n: usize) -> impl Strategy<Value = Vec<i8>> {
    prop::collection::vec(any::<i8>(), n)
}
fn rq(n: usize) -> impl Strategy<Value = (Vec<i32>, Vec<i32>, Vec<i32>)> {
    (
        prop::collection::vec(-100_000i32..100_000, n),
        prop::collection::vec(1i32 << 30..i32::MAX, n),
        prop::collection::vec(-20i32..=2, n),
    )
}

/// Bias, multipliers, shifts.
type Rq = (Vec<i32>, Vec<i32>, Vec<i32>);

fn linear_case() -> impl Strategy<Value = (usize, usize, Vec<i8>, Vec<i8>, Rq, i32)> {
    // Inputs past two 64-byte chunks; row counts that leave a partial group of four.
    (1usize..150, 1usize..12)
        .prop_flat_map(|(n, m)| (Just(n), Just(m), i8s(n * m), i8s(n), rq(m), -128i32..=127))
}

proptest! {
    #[test]
    fn linear_equals_reference((n, m, w, x, (b, mult, shift), zp) in linear_case()) {
        let l = QLinear::new(&w, &b, Requant { multiplier: &mult, shift: &shift }, n, m, zp).unwrap();
        let (mut y, mut r) = (vec![0i8; m], vec![0i8; m]);
        let mut xw = vec![0i16; n];
        reference::linear(&w, &b, &mult, &shift, &x, zp, &mut r);
        for level in levels_here() {
            l.forward(Kernels::at_most(level), &x, &mut y, &mut xw).unwrap();
            prop_assert_eq!(&y, &r, "level {}", level.name());
        }
    }
}

#[derive(Debug, Clone)]
struct ConvCase {
    spec: ConvSpec,
    input: (usize, usize, usize),
    w: Vec<i8>,
    x: Vec<i8>,
    b: Vec<i32>,
    mult: Vec<i32>,
    shift: Vec<i32>,
    in_zp: i8,
    out_zp: i32,
}

fn conv_case() -> impl Strategy<Value = ConvCase> {
    // Widths past 16 output pixels and up to 21 filters, so that the AVX-512 kernel's
    // 16-pixel chunks and its 16/8/4-filter tiles all occur.
    (1usize..4, 3usize..12, 3usize..48, 1usize..6, 1usize..6, 1usize..5, 0usize..2, 1usize..22)
        .prop_filter("kernel fits", |&(_, h, w, kh, kw, _, p, _)| {
            kh <= h + 2 * p && kw <= w + 2 * p
        })
        .prop_flat_map(|(c, h, w, kh, kw, s, p, co)| {
            let spec =
                ConvSpec { out_channels: co, kernel_h: kh, kernel_w: kw, stride: s, padding: p };
            (
                Just(spec),
                Just((c, h, w)),
                i8s(co * c * kh * kw),
                i8s(c * h * w),
                rq(co),
                any::<i8>(),
                -128i32..=127,
            )
        })
        .prop_map(|(spec, input, w, x, (b, mult, shift), in_zp, out_zp)| ConvCase {
            spec,
            input,
            w,
            x,
            b,
            mult,
            shift,
            in_zp,
            out_zp,
        })
}

/// The kernel levels this processor runs, highest first.
fn levels_here() -> impl Iterator<Item = Level> {
    Level::ALL.into_iter().rev().filter(|&l| l <= ramm_core::kernels::detected())
}

/// Which levels the property tests below exercise here, printed (`--nocapture`); fails when
/// `RAMM_EXPECT_LEVEL` names a level this processor does not run, so that a machine expected to
/// test the VNNI kernels cannot pass having tested AVX2 only.
#[test]
fn the_kernel_levels_exercised_here_include_the_expected_one() {
    let have = ramm_core::kernels::detected();
    let ran: Vec<&str> = levels_here().map(Level::name).collect();
    let skipped: Vec<&str> =
        Level::ALL.into_iter().filter(|&l| l > have).map(Level::name).collect();
    eprintln!(
        "quant: kernel levels run {ran:?}, SKIPPED {skipped:?} (this processor: {})",
        have.name()
    );
    let value = std::env::var("RAMM_EXPECT_LEVEL").ok();
    if let Err(e) = ramm_core::kernels::expected_level(value.as_deref()) {
        panic!("RAMM_EXPECT_LEVEL={}: {e}", value.unwrap_or_default());
    }
}

proptest! {
    /// Padding taps read the input zero point in both.
    #[test]
    fn conv_equals_reference(k in conv_case()) {
        let r = Requant { multiplier: &k.mult, shift: &k.shift };
        let conv = QConv2d::new(&k.w, &k.b, r, k.spec, k.input, k.in_zp, k.out_zp).unwrap();
        let (co, ho, wo) = conv.output();
        // Dirty scratch: the kernel must write every element it reads.
        let mut cols = vec![0x5a5ai16; conv.cols_len()];
        let mut filter = vec![-1i16; ramm_core::qnn::dot::padded(conv.taps())];
        let (mut y, mut want) = (vec![0i8; co * ho * wo], vec![0i8; co * ho * wo]);
        reference::conv2d(&k.w, &k.b, &k.mult, &k.shift, k.spec, k.input, &k.x, k.in_zp, k.out_zp, &mut want);
        // Every kernel family this processor has (only those: `at_most` would run a lower
        // one under a higher name), then the portable path (what a Cortex-M runs, also what
        // the baseline level takes).
        for level in levels_here() {
            cols.fill(0x5a5a);
            y.fill(0);
            conv.forward(Kernels::at_most(level), &k.x, &mut y, &mut cols, &mut filter).unwrap();
            prop_assert_eq!(&y, &want, "level {}", level.name());
        }
        cols.fill(0x5a5a);
        y.fill(0);
        conv.forward_portable(&k.x, &mut y, &mut cols, &mut filter).unwrap();
        prop_assert_eq!(&y, &want);
        // Short scratch is an error on every level, even one whose kernel needs none.
        let short = conv.cols_len() - 1;
        for level in levels_here() {
            let r = conv.forward(Kernels::at_most(level), &k.x, &mut y, &mut cols[..short], &mut filter);
            prop_assert!(r.is_err(), "level {}", level.name());
        }
    }

    #[test]
    fn table_equals_reference(t in prop::collection::vec(any::<i8>(), 256), x in i8s(300)) {
        let t: [i8; 256] = t.try_into().unwrap();
        let mut want = x.clone();
        reference::table(&t, &mut want);
        for level in levels_here() {
            let mut got = x.clone();
            Table(&t).apply(Kernels::at_most(level), &mut got);
            prop_assert_eq!(&got, &want, "level {}", level.name());
        }
    }
}

#[derive(Debug, Clone)]
struct LstmCase {
    inputs: usize,
    hidden: usize,
    w_ih: Vec<i8>,
    w_hh: Vec<i8>,
    ih: (Vec<i32>, Vec<i32>, Vec<i32>),
    hh: (Vec<i32>, Vec<i32>, Vec<i32>),
    cell: CellParams,
    xs: Vec<Vec<i8>>,
}

fn lstm_case() -> impl Strategy<Value = LstmCase> {
    (1usize..20, 1usize..10).prop_flat_map(|(n, hn)| {
        let g = 4 * hn;
        (
            i8s(g * n),
            i8s(g * hn),
            rq(g),
            rq(g),
            (0i32..=15, 1i32 << 30..i32::MAX, -31i32..=-16, -128i32..=127),
            prop::collection::vec(i8s(n), 1..6),
        )
            .prop_map(move |(w_ih, w_hh, ih, hh, (cell_frac, m, s, z), xs)| LstmCase {
                inputs: n,
                hidden: hn,
                w_ih,
                w_hh,
                ih,
                hh,
                cell: CellParams { cell_frac, h_multiplier: m, h_shift: s, h_zp: z },
                xs,
            })
    })
}

proptest! {
    /// Several steps, so the recurrent state (int8 h, int16 c) feeds back in both.
    #[test]
    fn lstm_equals_reference(k in lstm_case()) {
        let (ih, hh) = (&k.ih, &k.hh);
        let rih = Requant { multiplier: &ih.1, shift: &ih.2 };
        let rhh = Requant { multiplier: &hh.1, shift: &hh.2 };
        let l = QLstm::new(&k.w_ih, &k.w_hh, &ih.0, &hh.0, rih, rhh, k.cell, k.inputs, k.hidden).unwrap();
        let (h, c, mut g) = (vec![k.cell.h_zp as i8; k.hidden], vec![0i16; k.hidden], vec![0i16; 4 * k.hidden]);
        let (mut hr, mut cr) = (h.clone(), c.clone());
        let mut xw = vec![0i16; k.inputs + k.hidden];
        // One state per kernel family, all stepped on the same inputs.
        let mut states: Vec<_> = levels_here().map(|l| (l, h.clone(), c.clone())).collect();
        for x in &k.xs {
            reference::lstm(&k.w_ih, &k.w_hh, &ih.0, &hh.0, (&ih.1, &ih.2), (&hh.1, &hh.2), k.cell, x, &mut hr, &mut cr);
            for (level, h, c) in &mut states {
                l.step(Kernels::at_most(*level), x, h, c, &mut g, &mut xw).unwrap();
                prop_assert_eq!(&*h, &hr, "level {}", level.name());
                prop_assert_eq!(&*c, &cr, "level {}", level.name());
            }
        }
    }
}

/// The cell update against real arithmetic: with gates saturated open (`i = f = 1`,
/// `g = tanh(z) ≈ 1`), `c` grows by ≈ 1 per step until the int16 cell saturates — it never
/// wraps.
#[test]
fn the_cell_saturates_instead_of_wrapping() {
    let (n, hn) = (1usize, 1usize);
    let w_ih = vec![0i8; 4];
    let w_hh = vec![0i8; 4];
    // Gate pre-activations = bias · M: put +8 (Q3.12 = 32767) on every gate.
    let b = vec![32767i32; 4];
    let zero = vec![0i32; 4];
    let one = vec![1i32 << 30; 4]; // M = 0.5 · 2^(shift) with shift 1 → 1.0
    let sh = vec![1i32; 4];
    let r = Requant { multiplier: &one, shift: &sh };
    let rz = Requant { multiplier: &one, shift: &sh };
    let cell = CellParams { cell_frac: 12, h_multiplier: 1 << 30, h_shift: -22, h_zp: 0 };
    let l = QLstm::new(&w_ih, &w_hh, &b, &zero, r, rz, cell, n, hn).unwrap();
    let (mut h, mut c, mut g) = (vec![0i8], vec![0i16], vec![0i16; 4]);
    let mut last = 0i16;
    let mut xw = vec![0i16; 2];
    for _ in 0..20 {
        l.step(Kernels::detect(), &[0], &mut h, &mut c, &mut g, &mut xw).unwrap();
        assert!(c[0] >= last, "c wrapped: {} after {}", c[0], last);
        last = c[0];
    }
    assert_eq!(c[0], i16::MAX, "saturated at +8 in Q3.12");
}

/// The int8 layout fits the f32 scratch of every architecture (the loader relies on it).
#[test]
fn int8_scratch_fits_the_f32_scratch_of_every_spec() {
    for spec in &ramm_core::arch::ALL {
        let need = ramm_core::qnn::layout::scratch_bytes(spec);
        assert!(
            need <= 4 * spec.scratch_len(),
            "{}: {need} > {}",
            spec.name(),
            4 * spec.scratch_len()
        );
    }
}
