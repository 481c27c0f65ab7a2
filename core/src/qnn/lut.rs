//! σ and tanh on int16 Q3.12 inputs, from 2049-entry Q0.15 tables with linear interpolation.
//!
//! The tables sample the whole Q3.12 range `[−8, 8]` every `1/128` (`2⁵` input steps; 4 KiB
//! each); an input `u = x + 2¹⁵ ∈ [0, 2¹⁶)` reads entries `u >> 5` and the next, and
//! interpolates with the remaining 5 bits, rounding half up. Over all 2¹⁶ inputs the result is within 1.5 output LSB
//! (`2⁻¹⁵`) of the exact function (`tests::interpolation_error_is_within_one_and_a_half_lsb`
//! prints the worst case of each).

#[path = "lut_tables.rs"]
mod tables;
pub use tables::{SIGMOID, TANH};

/// Interpolates `table` at the Q3.12 input `x`.
#[inline(always)]
fn interpolate(table: &[i16; 2049], x: i16) -> i16 {
    let u = (i32::from(x) + 32768) as u32; // 0..=65535
    let i = (u >> 5) as usize; // 0..=2047
    let f = (u & 31) as i32;
    let a = i32::from(table.get(i).copied().unwrap_or(0));
    let b = i32::from(table.get(i + 1).copied().unwrap_or(0));
    // Between two int16 entries (f ≤ 31 < 32), so the cast is exact.
    (a + super::rounding_divide_by_pot((b - a) * f, 5)) as i16
}

/// `σ(x)`: Q3.12 in, Q0.15 out (`[0, 32767]`).
#[inline(always)]
pub fn sigmoid(x: i16) -> i16 {
    interpolate(&SIGMOID, x)
}

/// `tanh(x)`: Q3.12 in, Q0.15 out (`[−32768, 32767]`).
#[inline(always)]
pub fn tanh(x: i16) -> i16 {
    interpolate(&TANH, x)
}

#[cfg(test)]
#[allow(clippy::indexing_slicing)]
mod tests {
    use super::*;

    fn round_half_up(v: f64) -> i64 {
        libm::floor(v + 0.5) as i64
    }

    /// The committed tables are the formula, entry for entry.
    #[test]
    fn tables_match_the_formula() {
        for i in 0..2049 {
            let x = -8.0 + i as f64 / 128.0;
            let s = round_half_up(32768.0 / (1.0 + libm::exp(-x))).clamp(0, 32767);
            let t = round_half_up(32768.0 * libm::tanh(x)).clamp(-32768, 32767);
            assert_eq!(i64::from(SIGMOID[i]), s, "sigmoid entry {i}");
            assert_eq!(i64::from(TANH[i]), t, "tanh entry {i}");
        }
    }

    /// Over every one of the 2¹⁶ inputs, the interpolated value is within 1.5 LSB of the exact
    /// function: the table's rounding (½), the interpolation's rounding (½) and the chord's
    /// error (≤ h²·max|f''|/8 ≈ 0.02 LSB for σ, 0.2 for tanh at h = 1/128).
    #[test]
    fn interpolation_error_is_within_one_and_a_half_lsb() {
        let (mut worst_s, mut worst_t) = (0.0f64, 0.0f64);
        for x in i16::MIN..=i16::MAX {
            let r = f64::from(x) / 4096.0;
            let s = 32768.0 / (1.0 + libm::exp(-r));
            let t = 32768.0 * libm::tanh(r);
            worst_s = worst_s.max((f64::from(sigmoid(x)) - s.min(32767.0)).abs());
            worst_t = worst_t.max((f64::from(tanh(x)) - t.clamp(-32768.0, 32767.0)).abs());
        }
        extern crate std;
        std::println!("worst error: sigmoid {worst_s:.3} LSB, tanh {worst_t:.3} LSB");
        assert!(worst_s <= 1.5, "sigmoid error {worst_s} LSB");
        assert!(worst_t <= 1.5, "tanh error {worst_t} LSB");
    }

    /// Monotone, like the functions.
    #[test]
    fn interpolated_functions_are_monotone() {
        let (mut s0, mut t0) = (sigmoid(i16::MIN), tanh(i16::MIN));
        for x in i16::MIN + 1..=i16::MAX {
            let (s, t) = (sigmoid(x), tanh(x));
            assert!(s >= s0 && t >= t0, "at {x}");
            (s0, t0) = (s, t);
        }
    }
}
