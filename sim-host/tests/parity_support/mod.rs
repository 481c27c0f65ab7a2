//! Error measures of the parity tests (`onnx.rs`, `train.rs`) that keep a NaN: `f32::max` drops
//! a NaN, so an engine that outputs NaN would pass a bound on the largest difference.

/// The largest `|a − b|`, NaN if any difference is NaN.
pub fn max_abs_diff<'a>(pairs: impl IntoIterator<Item = (&'a f32, &'a f32)>) -> f32 {
    pairs.into_iter().map(|(a, b)| (a - b).abs()).fold(0.0, worse)
}

/// The larger of two errors, NaN once either is NaN.
pub fn worse(worst: f32, err: f32) -> f32 {
    if worst.is_nan() || err.is_nan() { f32::NAN } else { worst.max(err) }
}
