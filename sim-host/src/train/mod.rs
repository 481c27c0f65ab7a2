//! Teacher training: PPO and distributional PPO on the simulator (docs/reference/rl-spec.md §1–2).
//!
//! The configuration, the recurrent minibatch plan and the observation normaliser are plain
//! Rust and always built; the networks, losses, optimiser and runner use libtorch and are built
//! with the `train` feature (scripts/torch-env.sh).

pub mod config;
pub mod normaliser;
pub mod recurrent;

#[cfg(feature = "train")]
pub mod adam;
#[cfg(feature = "train")]
pub mod checkpoint;
#[cfg(feature = "train")]
pub mod convs;
#[cfg(feature = "train")]
pub mod dense;
#[cfg(feature = "train")]
pub mod distill;
#[cfg(feature = "train")]
pub mod export;
#[cfg(feature = "train")]
pub mod inspect;
#[cfg(feature = "train")]
pub mod log;
#[cfg(feature = "train")]
pub mod loss;
#[cfg(feature = "train")]
pub mod model;
#[cfg(feature = "train")]
pub mod ppo;
#[cfg(feature = "train")]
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
    #[cfg(all(feature = "train", target_os = "linux", target_env = "gnu"))]
    #[allow(unsafe_code)]
    // SAFETY: `mallopt` only sets allocator parameters; the values are in glibc's documented
    // ranges, and a refused value leaves the default in place.
    unsafe {
        libc::mallopt(libc::M_MMAP_THRESHOLD, 32 << 20);
        libc::mallopt(libc::M_TRIM_THRESHOLD, 1 << 30);
        libc::mallopt(libc::M_TOP_PAD, 64 << 20);
    }
}
