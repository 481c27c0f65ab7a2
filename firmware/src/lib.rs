//! Shared pieces of the ramm firmware binaries (`policy-step`, `rtic-control`), which run the
//! no_std policy engine on a Cortex-M4F/M7 under QEMU:
//! - [`icount`]: deterministic instruction counts from SysTick under `-icount shift=0`;
//! - [`stack`]: the stack high-water mark (cortex-m-rt's `paint-stack`);
//! - [`line`]: a fixed-size line buffer, so a golden-trace line goes out in one semihosting call.
#![no_std]
#![deny(missing_docs)]
#![deny(unsafe_code)]

pub mod icount;
pub mod line;
pub mod stack;
