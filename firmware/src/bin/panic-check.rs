//! `panic-check`: negative control for `scripts/firmware.sh`. It panics at once; with
//! panic-semihosting's `exit` feature QEMU must then exit non-zero, which is what makes a panic
//! in `policy-step` or `rtic-control` fail CI instead of hanging or passing.
#![no_std]
#![no_main]

use cortex_m_rt::entry;
use mps2_pac as _;
use panic_semihosting as _;

#[entry]
fn main() -> ! {
    panic!("panic-check: deliberate panic");
}
