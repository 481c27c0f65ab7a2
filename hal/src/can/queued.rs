//! [`QueuedLink`]: the controller's CAN link when an interrupt services the CAN peripheral.
//!
//! On a microcontroller the control task must not read the peripheral itself: its receive FIFO
//! holds a few frames, and the policy step that runs between two polls takes milliseconds. The
//! peripheral's receive interrupt moves each frame into a lock-free single-producer
//! single-consumer queue ([`RxSide::frame`]); the control task pops them in
//! [`HsrCan`](super::HsrCan)'s `poll`, through this link. Transmits go the other way: the task
//! pushes them into a second queue, and whoever owns the peripheral's transmit FIFO (its
//! interrupt, or the task after `poll`) drains it ([`TxSide::take`]). No side waits, and neither
//! holds a lock while the other runs.
//!
//! What cannot be queued is counted, never lost silently:
//! - **receive overrun** (the interrupt found the queue full): the frame is dropped and counted;
//!   the next `receive` returns [`QueueError::RxOverrun`] once for each run of drops. A dropped
//!   frame may have been an episode stop or a robot fault, so the driver reports it as a
//!   latching error ([`ErrorKind::Other`](crate::error::ErrorKind::Other)): the safety layer stops
//!   the robot until an operator reset;
//! - **transmit full**: `transmit` returns [`QueueError::TxFull`] ([`LinkFault::TxFull`]);
//! - **peripheral faults** (bus-off, error frames) that the interrupt sees are queued in order with
//!   the frames ([`RxSide::fault`]) and come out of `receive` as their [`LinkFault`].

use super::frame::CanFrame;
use super::link::{CanLink, LinkFault};
use core::sync::atomic::{AtomicU32, Ordering};
use heapless::spsc::{Consumer, Producer, Queue};

/// What the receive interrupt hands to the control task.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RxEvent {
    /// A received frame.
    Frame(CanFrame),
    /// A fault the peripheral signalled (bus-off, an error frame).
    Fault(LinkFault),
}

/// Errors of a [`QueuedLink`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum QueueError {
    /// Nothing is queued.
    Empty,
    /// The transmit queue is full.
    TxFull,
    /// The receive interrupt dropped frames because the queue was full.
    RxOverrun,
    /// A fault the interrupt saw on the peripheral.
    Fault(LinkFault),
}

impl core::fmt::Display for QueueError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            QueueError::Empty => f.write_str("CAN queue: nothing received"),
            QueueError::TxFull => f.write_str("CAN queue: the transmit queue is full"),
            QueueError::RxOverrun => f.write_str("CAN queue: received frames were dropped"),
            QueueError::Fault(fault) => write!(f, "CAN queue: peripheral fault {fault:?}"),
        }
    }
}

impl core::error::Error for QueueError {}

impl embedded_can::Error for QueueError {
    fn kind(&self) -> embedded_can::ErrorKind {
        match self {
            QueueError::RxOverrun => embedded_can::ErrorKind::Overrun,
            QueueError::Fault(LinkFault::ErrorFrame(k)) => *k,
            _ => embedded_can::ErrorKind::Other,
        }
    }
}

/// Counters written by either side (atomics: the interrupt and the task run concurrently).
#[derive(Debug, Default)]
pub struct QueueStats {
    rx_frames: AtomicU32,
    rx_overruns: AtomicU32,
    tx_full: AtomicU32,
}

/// A snapshot of [`QueueStats`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct QueueCounts {
    /// Frames the interrupt queued.
    pub rx_frames: u32,
    /// Frames (and faults) the interrupt dropped because the receive queue was full.
    pub rx_overruns: u32,
    /// Transmits refused because the transmit queue was full.
    pub tx_full: u32,
}

impl QueueStats {
    /// A snapshot.
    pub fn counts(&self) -> QueueCounts {
        QueueCounts {
            rx_frames: self.rx_frames.load(Ordering::Relaxed),
            rx_overruns: self.rx_overruns.load(Ordering::Relaxed),
            tx_full: self.tx_full.load(Ordering::Relaxed),
        }
    }
}

/// The two queues and their counters, as one `static` (RTIC: an `#[init(local = [...])]`).
///
/// `R` and `T` are heapless queue sizes: they hold `R - 1` received events and `T - 1` frames
/// to transmit.
pub struct Queues<const R: usize, const T: usize> {
    rx: Queue<RxEvent, R>,
    tx: Queue<CanFrame, T>,
    stats: QueueStats,
}

impl<const R: usize, const T: usize> Default for Queues<R, T> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const R: usize, const T: usize> Queues<R, T> {
    /// Empty queues.
    pub const fn new() -> Self {
        Self {
            rx: Queue::new(),
            tx: Queue::new(),
            stats: QueueStats {
                rx_frames: AtomicU32::new(0),
                rx_overruns: AtomicU32::new(0),
                tx_full: AtomicU32::new(0),
            },
        }
    }

    /// The control task's link, the receive interrupt's side and the transmit side.
    pub fn split(&mut self) -> (QueuedLink<'_>, RxSide<'_>, TxSide<'_>) {
        let (rx_in, rx_out) = self.rx.split();
        let (tx_in, tx_out) = self.tx.split();
        let stats = &self.stats;
        (
            QueuedLink { rx: rx_out, tx: tx_in, stats, seen_overruns: 0 },
            RxSide { queue: rx_in, stats },
            TxSide { queue: tx_out },
        )
    }
}

/// The receive interrupt's end: queues what the peripheral received.
pub struct RxSide<'a> {
    queue: Producer<'a, RxEvent>,
    stats: &'a QueueStats,
}

impl RxSide<'_> {
    fn push(&mut self, event: RxEvent) -> bool {
        if self.queue.enqueue(event).is_ok() {
            true
        } else {
            self.stats.rx_overruns.fetch_add(1, Ordering::Relaxed);
            false
        }
    }

    /// Queues a received frame; `false` (and one more overrun counted) when the queue is full.
    pub fn frame(&mut self, frame: CanFrame) -> bool {
        let queued = self.push(RxEvent::Frame(frame));
        if queued {
            self.stats.rx_frames.fetch_add(1, Ordering::Relaxed);
        }
        queued
    }

    /// Queues a fault the peripheral signalled, in order with the frames.
    pub fn fault(&mut self, fault: LinkFault) -> bool {
        self.push(RxEvent::Fault(fault))
    }

    /// The counters.
    pub fn stats(&self) -> &QueueStats {
        self.stats
    }
}

/// The transmit end: the frames the controller sent, oldest first.
pub struct TxSide<'a> {
    queue: Consumer<'a, CanFrame>,
}

impl TxSide<'_> {
    /// The next frame to put on the bus.
    pub fn take(&mut self) -> Option<CanFrame> {
        self.queue.dequeue()
    }

    /// The next frame without taking it (to wait for a free transmit mailbox).
    pub fn peek(&self) -> Option<&CanFrame> {
        self.queue.peek()
    }
}

/// The control task's end: an [`embedded_can::blocking::Can`] + [`CanLink`] over the queues.
/// `receive` never waits: it returns [`QueueError::Empty`] (a [`LinkFault::NoFrame`]) when
/// nothing is queued.
pub struct QueuedLink<'a> {
    rx: Consumer<'a, RxEvent>,
    tx: Producer<'a, CanFrame>,
    stats: &'a QueueStats,
    seen_overruns: u32,
}

impl QueuedLink<'_> {
    /// The counters.
    pub fn stats(&self) -> &QueueStats {
        self.stats
    }
}

impl embedded_can::blocking::Can for QueuedLink<'_> {
    type Frame = CanFrame;
    type Error = QueueError;

    fn transmit(&mut self, frame: &CanFrame) -> Result<(), QueueError> {
        self.tx.enqueue(*frame).map_err(|_| {
            self.stats.tx_full.fetch_add(1, Ordering::Relaxed);
            QueueError::TxFull
        })
    }

    fn receive(&mut self) -> Result<CanFrame, QueueError> {
        let overruns = self.stats.rx_overruns.load(Ordering::Relaxed);
        if overruns != self.seen_overruns {
            self.seen_overruns = overruns;
            return Err(QueueError::RxOverrun);
        }
        match self.rx.dequeue() {
            Some(RxEvent::Frame(frame)) => Ok(frame),
            Some(RxEvent::Fault(fault)) => Err(QueueError::Fault(fault)),
            None => Err(QueueError::Empty),
        }
    }
}

impl CanLink for QueuedLink<'_> {
    fn classify(error: &QueueError) -> LinkFault {
        match error {
            QueueError::Empty => LinkFault::NoFrame,
            QueueError::TxFull => LinkFault::TxFull,
            QueueError::RxOverrun => LinkFault::RxOverrun,
            QueueError::Fault(fault) => *fault,
        }
    }
}

// The queue halves print as their counters (heapless's halves have no `Debug`).
impl<const R: usize, const T: usize> core::fmt::Debug for Queues<R, T> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Queues").field("stats", &self.stats.counts()).finish_non_exhaustive()
    }
}

impl core::fmt::Debug for RxSide<'_> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("RxSide").field("stats", &self.stats.counts()).finish_non_exhaustive()
    }
}

impl core::fmt::Debug for TxSide<'_> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("TxSide").field("queued", &self.queue.len()).finish()
    }
}

impl core::fmt::Debug for QueuedLink<'_> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("QueuedLink")
            .field("queued", &self.rx.len())
            .field("stats", &self.stats.counts())
            .finish_non_exhaustive()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use embedded_can::blocking::Can;
    use embedded_can::{Frame, StandardId};

    fn frame(id: u16, b: u8) -> CanFrame {
        CanFrame::new(StandardId::new(id).unwrap(), &[b]).unwrap()
    }

    #[test]
    fn frames_and_faults_come_out_in_order() {
        let mut q = Queues::<8, 4>::new();
        let (mut link, mut rx, _tx) = q.split();
        assert_eq!(link.receive(), Err(QueueError::Empty));
        assert!(rx.frame(frame(0x10, 1)));
        assert!(rx.fault(LinkFault::BusOff));
        assert!(rx.frame(frame(0x11, 2)));
        assert_eq!(link.receive(), Ok(frame(0x10, 1)));
        assert_eq!(link.receive(), Err(QueueError::Fault(LinkFault::BusOff)));
        assert_eq!(link.receive(), Ok(frame(0x11, 2)));
        assert_eq!(link.receive(), Err(QueueError::Empty));
        assert_eq!(QueuedLink::classify(&QueueError::Empty), LinkFault::NoFrame);
        assert_eq!(link.stats().counts().rx_frames, 2);
    }

    #[test]
    fn an_overrun_is_counted_and_reported_once_per_run_of_drops() {
        let mut q = Queues::<4, 4>::new();
        let (mut link, mut rx, _tx) = q.split();
        // Capacity 3: the fourth and fifth are dropped.
        let queued: [bool; 5] = core::array::from_fn(|i| rx.frame(frame(0x10, i as u8)));
        assert_eq!(queued, [true, true, true, false, false]);
        assert_eq!(rx.stats().counts().rx_overruns, 2);
        // Reported before the queued frames, once.
        assert_eq!(link.receive(), Err(QueueError::RxOverrun));
        assert_eq!(QueuedLink::classify(&QueueError::RxOverrun), LinkFault::RxOverrun);
        for i in 0..3 {
            assert_eq!(link.receive(), Ok(frame(0x10, i)));
        }
        assert_eq!(link.receive(), Err(QueueError::Empty));
        // A new drop is reported again.
        for i in 0..4 {
            rx.frame(frame(0x20, i));
        }
        assert_eq!(link.receive(), Err(QueueError::RxOverrun));
        assert_eq!(link.receive(), Ok(frame(0x20, 0)));
    }

    #[test]
    fn transmits_queue_until_full() {
        let mut q = Queues::<4, 3>::new();
        let (mut link, _rx, mut tx) = q.split();
        assert_eq!(link.transmit(&frame(0x30, 0)), Ok(()));
        assert_eq!(link.transmit(&frame(0x30, 1)), Ok(()));
        assert_eq!(link.transmit(&frame(0x30, 2)), Err(QueueError::TxFull));
        assert_eq!(QueuedLink::classify(&QueueError::TxFull), LinkFault::TxFull);
        assert_eq!(link.stats().counts().tx_full, 1);
        assert_eq!(tx.peek(), Some(&frame(0x30, 0)));
        assert_eq!(tx.take(), Some(frame(0x30, 0)));
        assert_eq!(tx.take(), Some(frame(0x30, 1)));
        assert_eq!(tx.take(), None);
    }
}
