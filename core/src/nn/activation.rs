//! Element-wise activations over slices, in place (see [`crate::math`] for their error bounds).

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
    pub fn apply_slice(self, xs: &mut [f32]) {
        match self {
            Activation::Linear => {}
            Activation::Elu => xs.iter_mut().for_each(|x| *x = math::elu(*x)),
            Activation::Relu => xs.iter_mut().for_each(|x| *x = math::relu(*x)),
            Activation::Tanh => xs.iter_mut().for_each(|x| *x = math::tanh(*x)),
            Activation::Sigmoid => xs.iter_mut().for_each(|x| *x = math::sigmoid(*x)),
        }
    }
}
