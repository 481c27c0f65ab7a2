//! `policy-step`: the shipped navigation student on a Cortex-M, checked against the host.
//!
//! Runs the golden trace of `tests/tests/golden.rs` — the reference input sequence through
//! `ControlLoop::tick`, with the episode reset in the middle — and prints, over semihosting
//! ([`ramm_firmware::golden::run`]):
//! 1. one golden line per tick (`step N action … twist … arm … mode …`, f32 bits in hex, written
//!    by `ramm_weights::reference::write_golden_line`, the same function the host test uses), so
//!    `scripts/firmware.sh` compares them with `tests/golden/nav-student-cpu.actions` as text;
//! 2. the instructions each tick took (QEMU `-icount shift=0` + SysTick, see `ramm_firmware::icount`)
//!    and `instructions per step: min .. max`;
//! 3. the stack high-water mark.
//!
//! Exits 0 through semihosting; any error or panic exits non-zero (panic-semihosting `exit`).
#![no_std]
#![no_main]

use mps2_pac as _; // the interrupt part of the vector table
use panic_semihosting as _;

ramm_firmware::policy_step_main!(ramm_core::arch::NAV_STUDENT_CPU, ramm_weights::NAV_STUDENT_CPU);
