//! The controller over [`QueuedLink`] — the link an MCU's CAN receive interrupt feeds — against
//! the simulated HSR node on the virtual bus. A bridge plays the peripheral: it puts the
//! controller's queued transmits on the bus and queues what the bus delivers, as the receive
//! interrupt does. It must behave exactly as the controller on the bus directly, and what
//! cannot be queued must stop the robot.

mod common;

use common::{FORWARD, Q0, Rig};
use embedded_can::blocking::Can;
use ramm_hal::can::{CanLink, HsrCan, LinkFault, QueuedLink, Queues, RxSide, TxSide};
use ramm_hal::cycle::Cycle;
use ramm_hal::error::ErrorKind;
use ramm_hal::node::HsrNode;
use ramm_hal::protocol::NodeMode;
use ramm_hal::safety::{SafetyConfig, StopReason, Verdict};
use ramm_hal::units::{Instant, PERIOD};
use ramm_hal::vbus::{Bus, Port};

/// The controller behind queues, the node on the bus, and the bridge between them.
struct QueuedRig<'b, 'q> {
    bus: &'b Bus,
    port: Port<'b>,
    rx: RxSide<'q>,
    tx: TxSide<'q>,
    ctrl: HsrCan<QueuedLink<'q>>,
    node: HsrNode<Port<'b>>,
    cycle: Cycle,
    now: Instant,
}

impl<'b, 'q> QueuedRig<'b, 'q> {
    fn new(bus: &'b Bus, queues: &'q mut Queues<64, 16>) -> Self {
        let (link, rx, tx) = queues.split();
        Self {
            bus,
            port: bus.attach().unwrap(),
            rx,
            tx,
            ctrl: HsrCan::new(link),
            node: HsrNode::new(bus.attach().unwrap(), Q0),
            cycle: Cycle::new(SafetyConfig::HSR),
            now: Instant::ZERO,
        }
    }

    /// The peripheral's work between two control ticks: transmit what was queued, then, once
    /// the node has run, queue everything received (the receive interrupt).
    fn tick(&mut self) -> Verdict {
        while let Some(f) = self.tx.take() {
            self.port.transmit(&f).unwrap();
        }
        self.bus.set_time(self.now);
        self.node.step(self.now);
        loop {
            match self.port.receive() {
                Ok(f) => {
                    self.rx.frame(f);
                }
                Err(e) => match Port::classify(&e) {
                    LinkFault::NoFrame => break,
                    fault => {
                        self.rx.fault(fault);
                        break;
                    }
                },
            }
        }
        let sensed = self.cycle.sense(self.now, &mut self.ctrl);
        let verdict =
            self.cycle.actuate(self.now, &mut self.ctrl, Some(&FORWARD), sensed.joints.as_ref());
        self.now += PERIOD;
        verdict
    }
}

#[test]
fn the_queued_controller_does_what_the_controller_on_the_bus_does() {
    let (bus_a, bus_b) = (Bus::new(), Bus::new());
    let mut direct = Rig::new(&bus_a);
    let mut queues = Queues::new();
    let mut queued = QueuedRig::new(&bus_b, &mut queues);
    for k in 0..90 {
        let a = direct.tick().verdict;
        let b = queued.tick();
        assert_eq!(a, b, "tick {k}");
    }
    assert_eq!(direct.node.odometry(), queued.node.odometry());
    assert_eq!(direct.ctrl.stats(), queued.ctrl.stats());
    assert_eq!(queued.node.mode(), NodeMode::Active);
    assert!((queued.node.twist().vx.get() - 0.3).abs() < 1e-3);
    let q = queued.ctrl.link().stats().counts();
    assert_eq!((q.rx_overruns, q.tx_full), (0, 0));
    // Every frame the node sent went through the receive queue (the controller's last four
    // transmits are still queued).
    let pending = std::iter::from_fn(|| queued.tx.take()).count() as u64;
    let node_sent = bus_b.stats().sent - (queued.ctrl.stats().tx_frames - pending);
    assert_eq!(u64::from(q.rx_frames), node_sent);
}

#[test]
fn a_receive_overrun_latches_a_stop_at_once() {
    let bus = Bus::new();
    let mut queues = Queues::new();
    let mut rig = QueuedRig::new(&bus, &mut queues);
    for _ in 0..30 {
        rig.tick();
    }
    assert!(rig.cycle.safety().latched().is_none());
    // The control task stalls: the interrupt fills the queue (63 events) and drops the rest.
    let frame = embedded_can::Frame::new(embedded_can::StandardId::ZERO, &[0]).unwrap();
    for _ in 0..70 {
        rig.rx.frame(frame);
    }
    assert_eq!(rig.rx.stats().counts().rx_overruns, 7);
    let received = rig.ctrl.stats().rx_frames;
    let v = rig.tick();
    // The poll read on past the overrun: the 63 queued frames and this tick's (not stuck).
    assert!(rig.ctrl.stats().rx_frames >= received + 63, "{:?}", rig.ctrl.stats());
    assert_eq!(v.stop, Some(StopReason::Fault(ErrorKind::Other)), "{v:?}");
    assert!(v.base_stopped());
    assert_eq!(rig.ctrl.stats().rx_errors, 1, "one overrun reported");
    // Latched until an operator reset, even though frames flow again.
    for _ in 0..10 {
        assert!(rig.tick().base_stopped());
    }
    assert!(!rig.cycle.safety_mut().reset(false), "nothing latched after the reset");
    let after: Vec<_> = (0..10).map(|_| rig.tick()).collect();
    assert!(after.iter().any(|v| v.stop.is_none()), "the loop resumes after the reset: {after:?}");
}

#[test]
fn an_overrun_still_latches_when_a_milder_fault_follows_in_the_same_poll() {
    let bus = Bus::new();
    let mut queues = Queues::new();
    let mut rig = QueuedRig::new(&bus, &mut queues);
    for _ in 0..30 {
        rig.tick();
    }
    // 62 frames and an error frame fill the queue; the next frame is dropped (an overrun). The
    // poll reports the overrun first and the error frame (a non-latching bus error) after it.
    let frame = embedded_can::Frame::new(embedded_can::StandardId::ZERO, &[0]).unwrap();
    for _ in 0..62 {
        assert!(rig.rx.frame(frame));
    }
    assert!(rig.rx.fault(LinkFault::ErrorFrame(embedded_can::ErrorKind::Crc)));
    assert!(!rig.rx.frame(frame));
    let v = rig.tick();
    assert_eq!(v.stop, Some(StopReason::Fault(ErrorKind::Other)), "{v:?}");
    assert_eq!(rig.ctrl.stats().error_frames, 1, "the error frame was read in the same poll");
}

#[test]
fn a_bus_off_the_interrupt_saw_latches_a_stop_at_once() {
    let bus = Bus::new();
    let mut queues = Queues::new();
    let mut rig = QueuedRig::new(&bus, &mut queues);
    for _ in 0..30 {
        rig.tick();
    }
    rig.rx.fault(LinkFault::BusOff);
    let v = rig.tick();
    assert_eq!(v.stop, Some(StopReason::Fault(ErrorKind::BusOff)), "{v:?}");
    assert_eq!(rig.ctrl.stats().bus_off_events, 1);
}
