//! int8 inference: the TFLite integer scheme, over borrowed weights and caller-owned buffers.
//!
//! A quantised tensor holds `q` with real value `s·(q − z)`:
//! - **weights**: int8, symmetric per output channel (`z = 0`, one scale per row or filter);
//! - **activations**: int8, asymmetric per tensor (scale `s`, zero point `z ∈ [−128, 127]`);
//! - **biases**: int32 at scale `s_in·s_w[c]`, with the input zero point folded in at export
//!   (`b' = b/(s_in·s_w) − z_in·Σ_k w_q[c,k]`), so a layer is `acc = b' + Σ_k w_q·x_q`;
//! - **requantisation**: `y = clamp(z_out + M(acc), −128, 127)` where `M` multiplies by the real
//!   `s_in·s_w[c]/s_out`, stored as a Q31 multiplier and a power-of-two shift
//!   ([`quantize_multiplier`], [`multiply_by_quantized_multiplier`]);
//! - **ELU** after a layer: a 256-entry int8 table from the layer's output quantisation to the
//!   next one's (built at export, so the core never evaluates `exp`);
//! - **LSTM**: gate pre-activations in int16 Q3.12 (input and recurrent products requantised
//!   separately and added, saturating), σ and tanh from 2049-entry int16 tables with linear
//!   interpolation ([`lut`]), **int16 cell state** with a power-of-two scale `2^−cell_frac`,
//!   the hidden state int8;
//! - **output**: the last layer's int32 accumulators times `s_in·s_w[c]` as f32 (the action mean
//!   keeps its precision; nothing downstream wants an int8 action).
//!
//! **Rounding.** One policy throughout: nearest, halves rounded up (toward +∞), each result
//! rounded once. Requantisation is TFLite's and CMSIS-NN's *single-rounding* variant
//! (`TFLITE_SINGLE_ROUNDING`, `CMSIS_NN_USE_SINGLE_ROUNDING`):
//! [`multiply_by_quantized_multiplier`] is one 64-bit product and one rounding shift, cheaper
//! than gemmlowp's double rounding and never off by the double rounding's extra half. Every
//! fixed-point shift inside the LSTM is a [`rounding_divide_by_pot`], and the f32 → int8
//! quantisation of the inputs rounds the same way ([`quantize_f32`]).
//!
//! **Determinism and constant time.** Everything is integer arithmetic with selects, in a fixed
//! order; results are bit-identical on any target, and the reference kernels in [`reference`](mod@reference)
//! (naive loops, no im2col) are the oracle the optimised ones are tested against for exact
//! equality. No kernel branches on data.

#[cfg(all(test, target_arch = "x86_64"))]
pub(crate) mod cases;
mod conv2d;
pub mod dot;
pub mod layout;
mod linear;
mod lstm;
pub mod lut;
pub mod reference;
mod table;

pub use conv2d::{QConv2d, phase_scratch};
pub use linear::{QLinear, Requant};
pub use lstm::{CellParams, QLstm, cell_to_q3_12};
pub use table::Table;

use crate::kernels::Kernels;

/// `clamp(x, lo, hi)` without a data-dependent branch, for bounds within ±2⁵³.
///
/// LLVM turns integer `clamp`s in hot loops into branches on x86-64 (its cmov-conversion pass),
/// which would make the step's instruction count depend on the data; there the clamp is done
/// with `maxsd`/`minsd` on the value as f64 — exact for every result, since a value beyond
/// ±2⁵³ clamps to a bound anyway. Elsewhere (Cortex-M: `SSAT`, conditional execution) it is
/// the plain clamp.
#[inline(always)]
pub fn clamp_i64(x: i64, lo: i64, hi: i64) -> i64 {
    #[cfg(all(target_arch = "x86_64", target_feature = "sse2"))]
    {
        #[allow(unsafe_code)]
        // SAFETY: `sse::clamp_i64` only requires SSE2, which this cfg guarantees at compile
        // time.
        unsafe {
            crate::kernels::x86::sse::clamp_i64(x, lo, hi)
        }
    }
    #[cfg(not(all(target_arch = "x86_64", target_feature = "sse2")))]
    {
        x.clamp(lo, hi)
    }
}

/// [`clamp_i64`] for int32.
#[inline(always)]
pub fn clamp_i32(x: i32, lo: i32, hi: i32) -> i32 {
    clamp_i64(i64::from(x), i64::from(lo), i64::from(hi)) as i32
}

/// `round(x / 2^exponent)`, rounding half up (toward +∞): `(x + 2^(e−1)) >> e` in 64 bits, so
/// it never overflows. `exponent` is taken in `0..=62`.
#[inline(always)]
pub fn rounding_divide_by_pot(x: i32, exponent: i32) -> i32 {
    rounding_shift(i64::from(x), exponent) as i32
}

/// `round(x / 2^e)` half up for a 64-bit `x` and `e ∈ 0..=62` (clamped).
#[inline(always)]
fn rounding_shift(x: i64, e: i32) -> i64 {
    let e = e.clamp(0, 62) as u32;
    // 2^(e−1) for e ≥ 1, 0 for e = 0.
    let half = (1i64 << e) >> 1;
    (x + half) >> e
}

/// `x · M` for the real multiplier `M = multiplier · 2^(shift − 31)`, rounded half up, with one
/// rounding: `(x · multiplier + 2^(30−shift)) >> (31 − shift)` in 64 bits, saturated to int32
/// (TFLite's and CMSIS-NN's single-rounding `MultiplyByQuantizedMultiplier`).
#[inline(always)]
pub fn multiply_by_quantized_multiplier(x: i32, multiplier: i32, shift: i32) -> i32 {
    clamp_i64(multiply_wide(x, multiplier, shift), i64::from(i32::MIN), i64::from(i32::MAX)) as i32
}

/// [`multiply_by_quantized_multiplier`] before its saturation (|result| < 2⁶²), for callers
/// that saturate to a narrower range anyway.
#[inline(always)]
pub(crate) fn multiply_wide(x: i32, multiplier: i32, shift: i32) -> i64 {
    let total = 31 - shift.clamp(-31, 30);
    rounding_shift(i64::from(x) * i64::from(multiplier), total)
}

/// `clamp(zero_point + M(acc), −128, 127)`: one output of a quantised layer.
#[inline(always)]
pub fn requantize(acc: i32, multiplier: i32, shift: i32, zero_point: i32) -> i8 {
    let y =
        i64::from(multiply_by_quantized_multiplier(acc, multiplier, shift)) + i64::from(zero_point);
    clamp_i64(y, -128, 127) as i8
}

/// The Q31 multiplier and shift of a real multiplier `m ≥ 0`: `m = multiplier · 2^(shift − 31)`
/// with `multiplier ∈ [2³⁰, 2³¹)` (TFLite's `QuantizeMultiplier`). Used at export; multipliers
/// below `2⁻³¹` become `(0, 0)` and above `2³⁰` saturate.
pub fn quantize_multiplier(m: f64) -> (i32, i32) {
    if !m.is_finite() || m <= 0.0 {
        return (0, 0);
    }
    let (frac, exp) = libm::frexp(m); // m = frac · 2^exp, frac ∈ [0.5, 1)
    let mut q = libm::round(frac * (1u64 << 31) as f64) as i64;
    let mut shift = exp;
    if q == 1i64 << 31 {
        q /= 2;
        shift += 1;
    }
    if shift < -31 {
        return (0, 0);
    }
    if shift > 30 {
        return (i32::MAX, 30);
    }
    (q as i32, shift)
}

/// `clamp(⌊x · inv_scale + ½⌋ + zero_point, −128, 127)`: nearest, halves up; NaN maps to the
/// zero point (real 0). Branch-free: the float → int conversion truncates toward zero and
/// saturates, and the comparison corrects negative values to the floor.
#[inline(always)]
pub fn quantize_f32(x: f32, inv_scale: f32, zero_point: i32) -> i8 {
    let v = x * inv_scale;
    // NaN → 0, then a clamp so that the conversion and the floor correction stay exact.
    let v = crate::math::select(v.is_nan(), 0.0, v);
    let v = crate::math::select(v < -1024.0, -1024.0, v);
    let t = crate::math::select(v > 1024.0, 1024.0, v) + 0.5;
    let i = t as i32;
    let floor = i - i32::from((i as f32) > t);
    clamp_i32(floor + zero_point, -128, 127) as i8
}

/// `out[i] = quantize_f32(xs[i], inv_scale, zero_point)` for every pair of elements: 16 at a
/// time with AVX-512 or 8 with AVX2 where `kernels` allows them (the same operations, so the
/// same values), else one by one.
pub fn quantize_slice(
    kernels: Kernels,
    xs: &[f32],
    out: &mut [i8],
    inv_scale: f32,
    zero_point: i32,
) {
    #[cfg(target_arch = "x86_64")]
    if kernels.vnni() {
        #[allow(unsafe_code)]
        // SAFETY: `kernels` allows AVX-512 VNNI only where the processor has it.
        unsafe {
            crate::kernels::x86::avx512::quantize_slice(xs, out, inv_scale, zero_point)
        };
        return;
    }
    #[cfg(target_arch = "x86_64")]
    if kernels.avx2() {
        #[allow(unsafe_code)]
        // SAFETY: `kernels` allows AVX2 only where the processor has it.
        unsafe {
            crate::kernels::x86::avx2::quantize_slice(xs, out, inv_scale, zero_point)
        };
        return;
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = kernels;
    for (q, &x) in out.iter_mut().zip(xs) {
        *q = quantize_f32(x, inv_scale, zero_point);
    }
}

/// Why a quantised blob was refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct QuantError {
    /// The tensor holding the bad value.
    pub tensor: &'static str,
    /// What is wrong with it.
    pub reason: &'static str,
}

impl core::fmt::Display for QuantError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "{}: {}", self.tensor, self.reason)
    }
}

impl core::error::Error for QuantError {}
