//! CAN transport: a no_std frame type, the [`CanLink`] trait every bus implements, the
//! controller-side driver [`HsrCan`] and candump text records.
//!
//! The transport boundary is [`embedded_can::blocking::Can`]: SocketCAN (module `socketcan`,
//! feature `socketcan`), the in-process [virtual bus](crate::vbus) and an MCU CAN peripheral
//! behind interrupt-fed queues ([`queued`]) are interchangeable under [`HsrCan`] and the
//! simulated robot node ([`crate::node`]).

pub mod candump;
pub mod driver;
pub mod frame;
pub mod link;
pub mod queued;

pub use driver::{HsrCan, HsrCanError, HsrCanStats, Telemetry};
pub use frame::CanFrame;
pub use link::{CanLink, LinkFault};
pub use queued::{QueuedLink, Queues, RxSide, TxSide};
