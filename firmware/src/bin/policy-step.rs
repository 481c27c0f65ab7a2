//! `policy-step`: the shipped navigation student on a Cortex-M, checked against the host.
//!
//! Runs the golden trace of `tests/tests/golden.rs` — the reference input sequence through
//! `ControlLoop::tick`, with the episode reset in the middle — and prints, over semihosting:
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

use core::fmt::Write as _;
use cortex_m_rt::{entry, exception};
use cortex_m_semihosting::{debug, hio, hprintln};
use mps2_pac as _; // the interrupt part of the vector table
use panic_semihosting as _;
use ramm_core::arch::NAV_STUDENT_CPU;
use ramm_core::control::ControlLoop;
use ramm_core::obs::DEPTH_LEN;
use ramm_core::policy::{Policy, PolicyError};
use ramm_core::weights::Blob;
use ramm_firmware::{icount, line::Line, stack};
use ramm_weights::reference;

const SPEC: &ramm_core::arch::PolicySpec = &NAV_STUDENT_CPU;

#[exception]
fn SysTick() {
    icount::on_wrap();
}

#[entry]
fn main() -> ! {
    // `#[entry]` turns these into `&'static mut` (no `unsafe`, nothing large on the stack).
    static mut MEMORY: [f32; NAV_STUDENT_CPU.memory_len()] = [0.0; NAV_STUDENT_CPU.memory_len()];
    static mut SCRATCH: [f32; NAV_STUDENT_CPU.scratch_len()] = [0.0; NAV_STUDENT_CPU.scratch_len()];
    static mut OBS: [f32; NAV_STUDENT_CPU.obs_len()] = [0.0; NAV_STUDENT_CPU.obs_len()];
    static mut DEPTH: [f32; DEPTH_LEN] = [0.0; DEPTH_LEN];

    let code = match cortex_m::Peripherals::take() {
        Some(cp) => {
            let counter = icount::Counter::start(cp.SYST);
            match run(&counter, MEMORY, SCRATCH, OBS, DEPTH) {
                Ok(()) => debug::EXIT_SUCCESS,
                Err(e) => {
                    hprintln!("error: {}", e);
                    debug::EXIT_FAILURE
                }
            }
        }
        None => debug::EXIT_FAILURE,
    };
    debug::exit(code);
    loop {
        cortex_m::asm::wfi();
    }
}

fn run(
    counter: &icount::Counter,
    memory: &'static mut [f32],
    scratch: &'static mut [f32],
    obs: &'static mut [f32],
    depth: &'static mut [f32],
) -> Result<(), PolicyError> {
    let blob = Blob::parse(ramm_weights::NAV_STUDENT_CPU)?;
    let policy = Policy::new(SPEC, &blob, memory, scratch)?;
    let mut ctl = ControlLoop::new(policy, reference::CONFIG, obs)?;
    let mut out = hio::hstdout().ok();
    let mut instructions = [0u64; reference::STEPS];
    let mut line = Line::<512>::new();

    for (step, n) in instructions.iter_mut().enumerate() {
        reference::depth(step, depth);
        let frame = reference::sensor_frame(step, depth);
        let beta = reference::BETA.get(step).copied().unwrap_or(0.0);
        let (cmd, count) = counter.measure(|| ctl.tick(reference::now(step), &frame, beta));
        *n = count;
        line.clear();
        let _ = reference::write_golden_line(step, &cmd, SPEC.actions, &mut line);
        let _ = line.write_char('\n');
        if let Some(o) = out.as_mut() {
            let _ = o.write_str(line.as_str());
        }
    }

    let (min, max) = instructions.iter().fold((u64::MAX, 0), |(lo, hi), &n| (lo.min(n), hi.max(n)));
    for (step, n) in instructions.iter().enumerate() {
        hprintln!("step {} instructions {}", step, n);
    }
    hprintln!("instructions per step: {} .. {}", min, max);
    hprintln!(
        "policy {}: {} params, {} MACs/step; icount: {} instructions per SysTick count",
        SPEC.name(),
        SPEC.param_count(),
        SPEC.macs(),
        counter.instructions_per_tick()
    );
    let (lo, hi) = stack::region();
    hprintln!(
        "stack high-water: {} bytes (region {:#010x}..{:#010x})",
        stack::high_water(),
        lo,
        hi
    );
    Ok(())
}
