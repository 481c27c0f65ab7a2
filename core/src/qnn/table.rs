//! The quantised activation: a 256-entry int8 → int8 table.

use crate::kernels::Kernels;

/// An int8 → int8 activation table (ELU from one quantisation to the next), indexed by
/// `q + 128`.
#[derive(Clone, Copy, Debug)]
pub struct Table<'w>(pub &'w [i8; 256]);

impl Table<'_> {
    /// `x ← table[x + 128]` for every element (64 at a time with AVX-512 VBMI where `kernels`
    /// allows it).
    #[inline]
    pub fn apply(&self, kernels: Kernels, xs: &mut [i8]) {
        #[cfg(target_arch = "x86_64")]
        if kernels.vnni() {
            #[allow(unsafe_code)]
            // SAFETY: `kernels` allows AVX-512 (VBMI included) only where the processor has it.
            unsafe {
                crate::kernels::x86::avx512::table_apply(self.0, xs)
            };
            return;
        }
        #[cfg(not(target_arch = "x86_64"))]
        let _ = kernels;
        for x in xs {
            *x = self.0.get(usize::from((*x as u8) ^ 0x80)).copied().unwrap_or(0);
        }
    }
}
