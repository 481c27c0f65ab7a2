//! Errors: every device trait has an [`ErrorType`], whose error reports an [`ErrorKind`].
//!
//! The pattern is embedded-hal's: a backend keeps its own rich error type and maps it to a
//! small, stable, `#[non_exhaustive]` kind that generic code (the safety layer, the runner) acts
//! on. The simulator cannot fail and uses [`core::convert::Infallible`].

use core::convert::Infallible;
use core::fmt;

/// What went wrong, as generic code needs to know it.
#[non_exhaustive]
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum ErrorKind {
    /// Nothing arrived in time (a read timeout, a missing reply).
    Timeout,
    /// The CAN controller is bus-off: it transmits and receives nothing until recovered.
    BusOff,
    /// A bus error short of bus-off (an error frame, a full transmit queue, an I/O error).
    Bus,
    /// A value outside the robot's limits or outside the protocol's range.
    LimitViolation,
    /// An emergency stop is engaged.
    EStop,
    /// A frame broke the ramm CAN protocol (wrong length, unknown identifier, stale sequence
    /// counter, version mismatch).
    Protocol,
    /// Data too old to act on.
    Stale,
    /// The robot reported a fault.
    Fault,
    /// The operation is not supported by this backend.
    Unsupported,
    /// Anything else.
    Other,
}

impl ErrorKind {
    /// Whether the safety layer latches a safe stop on this kind until an operator reset
    /// (e-stop, bus-off, robot faults, unknown errors); the others are counted and recover
    /// by themselves once fresh data flows.
    pub const fn latches(self) -> bool {
        matches!(self, ErrorKind::EStop | ErrorKind::BusOff | ErrorKind::Fault | ErrorKind::Other)
    }
}

impl fmt::Display for ErrorKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let s = match self {
            ErrorKind::Timeout => "timeout",
            ErrorKind::BusOff => "CAN bus-off",
            ErrorKind::Bus => "CAN bus error",
            ErrorKind::LimitViolation => "limit violation",
            ErrorKind::EStop => "emergency stop engaged",
            ErrorKind::Protocol => "CAN protocol violation",
            ErrorKind::Stale => "stale data",
            ErrorKind::Fault => "robot fault",
            ErrorKind::Unsupported => "unsupported",
            ErrorKind::Other => "other error",
        };
        f.write_str(s)
    }
}

impl core::error::Error for ErrorKind {}

/// A HAL error: anything that can say which [`ErrorKind`] it is.
pub trait Error: fmt::Debug {
    /// The kind of this error.
    fn kind(&self) -> ErrorKind;
}

impl Error for ErrorKind {
    fn kind(&self) -> ErrorKind {
        *self
    }
}

impl Error for Infallible {
    fn kind(&self) -> ErrorKind {
        match *self {}
    }
}

/// The error type of a device.
pub trait ErrorType {
    /// The device's error.
    type Error: Error;
}

impl<T: ErrorType + ?Sized> ErrorType for &mut T {
    type Error = T::Error;
}
