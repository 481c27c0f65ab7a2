//! Run-time selection of the host's vector kernels.
//!
//! The builds target each architecture's baseline (SSE2 on x86-64), so that one binary runs on
//! any machine. On x86-64 the hot kernels also have AVX2 versions, chosen at run time when the
//! processor and the operating system support AVX2. Every AVX2 kernel performs the same
//! floating-point operations, in the same order, as its portable counterpart (separate multiply
//! and add, never fused), or exact integer arithmetic, so the choice never changes a result:
//! host and Cortex-M stay bit-identical. The choice depends on the machine only, never on data.

#[cfg(target_arch = "x86_64")]
use core::sync::atomic::{AtomicU8, Ordering};

/// Whether the AVX2 kernels run: detected once (CPUID and the OS's saved register state) and
/// cached. Always `false` off x86-64.
#[inline]
pub fn avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        // 0: not yet detected, 1: no, 2: yes.
        static STATE: AtomicU8 = AtomicU8::new(0);
        match STATE.load(Ordering::Relaxed) {
            1 => false,
            2 => true,
            _ => {
                let yes = detect_avx2();
                STATE.store(if yes { 2 } else { 1 }, Ordering::Relaxed);
                yes
            }
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// CPUID leaf 1 (AVX, OSXSAVE), XCR0 (the OS saves the XMM and YMM state), leaf 7 (AVX2).
#[cfg(target_arch = "x86_64")]
fn detect_avx2() -> bool {
    use core::arch::x86_64::__cpuid_count;
    #[allow(unused_unsafe, unsafe_code)]
    // SAFETY: CPUID exists on every x86-64 processor; leaves 0, 1 and 7 are read only after
    // leaf 0 says they exist.
    let (max_leaf, l1, l7) = unsafe {
        let max_leaf = __cpuid_count(0, 0).eax;
        let l1 = __cpuid_count(1, 0);
        let l7 = if max_leaf >= 7 { __cpuid_count(7, 0).ebx } else { 0 };
        (max_leaf, l1, l7)
    };
    let (osxsave, avx) = (l1.ecx & (1 << 27) != 0, l1.ecx & (1 << 28) != 0);
    if max_leaf < 7 || !osxsave || !avx {
        return false;
    }
    #[allow(unsafe_code)]
    // SAFETY: OSXSAVE is set, so XGETBV is available and XCR0 readable.
    let xcr0 = unsafe { xcr0() };
    xcr0 & 0b110 == 0b110 && l7 & (1 << 5) != 0
}

#[cfg(target_arch = "x86_64")]
#[allow(unsafe_code)]
#[target_feature(enable = "xsave")]
unsafe fn xcr0() -> u64 {
    // SAFETY: the caller checked OSXSAVE, so XGETBV is available.
    unsafe { core::arch::x86_64::_xgetbv(0) }
}
