//! The per-architecture kernels and the choice between them.
//!
//! ```text
//! kernels/
//!   mod.rs        Level, the detection, Kernels (the families a caller may run)
//!   portable.rs   the plain loops a Cortex-M runs; the reference of every vector kernel
//!   x86/sse.rs    the x86-64 baseline (always present): int16 dots, the f32 gemv block, clamp
//!   x86/avx2.rs   int8 dots, convolution and requantisation; the f32 gemv and conv blocks
//!   x86/avx512.rs int8 rows, convolution and tables with VNNI and VBMI
//! ```
//!
//! The builds target each architecture's baseline (SSE2 on x86-64), so that one binary runs on
//! any machine. On x86-64 the hot kernels also have AVX2 versions, and the int8 kernels
//! AVX-512 versions with the VNNI dot-product instruction, run when the processor and the
//! operating system support them. Every AVX2 kernel performs the same floating-point
//! operations, in the same order, as its portable counterpart (separate multiply and add,
//! never fused), and the integer kernels are exact, so the choice never changes a result: host
//! and Cortex-M stay bit-identical.
//!
//! The choice is a value, not a global: a [`Kernels`] is made once (by a
//! [`Policy`](crate::policy::Policy) when it is built, by a caller of the layers) and passed to
//! every layer call. It can only be made from what this processor offers ([`Kernels::detect`],
//! [`Kernels::at_most`]), which is what makes the vector kernels behind it sound to call. It
//! depends on the machine and the caller's cap only, never on data.

pub(crate) mod portable;
#[cfg(target_arch = "x86_64")]
pub(crate) mod x86;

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

/// The kernel families a caller may run: a [`Level`] this processor offers (never above
/// [`detected`]; the vector kernels rely on it).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Kernels(Level);

impl Kernels {
    /// The portable kernels (the SSE2 baseline on x86-64): every machine runs them.
    pub const PORTABLE: Self = Self(Level::Baseline);

    /// The widest families this processor and operating system offer.
    #[inline]
    pub fn detect() -> Self {
        Self(detected())
    }

    /// At most `max`: the lower of it and what this processor offers (benchmarks and tests
    /// compare the families of one machine with it). Results do not change, only speed.
    #[inline]
    pub fn at_most(max: Level) -> Self {
        Self(max.min(detected()))
    }

    /// The level these kernels run at.
    #[inline]
    pub const fn level(self) -> Level {
        self.0
    }

    /// Whether the AVX2 kernels run.
    #[inline]
    pub fn avx2(self) -> bool {
        self.0 >= Level::Avx2
    }

    /// Whether the AVX-512 VNNI int8 kernels run.
    #[inline]
    pub fn vnni(self) -> bool {
        self.0 >= Level::Avx512Vnni
    }
}

impl Default for Kernels {
    /// [`Kernels::detect`].
    fn default() -> Self {
        Self::detect()
    }
}

#[cfg(target_arch = "x86_64")]
static DETECTED: AtomicU8 = AtomicU8::new(0);

/// The detected level as stored (detected on first use; a cache of a fact of the machine, the
/// same for every thread).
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

/// What this processor and operating system offer (CPUID and the OS's saved register state,
/// read once). Always [`Level::Baseline`] off x86-64.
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
