//! Shared pieces of the ramm firmware binaries (`policy-step`, `policy-step-int8`,
//! `rtic-control`), which run the
//! no_std policy engine on a Cortex-M4F/M7 under QEMU:
//! - [`golden`]: the golden-trace run of the policy-step binaries;
//! - [`icount`]: deterministic instruction counts from SysTick under `-icount shift=0`;
//! - [`stack`]: the stack high-water mark (cortex-m-rt's `paint-stack`);
//! - [`line`]: a fixed-size line buffer, so a golden-trace line goes out in one semihosting call;
//! - [`profile`]: the policy step's cost layer by layer on a target's clock, and the
//!   constant-time inputs.
#![no_std]
#![deny(missing_docs)]
#![deny(unsafe_code)]

pub mod golden;
pub mod icount;
pub mod image;
pub mod line;
pub mod profile;
pub mod stack;
