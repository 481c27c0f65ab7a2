//! Element-wise activations over slices, in place (see [`crate::math`] for their error bounds).

use crate::kernels::Kernels;
use crate::math;

/// Activation functions used by the policies.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Activation {
    /// Identity.
    Linear,
    /// ELU (α = 1).
    Elu,
    /// ReLU.
    Relu,
    /// tanh.
    Tanh,
    /// Logistic sigmoid.
    Sigmoid,
}

impl Activation {
    /// Applies the activation to one value.
    #[inline]
    pub fn apply(self, x: f32) -> f32 {
        match self {
            Activation::Linear => x,
            Activation::Elu => math::elu(x),
            Activation::Relu => math::relu(x),
            Activation::Tanh => math::tanh(x),
            Activation::Sigmoid => math::sigmoid(x),
        }
    }

    /// Applies the activation to every element of `xs`.
    ///
    /// Where `kernels` allows AVX2 the same code is compiled for 256-bit registers: the same
    /// operations per element, so the same bits.
    pub fn apply_slice(self, kernels: Kernels, xs: &mut [f32]) {
        #[cfg(target_arch = "x86_64")]
        if kernels.avx2() {
            #[allow(unsafe_code)]
            // SAFETY: `kernels` allows AVX2 (which implies AVX) only where the processor and
            // OS support it.
            unsafe {
                self.apply_slice_avx(xs)
            };
            return;
        }
        #[cfg(not(target_arch = "x86_64"))]
        let _ = kernels;
        self.apply_slice_portable(xs);
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx")]
    fn apply_slice_avx(self, xs: &mut [f32]) {
        self.apply_slice_portable(xs);
    }

    /// [`Activation::apply_slice`] as written (the portable code every target compiles).
    #[inline(always)]
    pub fn apply_slice_portable(self, xs: &mut [f32]) {
        match self {
            Activation::Linear => {}
            Activation::Elu => xs.iter_mut().for_each(|x| *x = math::elu(*x)),
            Activation::Relu => xs.iter_mut().for_each(|x| *x = math::relu(*x)),
            Activation::Tanh => xs.iter_mut().for_each(|x| *x = math::tanh(*x)),
            Activation::Sigmoid => xs.iter_mut().for_each(|x| *x = math::sigmoid(*x)),
        }
    }
}

#[cfg(test)]
#[allow(clippy::indexing_slicing)]
mod tests {
    use super::*;

    /// The dispatched slice (AVX where the CPU has it) and the portable one give the same bits,
    /// NaN and infinities included.
    #[test]
    fn dispatched_and_portable_slices_are_bit_identical() {
        let mut seed = 0x0bad_5eedu32;
        let mut xs: [f32; 203] = core::array::from_fn(|_| {
            seed ^= seed << 13;
            seed ^= seed >> 17;
            seed ^= seed << 5;
            (seed as f32 / u32::MAX as f32 - 0.5) * 60.0
        });
        xs[0] = f32::NAN;
        xs[1] = f32::INFINITY;
        xs[2] = f32::NEG_INFINITY;
        xs[3] = -0.0;
        xs[4] = 1e-40;
        for act in [
            Activation::Linear,
            Activation::Elu,
            Activation::Relu,
            Activation::Tanh,
            Activation::Sigmoid,
        ] {
            let mut b = xs;
            act.apply_slice_portable(&mut b);
            for level in crate::kernels::Level::ALL {
                let mut a = xs;
                act.apply_slice(Kernels::at_most(level), &mut a);
                assert_eq!(a.map(f32::to_bits), b.map(f32::to_bits), "{act:?} {}", level.name());
            }
        }
    }
}
