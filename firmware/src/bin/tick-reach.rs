//! `tick-reach`: `ControlLoop::tick` behind a symbol of its own (`ramm_tick`, never inlined),
//! for `scripts/panic-reach.sh`, which reads this ELF's call graph from `ramm_tick` and reports
//! every panic entry point reachable from it. It runs the golden trace's inputs through
//! `ramm_tick` (so the function is real and used) and exits 0.
#![no_std]
#![no_main]

use cortex_m_semihosting::{debug, hprintln};
use mps2_pac as _; // the interrupt part of the vector table
use panic_semihosting as _;
use ramm_core::arch::NAV_STUDENT_CPU as SPEC;
use ramm_core::control::{Command, ControlLoop, SensorFrame};
use ramm_core::time::Instant;
use ramm_weights::reference;

/// One control tick: the root of the call graph `panic-reach.sh` walks.
#[inline(never)]
#[unsafe(no_mangle)]
pub fn ramm_tick(
    ctl: &mut ControlLoop<'_, '_>,
    now: Instant,
    frame: &SensorFrame<'_>,
    beta: f32,
) -> Command {
    ctl.tick(now, frame, beta)
}

#[cortex_m_rt::entry]
fn main() -> ! {
    static mut MEMORY: [f32; SPEC.memory_len()] = [0.0; SPEC.memory_len()];
    static mut SCRATCH: [f32; SPEC.scratch_len()] = [0.0; SPEC.scratch_len()];
    static mut OBS: [f32; SPEC.obs_len()] = [0.0; SPEC.obs_len()];
    static mut DEPTH: [f32; ramm_core::obs::DEPTH_LEN] = [0.0; ramm_core::obs::DEPTH_LEN];
    let code = match ramm_firmware::image::nav_student(MEMORY, SCRATCH, OBS) {
        Ok(mut ctl) => {
            let mut safe = 0;
            for step in 0..reference::STEPS {
                reference::depth(step, DEPTH);
                let frame = reference::sensor_frame(step, DEPTH);
                let beta = reference::BETA.get(step).copied().unwrap_or(0.0);
                let cmd = ramm_tick(&mut ctl, reference::now(step), &frame, beta);
                safe += usize::from(cmd.mode != ramm_core::control::Mode::Policy);
            }
            hprintln!("tick-reach: {} ticks, {} safe", reference::STEPS, safe);
            debug::EXIT_SUCCESS
        }
        Err(e) => {
            hprintln!("tick-reach: error: {}", e);
            debug::EXIT_FAILURE
        }
    };
    debug::exit(code);
    loop {
        cortex_m::asm::wfi();
    }
}
