//! The golden-trace run shared by `policy-step` (f32), `policy-step-int8` and
//! `paper-int8-step`.

use core::fmt::Write as _;
use cortex_m_semihosting::{hio, hprintln};
use ramm_core::arch::PolicySpec;
use ramm_core::control::ControlLoop;
use ramm_core::policy::{Policy, PolicyError};
use ramm_core::weights::Blob;
use ramm_weights::reference;

use crate::{icount, line::Line, stack};

/// Runs the reference input sequence through `ControlLoop::tick` with the student `blob` and
/// prints, over semihosting, one golden line per tick, the instructions of each tick and their
/// range, and the stack high-water mark.
///
/// # Errors
/// A blob that does not load as `spec`.
pub fn run(
    spec: &'static PolicySpec,
    blob: &'static [u8],
    counter: &icount::Counter,
    memory: &'static mut [f32],
    scratch: &'static mut [f32],
    obs: &'static mut [f32],
    depth: &'static mut [f32],
) -> Result<(), PolicyError> {
    let blob = Blob::parse(blob)?;
    let policy = Policy::new(spec, &blob, memory, scratch)?;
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
        let _ = reference::write_golden_line(step, &cmd, spec.actions, &mut line);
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
        spec.name(),
        spec.param_count(),
        spec.macs(),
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

/// The whole firmware of a policy-step binary: the SysTick handler of the instruction counter
/// and an `#[entry]` that runs [`run`] with the navigation student `$blob` of architecture
/// `$spec` (a `const` path) on static buffers and exits through semihosting (0 on success).
#[macro_export]
macro_rules! policy_step_main {
    ($spec:path, $blob:expr) => {
        use $spec as SPEC;

        #[cortex_m_rt::exception]
        fn SysTick() {
            $crate::icount::on_wrap();
        }

        #[cortex_m_rt::entry]
        fn main() -> ! {
            // `#[entry]` turns these into `&'static mut` (no `unsafe`, nothing large on the stack).
            static mut MEMORY: [f32; SPEC.memory_len()] = [0.0; SPEC.memory_len()];
            static mut SCRATCH: [f32; SPEC.scratch_len()] = [0.0; SPEC.scratch_len()];
            static mut OBS: [f32; SPEC.obs_len()] = [0.0; SPEC.obs_len()];
            static mut DEPTH: [f32; ramm_core::obs::DEPTH_LEN] = [0.0; ramm_core::obs::DEPTH_LEN];
            use cortex_m_semihosting::debug;
            let code = match cortex_m::Peripherals::take() {
                Some(cp) => {
                    let counter = $crate::icount::Counter::start(cp.SYST);
                    match $crate::golden::run(&SPEC, $blob, &counter, MEMORY, SCRATCH, OBS, DEPTH) {
                        Ok(()) => debug::EXIT_SUCCESS,
                        Err(e) => {
                            cortex_m_semihosting::hprintln!("error: {}", e);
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
    };
}
