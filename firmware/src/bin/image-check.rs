//! `image-check`: negative control for `scripts/firmware.sh`. It loads the shipped f32 student
//! with the int8 student's manifest — a manifest that does not describe the blob in flash —
//! through the same [`ramm_firmware::image::checked_config`] the RTIC app uses; the check must
//! refuse it (checksum and dtype mismatch), so the firmware prints the reason and exits
//! non-zero without stepping the policy. The right manifest must pass: a check that refused
//! everything would pass this control too.
#![no_std]
#![no_main]

use cortex_m_rt::entry;
use cortex_m_semihosting::{debug, hprintln};
use mps2_pac as _;
use panic_semihosting as _;
use ramm_core::arch::NAV_STUDENT_CPU;
use ramm_core::weights::Blob;
use ramm_weights::reference;

#[entry]
fn main() -> ! {
    let code = match Blob::parse(ramm_weights::NAV_STUDENT_CPU) {
        Err(e) => {
            hprintln!("image-check: the shipped blob does not parse: {}", e);
            debug::EXIT_SUCCESS // 0 fails the control: this is not the refusal it checks
        }
        Ok(blob) => {
            let check = |m| {
                ramm_firmware::image::checked_config(&NAV_STUDENT_CPU, &blob, m, reference::CONFIG)
            };
            match (
                check(ramm_weights::NAV_STUDENT_CPU_MANIFEST),
                check(ramm_weights::NAV_STUDENT_CPU_INT8_MANIFEST),
            ) {
                (Ok(c), Err(e)) => {
                    hprintln!(
                        "image-check: own manifest accepted, beta range {} .. {}",
                        c.beta_range.0,
                        c.beta_range.1
                    );
                    hprintln!("image-check: refused: {}", e);
                    debug::EXIT_FAILURE
                }
                (own, other) => {
                    hprintln!(
                        "image-check: own manifest ok {}, foreign manifest ok {}: wrong verdicts",
                        own.is_ok(),
                        other.is_ok()
                    );
                    debug::EXIT_SUCCESS
                }
            }
        }
    };
    debug::exit(code);
    loop {
        cortex_m::asm::wfi();
    }
}
