//! Run-time selection of the host's vector kernels.
//!
//! The builds target each architecture's baseline (SSE2 on x86-64), so that one binary runs on
//! any machine. On x86-64 the hot kernels also have AVX2 versions, and the int8 kernels
//! AVX-512 versions with the VNNI dot-product instruction, chosen at run time when the
//! processor and the operating system support them ([`level`]). Every AVX2 kernel performs the
//! same floating-point operations, in the same order, as its portable counterpart (separate
//! multiply and add, never fused), and the integer kernels are exact, so the choice never
//! changes a result: host and Cortex-M stay bit-identical. The choice depends on the machine
//! (and [`limit`]) only, never on data.

#[cfg(target_arch = "x86_64")]
use core::sync::atomic::{AtomicU8, Ordering};

/// The kernel families, in order of preference.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Level {
    /// The build's baseline: SSE2 on x86-64, the portable kernels elsewhere.
    Baseline = 1,
    /// AVX and AVX2 (256-bit registers).
    Avx2 = 2,
    /// AVX-512 F/BW/VL with VBMI and VNNI (the int8 kernels only; f32 stays on AVX2).
    Avx512Vnni = 3,
}

impl Level {
    #[cfg(target_arch = "x86_64")]
    fn from_u8(v: u8) -> Self {
        match v {
            3 => Self::Avx512Vnni,
            2 => Self::Avx2,
            _ => Self::Baseline,
        }
    }
    /// Every level, in order of preference (lowest first).
    pub const ALL: [Level; 3] = [Level::Baseline, Level::Avx2, Level::Avx512Vnni];

    /// The level of a [`Level::name`].
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|l| l.name() == name)
    }

    /// Short name, for benchmark reports.
    pub fn name(self) -> &'static str {
        match self {
            Self::Baseline => "baseline",
            Self::Avx2 => "avx2",
            Self::Avx512Vnni => "avx512-vnni",
        }
    }
}

#[cfg(target_arch = "x86_64")]
static DETECTED: AtomicU8 = AtomicU8::new(0);
#[cfg(target_arch = "x86_64")]
static CAP: AtomicU8 = AtomicU8::new(Level::Avx512Vnni as u8);

/// What the processor supports (detected once: CPUID and the OS's saved register state),
/// capped by [`limit`]. Always [`Level::Baseline`] off x86-64.
#[inline]
pub fn level() -> Level {
    #[cfg(target_arch = "x86_64")]
    {
        Level::from_u8(detected_u8().min(CAP.load(Ordering::Relaxed)))
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        Level::Baseline
    }
}

/// The detected level as stored (detected on first use).
#[cfg(target_arch = "x86_64")]
#[inline]
fn detected_u8() -> u8 {
    match DETECTED.load(Ordering::Relaxed) {
        0 => {
            let d = detect() as u8;
            DETECTED.store(d, Ordering::Relaxed);
            d
        }
        d => d,
    }
}

/// What this processor and operating system offer, whatever the cap of [`limit`].
pub fn detected() -> Level {
    #[cfg(target_arch = "x86_64")]
    {
        Level::from_u8(detected_u8())
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        Level::Baseline
    }
}

/// Why a requested kernel level cannot be the one a test run exercises.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ExpectedLevelError {
    /// The value names no [`Level`].
    Unknown,
    /// The level is above what this processor offers.
    Unavailable {
        /// The level asked for.
        want: Level,
        /// What this processor offers.
        have: Level,
    },
}

impl core::fmt::Display for ExpectedLevelError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::Unknown => f.write_str("not a kernel level (baseline, avx2, avx512-vnni)"),
            Self::Unavailable { want, have } => {
                write!(f, "asks for {} but this processor offers {}", want.name(), have.name())
            }
        }
    }
}

impl core::error::Error for ExpectedLevelError {}

/// The kernel level a test run must exercise, from the value of `RAMM_EXPECT_LEVEL`
/// (`baseline`, `avx2`, `avx512-vnni`; `None`: what this processor offers).
///
/// # Errors
/// A value that names no level, or a level this processor does not offer: its kernels cannot
/// run here, and a test must not pass by skipping them.
pub fn expected_level(value: Option<&str>) -> Result<Level, ExpectedLevelError> {
    let have = detected();
    let Some(v) = value else {
        return Ok(have);
    };
    let want = Level::from_name(v).ok_or(ExpectedLevelError::Unknown)?;
    if want > have {
        return Err(ExpectedLevelError::Unavailable { want, have });
    }
    Ok(want)
}

/// For the kernel tests: `true` when this machine cannot run the `need` kernels, after saying
/// so (`SKIPPED <test>: …` on stderr, shown with `--nocapture`). Panics when the environment's
/// `RAMM_EXPECT_LEVEL` is not a level this processor offers ([`expected_level`]): a machine
/// expected to run a kernel must run it, never pass by skipping it.
#[cfg(test)]
#[allow(clippy::panic)]
pub(crate) fn skip_test(need: Level, test: &str) -> bool {
    extern crate std;
    let have = detected();
    if have >= need {
        return false;
    }
    let value = std::env::var("RAMM_EXPECT_LEVEL").ok();
    if let Err(e) = expected_level(value.as_deref()) {
        panic!("{test}: RAMM_EXPECT_LEVEL={}: {e}", value.unwrap_or_default());
    }
    std::eprintln!(
        "SKIPPED {test}: needs the {} kernels, this processor offers {}",
        need.name(),
        have.name()
    );
    true
}

/// Caps the kernels chosen from now on at `max`, for every thread (benchmarks compare the
/// kernel families of one machine with it). Results do not change, only speed.
pub fn limit(max: Level) {
    #[cfg(target_arch = "x86_64")]
    CAP.store(max as u8, Ordering::Relaxed);
    #[cfg(not(target_arch = "x86_64"))]
    let _ = max;
}

/// Whether the AVX2 kernels run.
#[inline]
pub fn avx2() -> bool {
    level() >= Level::Avx2
}

/// Whether the AVX-512 VNNI int8 kernels run.
#[inline]
pub fn vnni() -> bool {
    level() >= Level::Avx512Vnni
}

/// CPUID leaf 1 (AVX, OSXSAVE), XCR0 (the OS saves the XMM and YMM state, and for AVX-512 the
/// opmask and ZMM state), leaf 7 (AVX2; AVX-512 F, BW, VL, VBMI, VNNI).
#[cfg(target_arch = "x86_64")]
fn detect() -> Level {
    use core::arch::x86_64::__cpuid_count;
    #[allow(unused_unsafe, unsafe_code)]
    // SAFETY: CPUID exists on every x86-64 processor; leaves 0, 1 and 7 are read only after
    // leaf 0 says they exist.
    let (max_leaf, l1, l7) = unsafe {
        let max_leaf = __cpuid_count(0, 0).eax;
        let l1 = __cpuid_count(1, 0);
        let l7 = if max_leaf >= 7 { Some(__cpuid_count(7, 0)) } else { None };
        (max_leaf, l1, l7)
    };
    let (osxsave, avx) = (l1.ecx & (1 << 27) != 0, l1.ecx & (1 << 28) != 0);
    let Some(l7) = l7.filter(|_| max_leaf >= 7 && osxsave && avx) else {
        return Level::Baseline;
    };
    #[allow(unsafe_code)]
    // SAFETY: OSXSAVE is set, so XGETBV is available and XCR0 readable.
    let xcr0 = unsafe { xcr0() };
    if xcr0 & 0b110 != 0b110 || l7.ebx & (1 << 5) == 0 {
        return Level::Baseline;
    }
    let bits = |r: u32, b: &[u32]| b.iter().all(|&i| r & (1 << i) != 0);
    // EBX: F 16, BW 30, VL 31; ECX: VBMI 1, VNNI 11; XCR0: opmask 5, ZMM_Hi256 6, Hi16_ZMM 7.
    if bits(l7.ebx, &[16, 30, 31]) && bits(l7.ecx, &[1, 11]) && xcr0 & 0xe0 == 0xe0 {
        Level::Avx512Vnni
    } else {
        Level::Avx2
    }
}

#[cfg(target_arch = "x86_64")]
#[allow(unsafe_code)]
#[target_feature(enable = "xsave")]
unsafe fn xcr0() -> u64 {
    // SAFETY: the caller checked OSXSAVE, so XGETBV is available.
    unsafe { core::arch::x86_64::_xgetbv(0) }
}
