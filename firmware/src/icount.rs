//! Instruction counting under QEMU with `-icount shift=0`.
//!
//! With `-icount shift=0` every guest instruction advances QEMU's virtual clock by exactly 1 ns,
//! and SysTick on the core clock source counts the board's SYSCLK (25 MHz on mps2-an386/an500)
//! in that virtual time: one SysTick count is 40 instructions. [`Counter::start`] measures the
//! ratio with a loop of known length instead of assuming it, so a different board clock or QEMU
//! version cannot silently scale the numbers. Resolution: one SysTick count.
//!
//! SysTick runs with reload `0xFF_FFFF`; its exception counts the wraps (every 2^24 counts), so
//! spans of any length are measured. The binary's `SysTick` handler must call [`on_wrap`].
//!
//! These are instruction counts of the real Thumb-2 code, not cycles: QEMU models no pipeline,
//! wait states or caches (DWT CYCCNT reads 0). On hardware, use DWT CYCCNT instead.

use core::sync::atomic::{AtomicU32, Ordering};
use cortex_m::peripheral::{SYST, syst::SystClkSource};

static WRAPS: AtomicU32 = AtomicU32::new(0);

/// SysTick reload: the full 24-bit range.
const RELOAD: u32 = 0x00FF_FFFF;

/// Call from the `SysTick` exception handler: one more wrap of the 24-bit counter.
pub fn on_wrap() {
    WRAPS.fetch_add(1, Ordering::Relaxed);
}

/// A running SysTick counter, calibrated in instructions.
pub struct Counter {
    _syst: SYST,
    /// The calibration loop's instructions and the SysTick counts they took.
    cal: (u64, u64),
}

impl core::fmt::Debug for Counter {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Counter").field("cal", &self.cal).finish_non_exhaustive()
    }
}

impl Counter {
    /// Starts SysTick (core clock, reload `0xFF_FFFF`, wrap exception on) and calibrates.
    pub fn start(mut syst: SYST) -> Self {
        syst.disable_counter();
        syst.set_clock_source(SystClkSource::Core);
        syst.set_reload(RELOAD);
        syst.clear_current();
        syst.enable_interrupt();
        syst.enable_counter();
        // After clear_current the counter reads 0 until its first reload, which raises no
        // exception; wait for it so the first span is not off by one wrap.
        while SYST::get_current() == 0 {}
        let mut c = Self { _syst: syst, cal: (1, 1) };
        c.cal = c.calibrate_exact();
        c
    }

    /// SysTick counts since start (monotonic, 64-bit).
    pub fn ticks(&self) -> u64 {
        loop {
            let w = WRAPS.load(Ordering::Acquire);
            let v = SYST::get_current();
            // A wrap between the two reads is serviced at once (interrupts are enabled), so
            // WRAPS changes and the pair is read again.
            if WRAPS.load(Ordering::Acquire) == w {
                return (u64::from(w) << 24) + u64::from(RELOAD - v);
            }
        }
    }

    /// Whole instructions per SysTick count, from the calibration (40 on QEMU's MPS2 boards with
    /// `-icount shift=0`; at least 1).
    pub fn instructions_per_tick(&self) -> u64 {
        let (instructions, counts) = self.cal;
        ((instructions + counts / 2) / counts).max(1)
    }

    /// Runs `f` and returns its result and the instructions it took.
    pub fn measure<R>(&self, f: impl FnOnce() -> R) -> (R, u64) {
        let t0 = self.ticks();
        let r = f();
        let t1 = self.ticks();
        (r, (t1 - t0) * self.instructions_per_tick())
    }

    /// Runs `f`, which must take fewer than 2^23 SysTick counts, and returns its result and the
    /// instructions it took, computed from the calibration as a ratio ([`Counter::masked_clock`]
    /// and [`Counter::instructions`]). Run QEMU with `-icount shift=8`: an instruction is then
    /// 256 ns, 6.4 SysTick counts of 40 ns, and a span is exact to the instruction (each
    /// reading's error, under one count, is under 0.16 instructions; the calibration's under
    /// 10^-7 of the span). At `shift=0` a count is 40 instructions and so is the resolution.
    pub fn measure_exact<R>(&self, f: impl FnOnce() -> R) -> (R, u64) {
        let (r, counts) = self.masked_clock(|clock| {
            let t0 = clock();
            let r = f();
            (r, clock() - t0)
        });
        (r, self.instructions(counts))
    }

    /// Runs `f` with interrupts masked (no wrap handler runs inside), handing it a clock of
    /// SysTick counts since an arbitrary origin; convert differences with
    /// [`Counter::instructions`]. Successive readings must be less than 2^23 counts apart: a wrap
    /// (`COUNTFLAG`) is then placed before the reading when the counter still reads high (it
    /// reloads to 2^24 - 1 and counts down) and after it when it reads low.
    pub fn masked_clock<R>(&self, f: impl FnOnce(&mut dyn FnMut() -> u64) -> R) -> R {
        cortex_m::interrupt::free(|_| {
            let _ = countflag_bit();
            let mut wraps = 0u64;
            // Branch-free, so a reading that sees a wrap takes the same instructions as one that
            // does not (a branch would put a few instructions into whichever span it falls in).
            let mut clock = move || {
                let v = SYST::get_current();
                let flag = u64::from(countflag_bit());
                let low = u64::from(v.wrapping_sub(RELOAD / 2) >> 31); // v < RELOAD / 2
                wraps += flag;
                // A wrap seen with the counter still low came after the reading.
                ((wraps - (flag & low)) << 24) + u64::from(RELOAD - v)
            };
            f(&mut clock)
        })
    }

    /// SysTick counts as instructions, by the exact calibration (see [`Counter::measure_exact`]).
    pub fn instructions(&self, counts: u64) -> u64 {
        let (instructions, cal_counts) = self.cal;
        (counts * instructions + cal_counts / 2) / cal_counts
    }

    /// The calibration of [`Counter::measure_exact`] as (instructions, counts): 2^22
    /// instructions of [`spin`] in spans of 2^20 (6.7 M counts at `shift=8`, under the 2^23 a
    /// span may take).
    fn calibrate_exact(&self) -> (u64, u64) {
        const ITERATIONS: u32 = 1 << 19;
        const SPANS: u64 = 4;
        let counts = self.masked_clock(|clock| {
            (0..SPANS)
                .map(|_| {
                    let t0 = clock();
                    spin(ITERATIONS);
                    clock() - t0
                })
                .sum::<u64>()
        });
        let (instructions, counts) = (SPANS * 2 * u64::from(ITERATIONS), counts.max(1));
        // QEMU's icount makes an instruction 2^shift ns and a SysTick count is 40 ns at 25 MHz:
        // the ratio is exactly 2^k / 40 counts per instruction. Snap to it when the measurement
        // is within 1 % (the measurement's own error, a few counts in 27 M, would otherwise move
        // a 10^6-instruction layer by a fraction of an instruction); keep the measurement when
        // it is not (another clock).
        for k in 0..16u32 {
            let snapped = 1u64 << k; // counts per 40 instructions
            let measured = counts * 40; // counts per 40 instructions, times `instructions`
            if measured.abs_diff(snapped * instructions) * 100 < snapped * instructions {
                return (40, snapped);
            }
        }
        (instructions, counts)
    }
}

/// 1 if SysTick reached zero since the last read of its control register (the read clears it).
#[allow(unsafe_code)]
fn countflag_bit() -> u32 {
    // SAFETY: a volatile read of SysTick's control and status register; the only side effect is
    // clearing COUNTFLAG, which nothing else in this crate reads.
    unsafe { ((*SYST::PTR).csr.read() >> 16) & 1 }
}

/// A countdown loop of exactly `2 * n` instructions (`subs`, `bne`), `n >= 1`: the calibration,
/// and a known span to check a counter's resolution with.
#[allow(unsafe_code)]
pub fn spin(n: u32) {
    // SAFETY: registers only (one input register, the flags); no memory or stack is touched.
    unsafe {
        core::arch::asm!("2:", "subs {0}, #1", "bne 2b", inout(reg) n.max(1) => _, options(nomem, nostack));
    }
}
