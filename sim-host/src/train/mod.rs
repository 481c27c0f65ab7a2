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
