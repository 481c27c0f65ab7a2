//! `paper-int8-step`: the `paper` profile's navigation student (LSTM 256, the DQN depth stack:
//! 1.73 M parameters) in int8, run through the control loop on the reference input. It proves
//! that the profile whose f32 weights (6.9 MB) cannot fit a 2 MiB flash does fit in int8, and
//! measures its instructions per tick. `scripts/firmware.sh` quantises a deterministic untrained
//! blob of that profile (`ramm export untrained`, then `ramm export int8`; no trained paper-profile
//! student exists) and passes it in `RAMM_PAPER_INT8_BLOB`; there is no golden trace for it.
#![no_std]
#![no_main]

use mps2_pac as _; // the interrupt part of the vector table
use panic_semihosting as _;
use ramm_core::weights::Aligned;

static BLOB: &Aligned<[u8]> =
    &Aligned(*include_bytes!(concat!(env!("OUT_DIR"), "/nav-student-paper-int8.rmw")));

ramm_firmware::policy_step_main!(ramm_core::arch::NAV_STUDENT_PAPER, &BLOB.0);
