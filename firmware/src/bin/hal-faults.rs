//! `hal-faults`: the fault cases of `hal/tests/vbus_faults.rs` on the Cortex-M. The same source
//! as the host's tests (`hal/tests/vbus_faults/cases.rs`, with its rig `hal/tests/common`): the
//! controller (`Cycle` + `HsrCan`) and the simulated HSR node over the virtual bus, under each
//! injected fault — lost, delayed, reordered, malformed and replayed frames, error frames,
//! bus-off, the robot's e-stop and the controller's, a drive fault, floods of junk. Prints one
//! line per case that passed (`hal-faults: ok <case>`) and the count; a failed assertion panics,
//! which exits QEMU non-zero (`scripts/firmware.sh` fails on either).
#![no_std]
#![no_main]

use cortex_m_semihosting::{debug, hprintln};
use mps2_pac as _; // the interrupt part of the vector table
use panic_semihosting as _;

#[path = "../../../hal/tests/common/mod.rs"]
mod common;

#[path = "../../../hal/tests/vbus_faults/cases.rs"]
mod cases;

#[cortex_m_rt::entry]
fn main() -> ! {
    for (name, case) in cases::ALL {
        case();
        hprintln!("hal-faults: ok {}", name);
    }
    hprintln!("hal-faults: PASS, {} cases", cases::ALL.len());
    debug::exit(debug::EXIT_SUCCESS);
    loop {
        cortex_m::asm::wfi();
    }
}
