//! The learning algorithms' maths, framework-free: advantage estimation, the distributional
//! targets and loss of DPPO, and the Gaussian KL of the adaptive learning rate.
//!
//! These are the reference semantics (docs/reference/rl-spec.md §1–2) in plain Rust over `[T, E]`
//! row-major buffers (time-major: `x[t * E + e]`). The libtorch trainer computes the same
//! quantities in tensors and is tested against these.

pub mod dppo;
pub mod gae;
pub mod kl;
