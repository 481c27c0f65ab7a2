//! `constant-time`: the policy step's instruction count on the Cortex-M for each input of
//! `scripts/constant-time.sh` — 0 reference values (1 + (i mod 7)/10), 1 zeros, 2 ±1e30,
//! 3 random, 4 NaN, 5 the observations of a recorded deployment episode — for the f32 and the
//! int8 student.
//!
//! Each input runs `STEPS` steps of `Policy::step` from a reset policy, each step counted to the
//! instruction by QEMU's `-icount shift=8` through SysTick ([`ramm_firmware::icount`]'s
//! `measure_exact`; at `shift=0` a SysTick count is 40 instructions, and a step's reading moved by
//! one count with the counter's phase), and prints one line per step:
//! `ct <format> input <n> step <k> instructions <count>`. `scripts/firmware.sh` fails unless,
//! per format, every step of every input took the same count. The recorded episode is the file
//! `RAMM_CT_FRAMES` names at build time (`ramm bench ir --save-frames`, as the host check
//! makes it), built in by `build.rs`; without it the binary exits non-zero.
#![no_std]
#![no_main]

use core::fmt::Write as _;
use cortex_m_semihosting::{debug, hprintln};
use mps2_pac as _; // the interrupt part of the vector table
use panic_semihosting as _;
use ramm_core::arch::NAV_STUDENT_CPU as SPEC;
use ramm_core::policy::{Policy, PolicyError};
use ramm_core::weights::Blob;
use ramm_firmware::line::Line;
use ramm_firmware::profile;

/// Steps per input.
const STEPS: usize = 3;

/// The recorded deployment episode's observations (f32, little-endian), or nothing.
static FRAMES: &[u8] = include_bytes!(concat!(env!("OUT_DIR"), "/ct-frames.f32"));

#[cortex_m_rt::exception]
fn SysTick() {
    ramm_firmware::icount::on_wrap();
}

fn run(
    counter: &ramm_firmware::icount::Counter,
    memory: &mut [f32],
    scratch: &mut [f32],
    obs: &mut [f32],
) -> Result<bool, PolicyError> {
    // The counter resolves single instructions: one more loop turn is exactly two more.
    let (_, a) = counter.measure_exact(|| ramm_firmware::icount::spin(1000));
    let (_, b) = counter.measure_exact(|| ramm_firmware::icount::spin(1001));
    hprintln!("ct: resolution: 2000 instructions read as {}, 2002 as {}", a, b);
    if b != a + 2 || !(2000..2100).contains(&a) {
        hprintln!(
            "ct: the counter does not resolve single instructions (run with -icount shift=8)"
        );
        return Ok(false);
    }
    let mut action = [0.0f32; SPEC.actions];
    for (format, bytes) in
        [("f32", ramm_weights::NAV_STUDENT_CPU), ("int8", ramm_weights::NAV_STUDENT_CPU_INT8)]
    {
        let blob = Blob::parse(bytes)?;
        let mut policy = Policy::new(&SPEC, &blob, &mut *memory, &mut *scratch)?;
        for input in 0..profile::INPUTS {
            policy.reset();
            for step in 0..STEPS {
                if !profile::fill(input, step, obs, FRAMES) {
                    hprintln!("ct: no recorded episode (build with RAMM_CT_FRAMES)");
                    return Ok(false);
                }
                let slots = counter.masked_clock(|clock| {
                    profile::step_timed(&mut policy, obs, &mut action, clock)
                })?;
                // The clock's readings must be under 2^23 counts apart (icount::masked_clock).
                // A span read across a misplaced wrap comes out 0 (saturated) or 2^24 too long.
                if slots.iter().any(|&c| c == 0 || c >= (1 << 23) - (1 << 20)) {
                    hprintln!(
                        "ct: {} input {} step {}: a layer took nearly 2^23 SysTick counts, which the clock cannot read: {:?}",
                        format,
                        input,
                        step,
                        slots
                    );
                    return Ok(false);
                }
                let mut line = Line::<256>::new();
                let _ = write!(line, "ct {format} input {input} step {step} instructions {}", {
                    counter.instructions(slots.iter().sum())
                });
                let _ = write!(line, " layers");
                for &c in &slots {
                    let _ = write!(line, " {}", counter.instructions(c));
                }
                hprintln!("{}", line.as_str());
            }
        }
    }
    Ok(true)
}

#[cortex_m_rt::entry]
fn main() -> ! {
    static mut MEMORY: [f32; SPEC.memory_len()] = [0.0; SPEC.memory_len()];
    static mut SCRATCH: [f32; SPEC.scratch_len()] = [0.0; SPEC.scratch_len()];
    static mut OBS: [f32; SPEC.obs_len()] = [0.0; SPEC.obs_len()];
    let code = match cortex_m::Peripherals::take() {
        Some(cp) => {
            let counter = ramm_firmware::icount::Counter::start(cp.SYST);
            match run(&counter, MEMORY, SCRATCH, OBS) {
                Ok(true) => debug::EXIT_SUCCESS,
                Ok(false) => debug::EXIT_FAILURE,
                Err(e) => {
                    hprintln!("ct: error: {}", e);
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
