//! [`Region`] (an f32 buffer) and [`Slot`] (any value): storage in a `NOLOAD` linker section of
//! their own (`#[link_section]`), which the start-up code neither copies nor zeroes — nor does
//! a reset, so the memory holds whatever the last run (or power-up) left there.
//!
//! Neither keeps a "taken" flag of its own: a flag in a `NOLOAD` section would survive a reset
//! (and be garbage at power-up). Their accessors are `unsafe`, and the firmware calls them once
//! per reset under one flag in `.bss` (`app::take_buffers`), which cortex-m-rt zeroes at every
//! start.

use core::cell::UnsafeCell;
use core::mem::MaybeUninit;

/// `N` f32 in whatever section the `static` is placed in.
pub struct Region<const N: usize> {
    cell: UnsafeCell<MaybeUninit<[f32; N]>>,
}

// SAFETY: the buffer is reachable only through the one `&'static mut` that `take` hands out,
// which its caller guarantees happens once per reset.
unsafe impl<const N: usize> Sync for Region<N> {}

impl<const N: usize> Region<N> {
    /// Uninitialised storage.
    pub const fn new() -> Self {
        Self { cell: UnsafeCell::new(MaybeUninit::uninit()) }
    }

    /// The buffer, zeroed in place (no copy through the stack).
    ///
    /// # Safety
    /// At most once per reset for this region: a second call would alias the first `&mut`.
    #[allow(clippy::mut_from_ref)] // the caller's once-per-reset contract makes it sound
    pub unsafe fn take(&'static self) -> &'static mut [f32; N] {
        let p = self.cell.get().cast::<f32>();
        // SAFETY: `p` points at `N` f32 of this region, not referenced elsewhere (the
        // contract); every element is written before the array is borrowed.
        unsafe {
            for i in 0..N {
                p.add(i).write(0.0);
            }
            (*self.cell.get()).assume_init_mut()
        }
    }
}

/// A `T` in whatever section the `static` is placed in.
pub struct Slot<T> {
    cell: UnsafeCell<MaybeUninit<T>>,
}

// SAFETY: as for `Region`; `T: Send` because the reference may be used from another context.
unsafe impl<T: Send> Sync for Slot<T> {}

impl<T> Slot<T> {
    /// Uninitialised storage.
    pub const fn new() -> Self {
        Self { cell: UnsafeCell::new(MaybeUninit::uninit()) }
    }

    /// Writes `value` and hands it out.
    ///
    /// # Safety
    /// At most once per reset for this slot, as [`Region::take`].
    #[allow(clippy::mut_from_ref)] // the caller's once-per-reset contract makes it sound
    pub unsafe fn init(&'static self, value: T) -> &'static mut T {
        // SAFETY: not referenced elsewhere (the contract); written before it is borrowed.
        unsafe { (*self.cell.get()).write(value) }
    }
}
