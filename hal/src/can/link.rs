//! [`CanLink`]: an [`embedded_can::blocking::Can`] whose receive errors the HAL can classify.
//!
//! `embedded_can`'s error kinds describe bus errors (bit, stuff, CRC, …) but not the two
//! conditions a control loop must tell apart from them: *nothing arrived before the read
//! timeout* and *the controller is bus-off*. Each transport says which of its errors are which.

use embedded_can::blocking::Can;

/// What a transmit or receive error means.
#[non_exhaustive]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LinkFault {
    /// No frame arrived before the read timeout (not a fault: the bus was quiet).
    NoFrame,
    /// An error frame (a bus error of this kind was signalled).
    ErrorFrame(embedded_can::ErrorKind),
    /// The controller is bus-off.
    BusOff,
    /// The transmit queue is full.
    TxFull,
    /// Received frames were dropped before the controller read them (its receive queue was
    /// full): any of them may have been a stop.
    RxOverrun,
    /// Any other I/O error.
    Io,
}

/// A CAN transport the HAL can drive.
///
/// `receive` must return within the link's read timeout; a quiet bus is an error that
/// [`CanLink::classify`] maps to [`LinkFault::NoFrame`].
pub trait CanLink: Can {
    /// What `error` means.
    fn classify(error: &Self::Error) -> LinkFault;
}
