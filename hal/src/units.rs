//! Unit-carrying scalars and the controller's time base.
//!
//! Physical values cross the HAL as newtypes ([`Metres`], [`Radians`], [`MetresPerSecond`],
//! [`RadiansPerSecond`]) so a joint angle cannot be passed where a base speed is expected. Time
//! is the core's: microseconds on the controller's monotonic clock ([`Instant`], [`Duration`],
//! from [`ramm_core::time`]); nothing in the no_std part of the crate reads a clock.

use core::ops::{Add, Mul, Neg, Sub};

macro_rules! scalar {
    ($(#[$doc:meta])* $name:ident) => {
        $(#[$doc])*
        #[derive(Clone, Copy, Debug, Default, PartialEq, PartialOrd)]
        pub struct $name(pub f32);

        impl $name {
            /// Zero.
            pub const ZERO: Self = Self(0.0);
            /// The bare number.
            pub const fn get(self) -> f32 {
                self.0
            }
            /// Whether the value is finite.
            pub fn is_finite(self) -> bool {
                self.0.is_finite()
            }
            /// `|self|`.
            pub fn abs(self) -> Self {
                Self(libm::fabsf(self.0))
            }
            /// Clamps into `[lo, hi]`; NaN becomes `lo.max(0).min(hi)` (branch-free, like the
            /// core's post-processing).
            pub fn clamp_to(self, lo: Self, hi: Self) -> Self {
                let x = if self.0.is_nan() { 0.0 } else { self.0 };
                Self(x.max(lo.0).min(hi.0))
            }
        }

        impl Add for $name {
            type Output = Self;
            fn add(self, rhs: Self) -> Self {
                Self(self.0 + rhs.0)
            }
        }

        impl Sub for $name {
            type Output = Self;
            fn sub(self, rhs: Self) -> Self {
                Self(self.0 - rhs.0)
            }
        }

        impl Neg for $name {
            type Output = Self;
            fn neg(self) -> Self {
                Self(-self.0)
            }
        }

        impl Mul<f32> for $name {
            type Output = Self;
            fn mul(self, rhs: f32) -> Self {
                Self(self.0 * rhs)
            }
        }
    };
}

scalar!(
    /// A length in metres.
    Metres
);
scalar!(
    /// An angle in radians.
    Radians
);
scalar!(
    /// A linear speed in metres per second.
    MetresPerSecond
);
scalar!(
    /// An angular speed in radians per second.
    RadiansPerSecond
);

impl Mul<Duration> for MetresPerSecond {
    type Output = Metres;
    fn mul(self, rhs: Duration) -> Metres {
        Metres(self.0 * rhs.as_secs_f32())
    }
}

impl Mul<Duration> for RadiansPerSecond {
    type Output = Radians;
    fn mul(self, rhs: Duration) -> Radians {
        Radians(self.0 * rhs.as_secs_f32())
    }
}

pub use ramm_core::time::{Duration, Instant};

/// One 30 Hz control period ([`ramm_core::time::PERIOD_30HZ`], 33 333 µs).
pub const PERIOD: Duration = ramm_core::time::PERIOD_30HZ;
