//! Stack high-water mark.
//!
//! cortex-m-rt's `paint-stack` feature fills the stack region `[_stack_end, _stack_start)` (from
//! the end of `.bss`/`.uninit` to the top of RAM) with [`cortex_m_rt::STACK_PAINT_VALUE`] before
//! `main`. The lowest word that no longer holds the pattern bounds the deepest stack use so far.
//! (A frame could write the pattern value itself; the mark is then low by that frame, which is
//! accepted for a measurement.)

// Linker symbols of cortex-m-rt's link.x; only their addresses are used.
#[allow(unsafe_code)]
unsafe extern "C" {
    static _stack_start: u32;
    static _stack_end: u32;
}

/// The stack region `(lowest, highest)` addresses, as linked.
pub fn region() -> (usize, usize) {
    ((&raw const _stack_end).addr(), (&raw const _stack_start).addr())
}

/// Bytes of stack used so far (the high-water mark), rounded to words.
#[allow(unsafe_code)]
pub fn high_water() -> usize {
    let (end, start) = region();
    let mut p = end;
    while p < start {
        // SAFETY: `p` is a word-aligned address inside the stack region, which is RAM owned by
        // cortex-m-rt's stack; a volatile read of it has no side effect. Words below the
        // current stack pointer hold only the paint or dead frames.
        let w = unsafe { core::ptr::read_volatile(p as *const u32) };
        if w != cortex_m_rt::STACK_PAINT_VALUE {
            break;
        }
        p += 4;
    }
    start - p
}
