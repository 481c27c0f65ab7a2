//! f32 neural-network layers over borrowed weights and caller-owned buffers.
//!
//! Each layer borrows its weights (zero-copy from a blob, PyTorch layouts), is shape-checked once
//! at construction, and writes into buffers its caller owns — nothing is allocated and nothing
//! large moves by value. Every loop bound comes from the shapes, so a forward pass executes the
//! same instructions whatever the data.
//!
//! Beside every optimised kernel sits a naive one in [`reference`](mod@reference); the property tests in
//! `core/tests/kernels.rs` compare them over random shapes and values with named tolerances.
//!
//! | layer | weights | input → output |
//! |---|---|---|
//! | [`Linear`] | `W [out, in]`, `b [out]` | `[in] → [out]` |
//! | [`Conv2d`] | `W [out, in, kh, kw]`, `b [out]` | `[in, h, w] → [out, h', w']` (CHW) |
//! | [`Lstm`] | `W_ih [4H, in]`, `W_hh [4H, H]`, folded `b [4H]` | `x [in]`, `(h, c) [H]` in place |

pub mod activation;
pub(crate) mod conv2d;
mod dot;
mod gemv;
mod linear;
mod lstm;
pub mod reference;

pub(crate) use dot::LANES as F32_LANES;
pub(crate) use gemv::ROWS as GEMV_ROWS;

pub use conv2d::Conv2d;
pub use dot::dot;
pub use gemv::gemv_acc;
pub use linear::Linear;
pub use lstm::Lstm;

/// A shape that does not fit: a layer constructed or called with the wrong sizes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ShapeError {
    /// What was being checked.
    pub what: &'static str,
    /// The length the layer needs.
    pub expected: usize,
    /// The length it got.
    pub found: usize,
}

impl core::fmt::Display for ShapeError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "{}: expected {} elements, found {}", self.what, self.expected, self.found)
    }
}

impl core::error::Error for ShapeError {}

/// `Ok` when `found == expected`, else a [`ShapeError`] naming `what`.
pub(crate) fn check_len(
    what: &'static str,
    expected: usize,
    found: usize,
) -> Result<(), ShapeError> {
    check(what, expected, found)
}

/// `Ok` when `found == expected`.
pub(crate) fn check(what: &'static str, expected: usize, found: usize) -> Result<(), ShapeError> {
    if expected == found { Ok(()) } else { Err(ShapeError { what, expected, found }) }
}
