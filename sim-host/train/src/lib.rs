//! `ramm-train`: teacher training (PPO and distributional PPO) and DAgger distillation on the
//! simulator (docs/reference/rl-spec.md §1–2).
//!
//! The configuration, the algorithms' plain-Rust parts ([`algo`]: GAE, SR(λ) quantile targets,
//! the quantile loss and its naive reference, the Gaussian KL), the recurrent minibatch plan
//! and the observation normaliser are always built; the networks, losses, optimiser and runners
//! use libtorch and are built with the `torch` feature (scripts/torch-env.sh), the one place
//! this crate is gated.

pub mod algo;
pub mod config;
pub mod normaliser;
pub mod recurrent;

#[cfg(feature = "torch")]
pub mod adam;
#[cfg(feature = "torch")]
pub mod checkpoint;
#[cfg(feature = "torch")]
pub mod convs;
#[cfg(feature = "torch")]
pub mod dense;
#[cfg(feature = "torch")]
pub mod distill;
#[cfg(feature = "torch")]
pub mod export;
#[cfg(feature = "torch")]
pub mod inspect;
#[cfg(feature = "torch")]
pub mod log;
#[cfg(feature = "torch")]
pub mod loss;
#[cfg(feature = "torch")]
pub mod model;
#[cfg(feature = "torch")]
pub mod ppo;
#[cfg(feature = "torch")]
pub mod runner;

/// Keeps freed memory in the process instead of returning it to the kernel.
///
/// An update allocates and frees tensors of 1–20 MB hundreds of times (activations of a
/// 6 144-sample minibatch, their gradients, the rollout's copies). glibc serves blocks that size
/// with `mmap` and unmaps them on `free`, so every allocation page-faults and zeroes its pages
/// again: about a tenth of an update in the kernel (docs/BENCHMARKS.md, "Where the update's time
/// goes"). Raising the mmap threshold to its maximum (32 MiB on 64-bit) and the trim threshold
/// keeps those blocks on the heap for reuse. Only the allocator's policy changes, not a value.
/// A no-op on other C libraries.
pub fn keep_freed_memory() {
    #[cfg(all(feature = "torch", target_os = "linux", target_env = "gnu"))]
    #[allow(unsafe_code)]
    // SAFETY: `mallopt` only sets allocator parameters; the values are in glibc's documented
    // ranges, and a refused value leaves the default in place.
    unsafe {
        libc::mallopt(libc::M_MMAP_THRESHOLD, 32 << 20);
        libc::mallopt(libc::M_TRIM_THRESHOLD, 1 << 30);
        libc::mallopt(libc::M_TOP_PAD, 64 << 20);
    }
}
