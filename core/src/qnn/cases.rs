//! Test cases shared by the vector kernels' tests (AVX2 and AVX-512): each kernel is checked
//! against the scalar code on the same inputs.

/// A xorshift generator.
pub(crate) fn rng(mut seed: u32) -> impl FnMut() -> u32 {
    move || {
        seed ^= seed << 13;
        seed ^= seed >> 17;
        seed ^= seed << 5;
        seed
    }
}

/// `(acc, bias, multiplier, shift, zero_point)` of 4 000 requantisations of `N` lanes: int32
/// edges, full-range and shifted accumulators, shifts beyond the valid range, every zero point.
pub(crate) fn requant_cases<const N: usize>() -> impl Iterator<Item = ([i32; N], i32, i32, i32, i32)>
{
    let mut next = rng(0x1357_9bdf);
    let edges = [i32::MIN, i32::MIN + 1, -1, 0, 1, i32::MAX - 1, i32::MAX];
    (0..4000usize).map(move |round| {
        let acc: [i32; N] = core::array::from_fn(|j| match round % 4 {
            0 => edges.get((j + round) % edges.len()).copied().unwrap_or(0),
            1 => next() as i32,
            _ => (next() as i32) >> (next() % 31),
        });
        let bias = if round % 3 == 0 { 0 } else { (next() as i32) >> (next() % 31) };
        let multiplier = if round % 5 == 0 { next() as i32 } else { (next() >> 1) as i32 };
        let shift = (next() % 80) as i32 - 40;
        let zp = (next() % 256) as i32 - 128;
        (acc, bias, multiplier, shift, zp)
    })
}

/// 203 f32 inputs of the input quantisation (NaN, ±∞, ±0, halves, and values past ±1024 at
/// every `(inv_scale, zero_point)` of [`QUANT_PARAMS`]).
pub(crate) fn quantisation_inputs() -> [f32; 203] {
    let mut next = rng(0x0f0f_1234);
    let mut xs: [f32; 203] =
        core::array::from_fn(|_| f32::from_bits(next()) % 3000.0 * (next() % 3) as f32);
    let specials = [f32::NAN, f32::INFINITY, f32::NEG_INFINITY, -0.0, 0.5, -0.5, 1.5, -2.5];
    for (x, s) in xs.iter_mut().zip(specials) {
        *x = s;
    }
    xs
}

/// `(inv_scale, zero_point)` pairs for [`quantisation_inputs`].
pub(crate) const QUANT_PARAMS: [(f32, i32); 5] =
    [(1.0, 0), (0.37, -128), (12.5, 127), (1e-3, 5), (3e4, -7)];
