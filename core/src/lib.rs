//! `ramm-core`: the `#![no_std]`, allocation-free heart of ramm.
//!
//! Everything that must behave identically in the simulator, in training and on the robot lives
//! here: the risk distortions ([`risk`]), the f32 and int8 layers ([`nn`], [`qnn`]) over the
//! per-architecture kernels ([`kernels`]), the architecture description shared with the trainer
//! ([`arch`]), the policies ([`policy`]: f32 and int8), the observation and action layouts
//! ([`obs`], [`action`]), the 30 Hz control step ([`control`]) and the weights-blob parser
//! ([`weights`]).
//!
//! Contracts (see the workspace `README.md`):
//! - no heap, no `std`, no panicking paths on the control step (`unwrap`, `expect`, `panic!` and
//!   slice indexing are denied by lint);
//! - the work of a step depends only on shapes, never on data;
//! - the same weights and inputs give bit-identical outputs on the host and on a Cortex-M.
//!
#![doc = include_str!("../README.md")]
#![no_std]
#![deny(missing_docs)]
#![deny(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic,
    clippy::indexing_slicing,
    clippy::unreachable,
    clippy::todo,
    clippy::unimplemented
)]

pub mod action;
pub mod arch;
pub mod camera;
pub mod control;
pub mod kernels;
pub mod math;
pub mod nn;
pub mod obs;
mod phase;
pub mod policy;
pub mod qnn;
pub mod risk;
pub mod time;
pub mod weights;
