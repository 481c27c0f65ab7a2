//! The Linux SocketCAN backend: socketcan 4.x [`CanSocket`] as a [`CanLink`].
//!
//! [`SocketCanLink`] transmits through `CanSocket`'s [`embedded_can::blocking::Can`]
//! implementation (the kernel's `ENOBUFS` on a full queue is reported, not retried) and
//! receives with a read timeout: `poll(2)` for up to the timeout, then one frame; a zero
//! timeout makes a non-blocking drain, which is what [`HsrCan::poll`](crate::device::Poll)
//! wants each tick. The socket receives error frames (all classes); an error frame is an
//! error of the link: bus-off maps to [`LinkFault::BusOff`], the others to
//! [`LinkFault::ErrorFrame`].

use crate::can::driver::HsrCan;
use crate::can::link::{CanLink, LinkFault};
use embedded_can::blocking::Can;
use socketcan::{
    CanError, CanFrame, CanInterface, CanSocket, Socket, SocketOptions, errors::ErrorCause,
};
use std::io::ErrorKind as IoKind;
use std::time::Duration;

/// Errors of [`SocketCanLink`].
pub type Error = socketcan::Error;

/// A SocketCAN socket with a read timeout.
#[derive(Debug)]
pub struct SocketCanLink {
    socket: CanSocket,
    timeout: Duration,
}

impl SocketCanLink {
    /// Opens `ifname` (e.g. `can0`, `vcan0`) with read timeout `timeout`, receiving error
    /// frames.
    ///
    /// # Errors
    /// The socket's: on a kernel without AF_CAN `EAFNOSUPPORT` (errno 97), for a missing
    /// interface `ENODEV` (errno 19).
    pub fn open(ifname: &str, timeout: Duration) -> std::io::Result<Self> {
        let socket = CanSocket::open(ifname)?;
        socket.set_error_filter_accept_all()?;
        Ok(Self { socket, timeout })
    }

    /// The socket.
    pub fn socket(&self) -> &CanSocket {
        &self.socket
    }

    /// Sets the read timeout.
    pub fn set_timeout(&mut self, timeout: Duration) {
        self.timeout = timeout;
    }
}

impl Can for SocketCanLink {
    type Frame = CanFrame;
    type Error = Error;

    fn transmit(&mut self, frame: &CanFrame) -> Result<(), Error> {
        Can::transmit(&mut self.socket, frame)
    }

    fn receive(&mut self) -> Result<CanFrame, Error> {
        match self.socket.read_frame_timeout(self.timeout) {
            Ok(CanFrame::Error(f)) => Err(Error::Can(f.into_error())),
            Ok(f) => Ok(f),
            Err(e) => Err(Error::Io(e)),
        }
    }
}

fn is_bus_off(e: &CanError) -> bool {
    e.causes().any(|c| matches!(c, ErrorCause::BusOff))
}

impl CanLink for SocketCanLink {
    fn classify(error: &Error) -> LinkFault {
        match error {
            Error::Io(e) if matches!(e.kind(), IoKind::TimedOut | IoKind::WouldBlock) => {
                LinkFault::NoFrame
            }
            Error::Io(e) if e.raw_os_error() == Some(libc::ENOBUFS) => LinkFault::TxFull,
            Error::Io(e) if e.raw_os_error() == Some(libc::ENETDOWN) => LinkFault::BusOff,
            Error::Can(c) if is_bus_off(c) => LinkFault::BusOff,
            Error::Can(c) => LinkFault::ErrorFrame(embedded_can::Error::kind(c)),
            _ => LinkFault::Io,
        }
    }
}

/// [`HsrCan`] over `ifname` with a non-blocking receive.
///
/// # Errors
/// See [`SocketCanLink::open`].
pub fn open(ifname: &str) -> std::io::Result<HsrCan<SocketCanLink>> {
    Ok(HsrCan::new(SocketCanLink::open(ifname, Duration::ZERO)?))
}

/// Creates and brings up a virtual CAN interface (needs root and the `vcan` module).
///
/// # Errors
/// The netlink errors.
pub fn create_vcan(name: &str) -> Result<CanInterface, socketcan::Error> {
    let iface = match CanInterface::open(name) {
        Ok(i) => i,
        Err(_) => CanInterface::create_vcan(name, None)?,
    };
    iface.bring_up()?;
    Ok(iface)
}

/// Whether an open error means "this kernel cannot do SocketCAN here" (no AF_CAN, no such
/// interface), as opposed to a real failure.
pub fn is_unavailable(e: &std::io::Error) -> bool {
    matches!(e.raw_os_error(), Some(libc::EAFNOSUPPORT) | Some(libc::ENODEV))
}
