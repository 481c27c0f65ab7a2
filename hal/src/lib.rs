//! `ramm-hal`: how `ramm-core`'s commands reach the HSR.
//!
//! This crate is a skeleton. The device traits, the CAN protocol codec and the SocketCAN,
//! virtual-bus, sim and mock backends are still to be written; nothing here pretends otherwise.
#![no_std]
#![deny(missing_docs)]

/// The core this HAL carries commands for.
pub use ramm_core as core_crate;
