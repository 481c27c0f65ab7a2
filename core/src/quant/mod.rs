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
//! **Rounding.** One policy throughout, gemmlowp's (TFLite's "double rounding"):
//! [`saturating_rounding_doubling_high_mul`] rounds half away from zero, [`rounding_divide_by_pot`]
//! rounds half away from zero, and every fixed-point shift inside the LSTM is a
//! `rounding_divide_by_pot`. The f32 → int8 quantisation of the inputs rounds half away from zero
//! too ([`quantize_f32`]).
//!
//! **Determinism and constant time.** Everything is integer arithmetic with selects, in a fixed
//! order; results are bit-identical on any target, and the reference kernels in [`reference`]
//! (naive loops, no im2col) are the oracle the optimised ones are tested against for exact
//! equality. No kernel branches on data.

pub mod layers;
pub mod lut;
pub mod net;
pub mod reference;
pub mod table;

/// `round(a·b / 2³¹)`, rounding half away from zero, saturating the one overflowing case
/// (`a = b = i32::MIN`): gemmlowp's `SaturatingRoundingDoublingHighMul`.
#[inline(always)]
pub fn saturating_rounding_doubling_high_mul(a: i32, b: i32) -> i32 {
    let ab = i64::from(a) * i64::from(b);
    // nudge = 2³⁰ for ab ≥ 0, 1 − 2³⁰ for ab < 0 (`neg` is 0 or −1).
    let neg = ab >> 63;
    let nudge = (1i64 << 30) + (neg & (1 - (1i64 << 31)));
    let t = ab + nudge;
    // Division by 2³¹ truncating toward zero: add 2³¹ − 1 to negative numbers, then shift.
    let q = (t + ((t >> 63) & ((1i64 << 31) - 1))) >> 31;
    q.min(i64::from(i32::MAX)) as i32
}

/// `round(x / 2^exponent)`, rounding half away from zero: gemmlowp's `RoundingDivideByPOT`.
/// `exponent` is taken in `0..=31`.
#[inline(always)]
pub fn rounding_divide_by_pot(x: i32, exponent: i32) -> i32 {
    let e = exponent.clamp(0, 31) as u32;
    let mask = ((1i64 << e) - 1) as i32;
    let remainder = x & mask;
    let threshold = (mask >> 1) + i32::from(x < 0);
    (x >> e) + i32::from(remainder > threshold)
}

/// `x · M` for the real multiplier `M = multiplier · 2^(shift − 31)`: TFLite's
/// `MultiplyByQuantizedMultiplier` (a left shift first for `shift > 0`, saturating, then the
/// doubling high multiply, then a rounding right shift for `shift < 0`).
#[inline(always)]
pub fn multiply_by_quantized_multiplier(x: i32, multiplier: i32, shift: i32) -> i32 {
    let left = shift.clamp(0, 31) as u32;
    let right = (-shift).clamp(0, 31);
    let shifted = (i64::from(x) << left).clamp(i64::from(i32::MIN), i64::from(i32::MAX)) as i32;
    rounding_divide_by_pot(saturating_rounding_doubling_high_mul(shifted, multiplier), right)
}

/// `clamp(zero_point + M(acc), −128, 127)`: one output of a quantised layer.
#[inline(always)]
pub fn requantize(acc: i32, multiplier: i32, shift: i32, zero_point: i32) -> i8 {
    let y = multiply_by_quantized_multiplier(acc, multiplier, shift).saturating_add(zero_point);
    y.clamp(-128, 127) as i8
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

/// `clamp(round(x · inv_scale) + zero_point, −128, 127)`, rounding half away from zero; NaN
/// maps to the zero point (real 0). Branch-free: the float → int conversion saturates.
#[inline(always)]
pub fn quantize_f32(x: f32, inv_scale: f32, zero_point: i32) -> i8 {
    let v = x * inv_scale;
    let r = (v + 0.5f32.copysign(v)) as i32;
    r.saturating_add(zero_point).clamp(-128, 127) as i8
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
