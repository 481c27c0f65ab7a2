//! Deterministic scalar maths: branch-free activations for the control step and the normal
//! distribution for the risk distortions.
//!
//! The activations use only IEEE-754 `+ − × ÷`, comparisons and bit operations, in a fixed order,
//! with no data-dependent branches. Rust never fuses `a * b + c` into an FMA, so the same inputs
//! give bit-identical results on x86-64 and on a Cortex-M4F/M7, and every call executes the same
//! instructions whatever its input (the constant-time contract of the step).
//!
//! Error bounds (checked by the tests against `libm`, over the whole clamped range):
//!
//! | function | domain | bound |
//! |---|---|---|
//! | [`exp`] | clamped to [−87, 88] | relative error ≤ 3e-7 (≈ 3 ulp) |
//! | [`sigmoid`] | all f32 | absolute error ≤ 2e-7 |
//! | [`tanh`] | all f32 | absolute error ≤ 4e-7 |
//! | [`elu`] | all f32 | absolute error ≤ 2e-7 |
//! | [`normal_cdf`], [`normal_quantile`] | f64 | absolute error ≤ 1e-12 on [1e-6, 1 − 1e-6] |

/// Smallest input [`exp`] evaluates; below it the result is `exp(-87)` (≈ 1.6e-38).
pub const EXP_MIN: f32 = -87.0;
/// Largest input [`exp`] evaluates; above it the result is `exp(88)` (≈ 1.65e38).
pub const EXP_MAX: f32 = 88.0;

/// `if cond { a } else { b }` without a branch.
#[inline(always)]
pub fn select(cond: bool, a: f32, b: f32) -> f32 {
    let mask = (cond as u32).wrapping_neg();
    f32::from_bits((a.to_bits() & mask) | (b.to_bits() & !mask))
}

/// `eˣ` for `x` clamped to `[EXP_MIN, EXP_MAX]`; NaN gives `exp(EXP_MIN)`.
///
/// Cody–Waite reduction `x = n·ln2 + r`, `|r| ≤ ln2/2`, a degree-7 Taylor polynomial for `eʳ` in
/// Horner form, and `2ⁿ` assembled from the exponent bits.
#[inline]
pub fn exp(x: f32) -> f32 {
    const LOG2_E: f32 = core::f32::consts::LOG2_E;
    const LN2_HI: f32 = 0.693_145_75; // 0x3f317200: few mantissa bits, so n·LN2_HI is exact
    const LN2_LO: f32 = 1.428_606_8e-6;
    const ROUND: f32 = 12_582_912.0; // 1.5·2²³: adding and subtracting rounds to an integer
    // max/min are branch-free and map NaN to the bound.
    let x = x.max(EXP_MIN).min(EXP_MAX);
    let t = x * LOG2_E + ROUND;
    let n = t - ROUND;
    let r = (x - n * LN2_HI) - n * LN2_LO;
    let p = 1.0
        + r * (1.0
            + r * (0.5
                + r * (1.0 / 6.0
                    + r * (1.0 / 24.0
                        + r * (1.0 / 120.0 + r * (1.0 / 720.0 + r * (1.0 / 5040.0)))))));
    // n ∈ [-126, 127] by the clamp, so the biased exponent is a normal one. `t`'s low mantissa
    // bits hold n (t = 1.5·2²³ + n exactly): the integer without a float → int conversion,
    // which keeps the function vectorisable.
    let n_int = t.to_bits().wrapping_sub(ROUND.to_bits()) as i32;
    let scale = f32::from_bits(((n_int + 127) as u32) << 23);
    p * scale
}

/// Logistic sigmoid `1 / (1 + e⁻ˣ)`.
#[inline]
pub fn sigmoid(x: f32) -> f32 {
    1.0 / (1.0 + exp(-x))
}

/// Hyperbolic tangent as `2·σ(2x) − 1`.
#[inline]
pub fn tanh(x: f32) -> f32 {
    2.0 * sigmoid(2.0 * x) - 1.0
}

/// ELU with α = 1: `x` for `x > 0`, else `eˣ − 1`. NaN gives 0.
#[inline]
pub fn elu(x: f32) -> f32 {
    let neg = exp(x.min(0.0)) - 1.0;
    select(x > 0.0, x, neg)
}

/// ReLU `max(x, 0)`; NaN gives 0.
#[inline]
pub fn relu(x: f32) -> f32 {
    x.max(0.0)
}

/// Standard normal CDF `Φ(x) = ½·erfc(−x/√2)`; `Φ(−∞) = 0`, `Φ(+∞) = 1`.
pub fn normal_cdf(x: f64) -> f64 {
    0.5 * libm::erfc(-x * core::f64::consts::FRAC_1_SQRT_2)
}

/// Standard normal quantile `Φ⁻¹(p)`: `−∞` at 0, `+∞` at 1, NaN outside `[0, 1]` or for NaN.
///
/// Acklam's rational approximation (relative error 1.15e-9) refined by one Halley step on
/// [`normal_cdf`], which brings it to the precision of `erfc`.
pub fn normal_quantile(p: f64) -> f64 {
    // Coefficients of P. J. Acklam's algorithm.
    const A: [f64; 6] = [
        -3.969_683_028_665_376e1,
        2.209_460_984_245_205e2,
        -2.759_285_104_469_687e2,
        1.383_577_518_672_69e2,
        -3.066_479_806_614_716e1,
        2.506_628_277_459_239,
    ];
    const B: [f64; 5] = [
        -5.447_609_879_822_406e1,
        1.615_858_368_580_409e2,
        -1.556_989_798_598_866e2,
        6.680_131_188_771_972e1,
        -1.328_068_155_288_572e1,
    ];
    const C: [f64; 6] = [
        -7.784_894_002_430_293e-3,
        -3.223_964_580_411_365e-1,
        -2.400_758_277_161_838,
        -2.549_732_539_343_734,
        4.374_664_141_464_968,
        2.938_163_982_698_783,
    ];
    const D: [f64; 4] = [
        7.784_695_709_041_462e-3,
        3.224_671_290_700_398e-1,
        2.445_134_137_142_996,
        3.754_408_661_907_416,
    ];
    const P_LOW: f64 = 0.024_25;

    if p.is_nan() || !(0.0..=1.0).contains(&p) {
        return f64::NAN;
    }
    if p == 0.0 {
        return f64::NEG_INFINITY;
    }
    if p == 1.0 {
        return f64::INFINITY;
    }
    let [a0, a1, a2, a3, a4, a5] = A;
    let [b0, b1, b2, b3, b4] = B;
    let [c0, c1, c2, c3, c4, c5] = C;
    let [d0, d1, d2, d3] = D;
    let tail = |q: f64| {
        (((((c0 * q + c1) * q + c2) * q + c3) * q + c4) * q + c5)
            / ((((d0 * q + d1) * q + d2) * q + d3) * q + 1.0)
    };
    let x = if p < P_LOW {
        tail(libm::sqrt(-2.0 * libm::log(p)))
    } else if p > 1.0 - P_LOW {
        -tail(libm::sqrt(-2.0 * libm::log(1.0 - p)))
    } else {
        let q = p - 0.5;
        let r = q * q;
        (((((a0 * r + a1) * r + a2) * r + a3) * r + a4) * r + a5) * q
            / (((((b0 * r + b1) * r + b2) * r + b3) * r + b4) * r + 1.0)
    };
    // One Halley step: e = Φ(x) − p, u = e·√(2π)·exp(x²/2).
    let e = normal_cdf(x) - p;
    let u = e * libm::sqrt(2.0 * core::f64::consts::PI) * libm::exp(0.5 * x * x);
    x - u / (1.0 + 0.5 * x * u)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sweep(lo: f32, hi: f32, n: usize) -> impl Iterator<Item = f32> {
        (0..=n).map(move |i| lo + (hi - lo) * (i as f32) / (n as f32))
    }

    #[test]
    fn exp_relative_error_is_bounded() {
        let mut worst = 0.0f64;
        for x in sweep(EXP_MIN, EXP_MAX, 200_000) {
            let want = libm::exp(f64::from(x));
            let got = f64::from(exp(x));
            // `max` drops a NaN: a NaN output must fail here, not vanish from the bound.
            assert!(got.is_finite(), "exp({x}) = {got}");
            worst = worst.max(((got - want) / want).abs());
        }
        assert!(worst <= 3e-7, "worst relative error {worst}");
    }

    #[test]
    fn exp_clamps_and_handles_nan() {
        assert_eq!(exp(-1000.0).to_bits(), exp(EXP_MIN).to_bits());
        assert_eq!(exp(1000.0).to_bits(), exp(EXP_MAX).to_bits());
        assert_eq!(exp(f32::NAN).to_bits(), exp(EXP_MIN).to_bits());
        assert!((exp(0.0) - 1.0).abs() <= f32::EPSILON);
    }

    #[test]
    fn activations_match_libm() {
        let (mut s, mut t, mut e) = (0.0f32, 0.0f32, 0.0f32);
        for x in sweep(-30.0, 30.0, 200_000) {
            // `max` drops a NaN: a NaN output must fail here, not vanish from the bounds.
            assert!(sigmoid(x).is_finite() && tanh(x).is_finite() && elu(x).is_finite(), "at {x}");
            s = s.max((sigmoid(x) - 1.0 / (1.0 + libm::expf(-x))).abs());
            t = t.max((tanh(x) - libm::tanhf(x)).abs());
            let want = if x > 0.0 { x } else { libm::expm1f(x) };
            e = e.max((elu(x) - want).abs() / want.abs().max(1.0));
        }
        assert!(s <= 2e-7, "sigmoid {s}");
        assert!(t <= 4e-7, "tanh {t}");
        assert!(e <= 2e-7, "elu {e}");
        assert_eq!(sigmoid(f32::INFINITY), 1.0);
        assert!(sigmoid(f32::NEG_INFINITY) < 1e-37);
        assert_eq!(elu(f32::NAN), 0.0);
    }

    #[test]
    fn select_picks() {
        assert_eq!(select(true, 1.0, 2.0), 1.0);
        assert_eq!(select(false, 1.0, 2.0), 2.0);
    }

    #[test]
    fn normal_quantile_known_values() {
        // Reference values from the defining integral (e.g. Abramowitz & Stegun tables).
        let cases = [
            (0.5, 0.0),
            (0.975, 1.959_963_984_540_054),
            (0.005, -2.575_829_303_548_900_4),
            (1e-6, -4.753_424_308_822_899),
            (0.841_344_746_068_542_9, 1.0),
        ];
        for (p, x) in cases {
            assert!((normal_quantile(p) - x).abs() < 1e-12, "Φ⁻¹({p})");
        }
        assert_eq!(normal_quantile(0.0), f64::NEG_INFINITY);
        assert_eq!(normal_quantile(1.0), f64::INFINITY);
        assert!(normal_quantile(f64::NAN).is_nan());
        assert!(normal_quantile(1.5).is_nan());
    }

    #[test]
    fn normal_cdf_and_quantile_are_inverse() {
        for i in 0..=10_000 {
            let p = 1e-6 + (1.0 - 2e-6) * f64::from(i) / 10_000.0;
            assert!((normal_cdf(normal_quantile(p)) - p).abs() < 1e-12);
        }
        assert_eq!(normal_cdf(f64::INFINITY), 1.0);
        assert_eq!(normal_cdf(f64::NEG_INFINITY), 0.0);
    }
}
