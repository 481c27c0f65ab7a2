//! `policy-step-int8`: `policy-step` with the int8 student (`ramm_weights::NAV_STUDENT_CPU_INT8`,
//! selected by `Policy::new` from the blob), checked by `scripts/firmware.sh` against
//! `tests/golden/nav-student-cpu-int8.actions`: host and Cortex-M agree bit for bit in int8 too.
#![no_std]
#![no_main]

use mps2_pac as _; // the interrupt part of the vector table
use panic_semihosting as _;

ramm_firmware::policy_step_main!(
    ramm_core::arch::NAV_STUDENT_CPU,
    ramm_weights::NAV_STUDENT_CPU_INT8
);
