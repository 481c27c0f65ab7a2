//! `rtic-control`: the 30 Hz control loop as an RTIC 2 task on the Cortex-M4F (QEMU mps2-an386).
//!
//! Shows that the core's API fits RTIC:
//! - the [`ControlLoop`] is a `#[local]` resource, so it is `Send` (it holds `&'static` weights
//!   and `&'static mut` buffers, no interior mutability);
//! - its buffers (LSTM memory, scratch, observation, depth frame) are `#[init(local = [...])]`
//!   statics handed over as `&'static mut`, never moved by value (a 20 KB depth array returned
//!   by value in `init`'s `Shared` struct overflowed the stack into `.bss` on a 64 KB part and the
//!   app hung silently: cortex-m-rt has no stack guard);
//! - the task is periodic with `Mono::delay_until(next).await; next += PERIOD`, and `tick` gets
//!   the time as an input (`Mono::now()` in µs).
//!
//! The monotonic is rtic-monotonics' SysTick at 1 MHz, so one tick is one µs of the core's
//! `Instant` clock and the period is exactly `PERIOD_30HZ_US` (33 333 µs); 25 MHz SYSCLK / 1 MHz
//! divides evenly. The sensor input is the reference sequence of the golden trace, stamped with
//! the task's own clock, and `tick` gets the real wake-up time (at most a µs after the deadline
//! under QEMU), so the raw policy actions equal the host's golden lines bit for bit
//! (`scripts/firmware.sh` compares them); the post-processed setpoints use the measured `dt`.
//! It runs `reference::STEPS` ticks, prints each and exits 0 via semihosting.
#![no_std]
#![no_main]

use panic_semihosting as _;
use rtic_monotonics::systick::prelude::*;

systick_monotonic!(Mono, 1_000_000);

/// One control period: 33 333 ticks of the 1 MHz monotonic.
const PERIOD: fugit::MicrosDurationU64 =
    fugit::MicrosDurationU64::from_ticks(ramm_core::time::PERIOD_30HZ_US);

#[rtic::app(device = mps2_pac, peripherals = false, dispatchers = [I2S, TSC])]
mod app {
    use super::{Mono, PERIOD};
    use core::fmt::Write as _;
    use cortex_m_semihosting::{debug, hio, hprintln};
    use ramm_core::arch::NAV_STUDENT_CPU;
    use ramm_core::control::{ControlLoop, Mode};
    use ramm_core::obs::DEPTH_LEN;
    use ramm_core::time::Instant;
    use ramm_firmware::line::Line;
    use ramm_weights::reference;
    use rtic_monotonics::systick::prelude::*;

    #[shared]
    struct Shared {}

    #[local]
    struct Local {
        ctl: ControlLoop<'static, 'static>,
        depth: &'static mut [f32],
    }

    fn exit_with(code: debug::ExitStatus) -> ! {
        debug::exit(code);
        loop {
            cortex_m::asm::wfi();
        }
    }

    #[init(local = [
        memory: [f32; NAV_STUDENT_CPU.memory_len()] = [0.0; NAV_STUDENT_CPU.memory_len()],
        scratch: [f32; NAV_STUDENT_CPU.scratch_len()] = [0.0; NAV_STUDENT_CPU.scratch_len()],
        obs: [f32; NAV_STUDENT_CPU.obs_len()] = [0.0; NAV_STUDENT_CPU.obs_len()],
        depth_buf: [f32; DEPTH_LEN] = [0.0; DEPTH_LEN],
    ])]
    fn init(cx: init::Context) -> (Shared, Local) {
        Mono::start(cx.core.SYST, mps2_pac::SYSCLK_HZ);
        let ctl = match ramm_firmware::image::nav_student(
            cx.local.memory,
            cx.local.scratch,
            cx.local.obs,
        ) {
            Ok(ctl) => ctl,
            Err(e) => {
                hprintln!("rtic: error: {}", e);
                exit_with(debug::EXIT_FAILURE)
            }
        };
        hprintln!(
            "rtic: {} at {} Hz (period {} us), SysTick monotonic at 1 MHz",
            NAV_STUDENT_CPU.name(),
            1_000_000 / PERIOD.as_ticks(),
            PERIOD.as_ticks()
        );
        if control::spawn().is_err() {
            exit_with(debug::EXIT_FAILURE);
        }
        (Shared {}, Local { ctl, depth: cx.local.depth_buf })
    }

    #[task(local = [ctl, depth], priority = 1)]
    async fn control(cx: control::Context) {
        let ctl = cx.local.ctl;
        let depth: &mut [f32] = cx.local.depth;
        let mut out = hio::hstdout().ok();
        let mut line = Line::<512>::new();
        let mut next = Mono::now();
        let mut depth_stamp = Instant::ZERO;
        let mut max_lag = 0;
        for step in 0..reference::STEPS {
            Mono::delay_until(next).await;
            let now = Instant::from_micros(Mono::now().as_ticks());
            let lag = now.as_micros() - next.as_ticks();
            max_lag = max_lag.max(lag);
            // The sensors of this tick: the reference sequence, stamped by our clock (a new depth
            // frame every `DEPTH_EVERY_TICKS` ticks, as the 10 Hz camera under 30 Hz control).
            reference::depth(step, depth);
            if step.is_multiple_of(ramm_core::obs::DEPTH_EVERY_TICKS as usize) {
                depth_stamp = now;
            }
            let mut frame = reference::sensor_frame(step, depth);
            frame.proprio_stamp = now;
            frame.depth_stamp = depth_stamp;
            let beta = reference::BETA.get(step).copied().unwrap_or(0.0);

            let cmd = ctl.tick(now, &frame, beta);

            let [vx, vy, wz] = cmd.setpoint.base_twist;
            let mode = if cmd.mode == Mode::Policy { "policy" } else { "safe" };
            hprintln!(
                "tick {} t {} us (lag {} us) beta {} twist {:.4} {:.4} {:.4} mode {}",
                step,
                now.as_micros(),
                lag,
                cmd.beta,
                vx,
                vy,
                wz,
                mode
            );
            line.clear();
            let _ = reference::write_golden_line(step, &cmd, NAV_STUDENT_CPU.actions, &mut line);
            let _ = line.write_char('\n');
            if let Some(o) = out.as_mut() {
                let _ = o.write_str(line.as_str());
            }
            next += PERIOD;
        }
        let s = ctl.stats();
        hprintln!(
            "rtic: {} ticks, {} overruns, {} safe ticks, max wake-up lag {} us, stack high-water {} bytes",
            s.ticks,
            s.overruns,
            s.safe_ticks,
            max_lag,
            ramm_firmware::stack::high_water()
        );
        exit_with(debug::EXIT_SUCCESS)
    }
}
