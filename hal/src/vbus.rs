//! An in-process virtual CAN bus with fault injection. no_std, no allocation, deterministic.
//!
//! Every [`Port`] sees every other port's frames and not its own, as on a real bus; frames are
//! delivered when the bus time ([`Bus::set_time`]) reaches their delivery time. Each port is an
//! [`embedded_can::blocking::Can`] + [`CanLink`] whose `receive` returns
//! [`VbusError::Empty`] (a [`LinkFault::NoFrame`]) when nothing is deliverable, so the
//! driver and the simulated robot node run over it unchanged.
//!
//! Faults, injected on demand and counted in [`BusStats`]:
//!
//! | fault | call |
//! |---|---|
//! | drop the next `n` frames, every `k`-th frame, every frame of one identifier, or frames at random (seeded) | [`Bus::drop_next`], [`Bus::drop_every`], [`Bus::drop_id`], [`Bus::drop_randomly`] |
//! | delay every frame, or one identifier's | [`Bus::set_delay`], [`Bus::delay_id`] |
//! | reorder: hold a frame back until the next frame of its identifier has gone | [`Bus::reorder_next`] |
//! | error frames | [`Bus::inject_error_frame`] |
//! | bus-off of one port (transmit and receive fail until recovered) | [`Bus::set_bus_off`] |

use crate::can::frame::CanFrame;
use crate::can::link::{CanLink, LinkFault};
use crate::units::{Duration, Instant};
use core::cell::RefCell;
use embedded_can::{Frame, Id};

/// Ports a bus holds at most.
pub const MAX_PORTS: usize = 4;
/// Frames waiting per port at most (more are dropped and counted as overflow).
pub const QUEUE: usize = 128;

/// Errors of a [`Port`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum VbusError {
    /// Nothing is deliverable now.
    Empty,
    /// An error frame was signalled.
    ErrorFrame(embedded_can::ErrorKind),
    /// The port is bus-off.
    BusOff,
    /// The bus has no free port.
    Full,
}

impl core::fmt::Display for VbusError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            VbusError::Empty => f.write_str("virtual bus: nothing deliverable"),
            VbusError::ErrorFrame(k) => write!(f, "virtual bus: error frame ({k})"),
            VbusError::BusOff => f.write_str("virtual bus: the port is bus-off"),
            VbusError::Full => f.write_str("virtual bus: no free port"),
        }
    }
}

impl core::error::Error for VbusError {}

impl embedded_can::Error for VbusError {
    fn kind(&self) -> embedded_can::ErrorKind {
        match self {
            VbusError::ErrorFrame(k) => *k,
            _ => embedded_can::ErrorKind::Other,
        }
    }
}

impl crate::error::Error for VbusError {
    fn kind(&self) -> crate::error::ErrorKind {
        use crate::error::ErrorKind;
        match self {
            VbusError::Empty => ErrorKind::Timeout,
            VbusError::ErrorFrame(_) => ErrorKind::Bus,
            VbusError::BusOff => ErrorKind::BusOff,
            VbusError::Full => ErrorKind::Other,
        }
    }
}

/// Counters of a [`Bus`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct BusStats {
    /// Frames transmitted (accepted from a port).
    pub sent: u64,
    /// Frame deliveries (one per receiving port).
    pub delivered: u64,
    /// Frames dropped by injection.
    pub dropped: u64,
    /// Frames delayed by injection.
    pub delayed: u64,
    /// Frames held back for reordering.
    pub reordered: u64,
    /// Error frames injected (per receiving port).
    pub error_frames: u64,
    /// Transmit attempts refused because the port was bus-off.
    pub bus_off_refusals: u64,
    /// Deliveries lost to a full queue.
    pub overflow: u64,
}

#[derive(Clone, Copy, Debug)]
enum Item {
    Frame(CanFrame),
    Error(embedded_can::ErrorKind),
}

#[derive(Clone, Copy, Debug)]
struct Pending {
    at: Instant,
    order: u64,
    item: Item,
}

#[derive(Clone, Copy, Debug, Default)]
struct Faults {
    drop_next: u32,
    drop_every: u32,
    drop_id: Option<u16>,
    drop_per_mille: u16,
    delay: Duration,
    delay_id: Option<(u16, Duration)>,
    reorder_next: u32,
}

#[derive(Debug)]
struct State {
    now: Instant,
    ports: usize,
    queues: [heapless::Vec<Pending, QUEUE>; MAX_PORTS],
    bus_off: [bool; MAX_PORTS],
    held: Option<(usize, CanFrame)>,
    faults: Faults,
    counter: u64,
    order: u64,
    rng: u64,
    stats: BusStats,
}

/// The bus. Share it by reference; each [`Bus::attach`] gives one port.
#[derive(Debug)]
pub struct Bus {
    state: RefCell<State>,
}

impl Default for Bus {
    fn default() -> Self {
        Self::new()
    }
}

fn std_id(f: &CanFrame) -> Option<u16> {
    match f.id() {
        Id::Standard(s) => Some(s.as_raw()),
        Id::Extended(_) => None,
    }
}

impl Bus {
    /// An empty bus at time zero, no faults.
    pub fn new() -> Self {
        Self {
            state: RefCell::new(State {
                now: Instant::ZERO,
                ports: 0,
                queues: Default::default(),
                bus_off: [false; MAX_PORTS],
                held: None,
                faults: Faults::default(),
                counter: 0,
                order: 0,
                rng: 0x9E37_79B9_7F4A_7C15,
                stats: BusStats::default(),
            }),
        }
    }

    /// A new port.
    ///
    /// # Errors
    /// [`VbusError::Full`] when [`MAX_PORTS`] are attached.
    pub fn attach(&self) -> Result<Port<'_>, VbusError> {
        let mut s = self.state.borrow_mut();
        if s.ports >= MAX_PORTS {
            return Err(VbusError::Full);
        }
        s.ports += 1;
        Ok(Port { bus: self, index: s.ports - 1 })
    }

    /// Sets the bus time (frames become deliverable when it reaches their delivery time).
    pub fn set_time(&self, now: Instant) {
        self.state.borrow_mut().now = now;
    }

    /// The bus time.
    pub fn now(&self) -> Instant {
        self.state.borrow().now
    }

    /// Counters.
    pub fn stats(&self) -> BusStats {
        self.state.borrow().stats
    }

    /// Removes every injected fault (bus-off states included) and releases a held frame.
    pub fn clear_faults(&self) {
        let mut s = self.state.borrow_mut();
        s.faults = Faults::default();
        s.bus_off = [false; MAX_PORTS];
        if let Some((from, f)) = s.held.take() {
            Self::deliver(&mut s, from, f);
        }
    }

    /// Drops the next `n` frames.
    pub fn drop_next(&self, n: u32) {
        self.state.borrow_mut().faults.drop_next = n;
    }
    /// Drops every `k`-th frame (0: off).
    pub fn drop_every(&self, k: u32) {
        self.state.borrow_mut().faults.drop_every = k;
    }
    /// Drops every frame with standard identifier `id` (`None`: off).
    pub fn drop_id(&self, id: Option<u16>) {
        self.state.borrow_mut().faults.drop_id = id;
    }
    /// Drops each frame with probability `per_mille`/1000, from a generator seeded with `seed`.
    pub fn drop_randomly(&self, per_mille: u16, seed: u64) {
        let mut s = self.state.borrow_mut();
        s.faults.drop_per_mille = per_mille.min(1000);
        s.rng = seed | 1;
    }
    /// Delays every frame by `d`.
    pub fn set_delay(&self, d: Duration) {
        self.state.borrow_mut().faults.delay = d;
    }
    /// Delays frames with identifier `id` by `d` (on top of [`Bus::set_delay`]).
    pub fn delay_id(&self, id: u16, d: Duration) {
        self.state.borrow_mut().faults.delay_id = Some((id, d));
    }
    /// Holds each of the next `n` frames back until the next frame with the same identifier has
    /// been delivered (a frame overtaken by its successor: what sequence counters catch).
    pub fn reorder_next(&self, n: u32) {
        self.state.borrow_mut().faults.reorder_next = n;
    }
    /// Signals an error frame of `kind` to every port.
    pub fn inject_error_frame(&self, kind: embedded_can::ErrorKind) {
        let mut s = self.state.borrow_mut();
        let at = s.now;
        for i in 0..s.ports {
            Self::enqueue(&mut s, i, at, Item::Error(kind));
            s.stats.error_frames += 1;
        }
    }
    /// Puts port `index` into (or out of) bus-off.
    pub fn set_bus_off(&self, index: usize, off: bool) {
        if let Some(b) = self.state.borrow_mut().bus_off.get_mut(index) {
            *b = off;
        }
    }

    fn enqueue(s: &mut State, to: usize, at: Instant, item: Item) {
        s.order += 1;
        let p = Pending { at, order: s.order, item };
        let State { queues, bus_off, stats, .. } = s;
        if bus_off.get(to).copied().unwrap_or(true) {
            return;
        }
        let pushed = queues.get_mut(to).is_some_and(|q| q.push(p).is_ok());
        if !pushed {
            stats.overflow += 1;
        }
    }

    fn deliver(s: &mut State, from: usize, frame: CanFrame) {
        let mut at = s.now + s.faults.delay;
        if let Some((id, d)) = s.faults.delay_id
            && std_id(&frame) == Some(id)
        {
            at += d;
        }
        if at > s.now {
            s.stats.delayed += 1;
        }
        for to in (0..s.ports).filter(|&i| i != from) {
            Self::enqueue(s, to, at, Item::Frame(frame));
        }
    }

    fn random_drop(s: &mut State) -> bool {
        if s.faults.drop_per_mille == 0 {
            return false;
        }
        // xorshift64*
        let mut x = s.rng;
        x ^= x >> 12;
        x ^= x << 25;
        x ^= x >> 27;
        s.rng = x;
        let r = (x.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 33) % 1000;
        r < u64::from(s.faults.drop_per_mille)
    }

    /// Sends `frame` as if port `from` had transmitted it (used by candump replay).
    ///
    /// # Errors
    /// [`VbusError::BusOff`] when that port is bus-off.
    pub fn inject_frame(&self, from: usize, frame: CanFrame) -> Result<(), VbusError> {
        let mut s = self.state.borrow_mut();
        if s.bus_off.get(from).copied().unwrap_or(false) {
            s.stats.bus_off_refusals += 1;
            return Err(VbusError::BusOff);
        }
        s.stats.sent += 1;
        s.counter += 1;
        let f = s.faults;
        let dropped = if f.drop_next > 0 {
            s.faults.drop_next -= 1;
            true
        } else {
            (f.drop_every > 0 && s.counter.is_multiple_of(u64::from(f.drop_every)))
                || (f.drop_id.is_some() && f.drop_id == std_id(&frame))
                || Self::random_drop(&mut s)
        };
        if dropped {
            s.stats.dropped += 1;
            return Ok(());
        }
        if s.faults.reorder_next > 0 && s.held.is_none() {
            s.faults.reorder_next -= 1;
            s.stats.reordered += 1;
            s.held = Some((from, frame));
            return Ok(());
        }
        Self::deliver(&mut s, from, frame);
        if let Some((hf, held)) = s.held.take_if(|(_, h)| h.id() == frame.id()) {
            Self::deliver(&mut s, hf, held);
        }
        Ok(())
    }

    fn take(&self, index: usize) -> Result<CanFrame, VbusError> {
        let mut s = self.state.borrow_mut();
        if s.bus_off.get(index).copied().unwrap_or(false) {
            return Err(VbusError::BusOff);
        }
        let now = s.now;
        let State { queues, stats, .. } = &mut *s;
        let q = queues.get_mut(index).ok_or(VbusError::Empty)?;
        let next = q
            .iter()
            .enumerate()
            .filter(|(_, p)| p.at <= now)
            .min_by_key(|(_, p)| (p.at, p.order))
            .map(|(i, _)| i)
            .ok_or(VbusError::Empty)?;
        let p = q.swap_remove(next);
        match p.item {
            Item::Frame(f) => {
                stats.delivered += 1;
                Ok(f)
            }
            Item::Error(k) => Err(VbusError::ErrorFrame(k)),
        }
    }

    /// Frames waiting for port `index` (deliverable or not).
    pub fn pending(&self, index: usize) -> usize {
        self.state.borrow().queues.get(index).map_or(0, |q| q.len())
    }
}

/// One node's connection to a [`Bus`].
#[derive(Debug)]
pub struct Port<'a> {
    bus: &'a Bus,
    index: usize,
}

impl Port<'_> {
    /// This port's index (for [`Bus::set_bus_off`], [`Bus::inject_frame`]).
    pub fn index(&self) -> usize {
        self.index
    }
    /// The bus.
    pub fn bus(&self) -> &Bus {
        self.bus
    }
}

impl embedded_can::blocking::Can for Port<'_> {
    type Frame = CanFrame;
    type Error = VbusError;

    fn transmit(&mut self, frame: &CanFrame) -> Result<(), VbusError> {
        self.bus.inject_frame(self.index, *frame)
    }

    fn receive(&mut self) -> Result<CanFrame, VbusError> {
        self.bus.take(self.index)
    }
}

impl CanLink for Port<'_> {
    fn classify(error: &VbusError) -> LinkFault {
        match error {
            VbusError::Empty => LinkFault::NoFrame,
            VbusError::ErrorFrame(k) => LinkFault::ErrorFrame(*k),
            VbusError::BusOff => LinkFault::BusOff,
            VbusError::Full => LinkFault::Io,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use embedded_can::StandardId;
    use embedded_can::blocking::Can;

    fn frame(id: u16, b: u8) -> CanFrame {
        CanFrame::new(StandardId::new(id).unwrap(), &[b]).unwrap()
    }

    #[test]
    fn every_other_port_gets_the_frame_and_the_sender_does_not() {
        let bus = Bus::new();
        let (mut a, mut b, mut c) =
            (bus.attach().unwrap(), bus.attach().unwrap(), bus.attach().unwrap());
        a.transmit(&frame(0x100, 1)).unwrap();
        assert_eq!(a.receive(), Err(VbusError::Empty));
        assert_eq!(b.receive().unwrap().data(), &[1]);
        assert_eq!(c.receive().unwrap().data(), &[1]);
        assert_eq!(bus.stats().delivered, 2);
    }

    #[test]
    fn delay_holds_frames_until_bus_time_reaches_them() {
        let bus = Bus::new();
        let (mut a, mut b) = (bus.attach().unwrap(), bus.attach().unwrap());
        bus.set_delay(Duration::from_millis(5));
        a.transmit(&frame(0x100, 1)).unwrap();
        bus.set_time(Instant::from_micros(4_999));
        assert_eq!(b.receive(), Err(VbusError::Empty));
        bus.set_time(Instant::from_micros(5_000));
        assert!(b.receive().is_ok());
    }

    #[test]
    fn reorder_lets_the_next_frame_of_the_identifier_overtake() {
        let bus = Bus::new();
        let (mut a, mut b) = (bus.attach().unwrap(), bus.attach().unwrap());
        bus.reorder_next(1);
        a.transmit(&frame(0x100, 1)).unwrap();
        a.transmit(&frame(0x200, 9)).unwrap();
        a.transmit(&frame(0x100, 2)).unwrap();
        assert_eq!(b.receive().unwrap().data(), &[9]);
        assert_eq!(b.receive().unwrap().data(), &[2]);
        assert_eq!(b.receive().unwrap().data(), &[1]);
        assert_eq!(bus.stats().reordered, 1);
    }

    #[test]
    fn bus_off_refuses_both_directions_until_cleared() {
        let bus = Bus::new();
        let (mut a, mut b) = (bus.attach().unwrap(), bus.attach().unwrap());
        bus.set_bus_off(a.index(), true);
        assert_eq!(a.transmit(&frame(0x100, 1)), Err(VbusError::BusOff));
        b.transmit(&frame(0x100, 2)).unwrap();
        assert_eq!(a.receive(), Err(VbusError::BusOff));
        bus.clear_faults();
        assert_eq!(a.receive(), Err(VbusError::Empty), "frames sent while bus-off are lost");
    }

    #[test]
    fn random_drops_are_deterministic_for_a_seed() {
        let count = |seed| {
            let bus = Bus::new();
            let (mut a, _b) = (bus.attach().unwrap(), bus.attach().unwrap());
            bus.drop_randomly(300, seed);
            for i in 0..1000u32 {
                a.transmit(&frame(0x100, i as u8)).unwrap();
            }
            bus.stats().dropped
        };
        assert_eq!(count(7), count(7));
        let n = count(7);
        assert!((230..370).contains(&n), "{n}");
    }
}
