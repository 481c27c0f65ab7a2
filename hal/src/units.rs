//! Unit-carrying scalars and the controller's time base.
//!
//! Physical values cross the HAL as newtypes ([`Metres`], [`Radians`], [`MetresPerSecond`],
//! [`RadiansPerSecond`]) so a joint angle cannot be passed where a base speed is expected. Time
//! is microseconds on the controller's monotonic clock ([`Instant`], [`Duration`]), the same
//! base as [`ramm_core::control::Micros`]; nothing in the no_std part of the crate reads a clock.

use core::ops::{Add, AddAssign, Mul, Neg, Sub};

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

/// A point on the controller's monotonic clock, in microseconds since an arbitrary origin.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct Instant(u64);

/// A span of time in microseconds.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct Duration(u64);

impl Instant {
    /// The clock's origin.
    pub const ZERO: Self = Self(0);

    /// `us` microseconds after the origin.
    pub const fn from_micros(us: u64) -> Self {
        Self(us)
    }
    /// Microseconds since the origin (the [`ramm_core::control::Micros`] of this instant).
    pub const fn as_micros(self) -> u64 {
        self.0
    }
    /// `self − earlier`, or zero when `earlier` is later.
    pub const fn saturating_since(self, earlier: Instant) -> Duration {
        Duration(self.0.saturating_sub(earlier.0))
    }
    /// `self − earlier`, or `None` when `earlier` is later.
    pub const fn checked_since(self, earlier: Instant) -> Option<Duration> {
        match self.0.checked_sub(earlier.0) {
            Some(d) => Some(Duration(d)),
            None => None,
        }
    }
    /// `self + d`, saturating at the end of time.
    pub const fn saturating_add(self, d: Duration) -> Instant {
        Instant(self.0.saturating_add(d.0))
    }
}

impl Duration {
    /// No time.
    pub const ZERO: Self = Self(0);
    /// `us` microseconds.
    pub const fn from_micros(us: u64) -> Self {
        Self(us)
    }
    /// `ms` milliseconds.
    pub const fn from_millis(ms: u64) -> Self {
        Self(ms * 1_000)
    }
    /// `s` seconds.
    pub const fn from_secs(s: u64) -> Self {
        Self(s * 1_000_000)
    }
    /// Microseconds.
    pub const fn as_micros(self) -> u64 {
        self.0
    }
    /// Seconds as `f32`.
    pub fn as_secs_f32(self) -> f32 {
        self.0 as f32 * 1e-6
    }
    /// `self · k`, saturating.
    pub const fn saturating_mul(self, k: u64) -> Duration {
        Duration(self.0.saturating_mul(k))
    }
}

impl Add<Duration> for Instant {
    type Output = Instant;
    fn add(self, rhs: Duration) -> Instant {
        self.saturating_add(rhs)
    }
}

impl AddAssign<Duration> for Instant {
    fn add_assign(&mut self, rhs: Duration) {
        *self = *self + rhs;
    }
}

impl Add for Duration {
    type Output = Duration;
    fn add(self, rhs: Duration) -> Duration {
        Duration(self.0.saturating_add(rhs.0))
    }
}

/// One 30 Hz control period ([`ramm_core::control::PERIOD_30HZ_US`], 33 333 µs).
pub const PERIOD: Duration = Duration::from_micros(ramm_core::control::PERIOD_30HZ_US);
