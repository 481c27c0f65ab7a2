//! [`Region`] (an f32 buffer) and [`Slot`] (any value) in a linker section of their own
//! (`#[link_section]`), each handed out once as `&'static mut`.
//!
//! The sections of `memory.x`'s other RAM regions are `NOLOAD`: the start-up code neither copies
//! nor zeroes them, so [`Region::take`] zeroes the buffer before the reference exists.

use core::cell::UnsafeCell;
use core::mem::MaybeUninit;
use core::sync::atomic::{AtomicBool, Ordering};

/// `N` f32 in whatever section the `static` is placed in.
pub struct Region<const N: usize> {
    cell: UnsafeCell<MaybeUninit<[f32; N]>>,
    taken: AtomicBool,
}

// SAFETY: the buffer is reachable only through the one `&'static mut` that `take` hands out (the
// flag is swapped atomically, so a second `take` gets `None`).
unsafe impl<const N: usize> Sync for Region<N> {}

impl<const N: usize> Region<N> {
    /// An untaken region.
    pub const fn new() -> Self {
        Self { cell: UnsafeCell::new(MaybeUninit::uninit()), taken: AtomicBool::new(false) }
    }

    /// The buffer, zeroed; `None` after the first call.
    // A `&mut` from `&self` is what the flag makes sound: only the first call gets one.
    #[allow(clippy::mut_from_ref)]
    pub fn take(&'static self) -> Option<&'static mut [f32; N]> {
        if self.taken.swap(true, Ordering::AcqRel) {
            return None;
        }
        let p = self.cell.get().cast::<f32>();
        // SAFETY: `p` points at `N` f32 owned by this region and not yet referenced (the flag
        // was false); every element is written before the array is borrowed.
        unsafe {
            for i in 0..N {
                p.add(i).write(0.0);
            }
            Some((*self.cell.get()).assume_init_mut())
        }
    }
}

/// A `T` in whatever section the `static` is placed in, written once by [`Slot::init`].
pub struct Slot<T> {
    cell: UnsafeCell<MaybeUninit<T>>,
    taken: AtomicBool,
}

// SAFETY: as for `Region`: the value is reachable only through the one `&'static mut` that
// `init` hands out; `T: Send` because that reference may be used from another context.
unsafe impl<T: Send> Sync for Slot<T> {}

impl<T> Slot<T> {
    /// An empty slot.
    pub const fn new() -> Self {
        Self { cell: UnsafeCell::new(MaybeUninit::uninit()), taken: AtomicBool::new(false) }
    }

    /// Writes `value` and hands it out; `None` (and `value` dropped) after the first call.
    #[allow(clippy::mut_from_ref)] // sound for the same reason as `Region::take`
    pub fn init(&'static self, value: T) -> Option<&'static mut T> {
        if self.taken.swap(true, Ordering::AcqRel) {
            return None;
        }
        // SAFETY: not yet referenced (the flag was false); written before it is borrowed.
        unsafe { Some((*self.cell.get()).write(value)) }
    }
}
