//! The fault cases of `vbus_faults.rs`, without `std`: the controller (`Cycle` + `HsrCan`) and
//! the simulated HSR node over the virtual bus, under each injected fault. The host runs each as
//! a test (`hal/tests/vbus_faults.rs`); the firmware runs all of them on the Cortex-M under QEMU
//! (`firmware/src/bin/hal-faults.rs`, `scripts/firmware.sh`). A failed assertion panics, which
//! fails the test on the host and exits the firmware non-zero.
//!
//! Stated bounds (30 Hz ticks, P = 33.3 ms):
//! - a fault the controller observes (bus-off, robot fault, e-stop) → safe stop commanded in
//!   **the same tick**;
//! - lost robot states → safe stop within **4 ticks** (state timeout 100 ms);
//! - lost commands → the robot stops by itself **4 ticks after the last command it received**
//!   (command timeout 100 ms) and is at rest after its braking time (0.3 m/s / 1.6 m/s² ≈ 6
//!   ticks).

use super::common::{FORWARD, Q0, Rig, braking_ticks};
use ramm_hal::error::ErrorKind;
use ramm_hal::protocol::{self, FaultCode, NodeMode};
use ramm_hal::safety::StopReason;
use ramm_hal::units::{Duration, PERIOD};
use ramm_hal::vbus::Bus;

/// Every case, by name, in the order the firmware runs them.
pub const ALL: [(&str, fn()); 15] = [
    ("commands_go_out_and_states_come_back", commands_go_out_and_states_come_back),
    (
        "dropped_commands_make_the_robot_stop_by_itself",
        dropped_commands_make_the_robot_stop_by_itself,
    ),
    (
        "lost_states_give_a_safe_stop_within_four_ticks",
        lost_states_give_a_safe_stop_within_four_ticks,
    ),
    (
        "random_drops_are_counted_by_the_sequence_counters",
        random_drops_are_counted_by_the_sequence_counters,
    ),
    (
        "delays_are_tolerated_until_the_state_is_too_old",
        delays_are_tolerated_until_the_state_is_too_old,
    ),
    ("reordered_frames_are_rejected_as_stale", reordered_frames_are_rejected_as_stale),
    (
        "error_frames_are_counted_and_do_not_stop_by_themselves",
        error_frames_are_counted_and_do_not_stop_by_themselves,
    ),
    (
        "bus_off_stops_in_the_same_tick_and_the_robot_stops_by_itself",
        bus_off_stops_in_the_same_tick_and_the_robot_stops_by_itself,
    ),
    ("robot_estop_latches_on_both_sides", robot_estop_latches_on_both_sides),
    ("controller_estop_request_stops_the_robot", controller_estop_request_stops_the_robot),
    (
        "the_prepared_estop_frame_stops_the_robot_without_the_driver",
        the_prepared_estop_frame_stops_the_robot_without_the_driver,
    ),
    (
        "a_drive_fault_stops_within_one_tick_of_its_frame",
        a_drive_fault_stops_within_one_tick_of_its_frame,
    ),
    ("malformed_and_replayed_frames_are_rejected", malformed_and_replayed_frames_are_rejected),
    (
        "a_flood_of_100_junk_frames_a_tick_is_drained_and_the_states_stay_fresh",
        a_flood_of_100_junk_frames_a_tick_is_drained_and_the_states_stay_fresh,
    ),
    (
        "a_flood_that_never_drains_ages_the_states_until_the_robot_stops",
        a_flood_that_never_drains_ages_the_states_until_the_robot_stops,
    ),
];

pub fn commands_go_out_and_states_come_back() {
    let bus = Bus::new();
    let mut rig = Rig::new(&bus);
    let steps = rig.record::<60>();
    // The node publishes its first sample at once, but it arrives before the controller has
    // seen its receive queue empty, so its age has no bound and it is not used: the first tick
    // stops for want of a state; every later tick passes the command.
    assert_eq!(steps[0].verdict.stop, Some(StopReason::NoState));
    assert!(steps[1..].iter().all(|s| s.verdict.stop.is_none()), "{:?}", steps[1].verdict);
    assert_eq!(rig.node.mode(), NodeMode::Active);
    assert!((rig.node.twist().vx.get() - 0.3).abs() < 1e-3);
    let odom = steps.last().unwrap().sensed.odom.unwrap().value;
    assert!(odom.x.get() > 0.3, "odometry moved: {odom:?}");
    // The arm is where it was commanded, as measured over CAN.
    let q = steps.last().unwrap().sensed.joints.unwrap().value.position.to_array();
    for (a, b) in q.iter().zip(Q0) {
        assert!((a - b).abs() < 1e-3, "{q:?}");
    }
    // Counters: one sample per tick, 10 Hz heartbeats.
    let s = *rig.ctrl.stats();
    assert_eq!(s.joint_samples, 60);
    assert_eq!(s.odom_samples, 60);
    assert_eq!((s.unbounded_samples, s.backlogged_polls), (2, 0), "the first tick's two samples");
    // Every later sample is stamped with the poll before the one that read it.
    let j = steps.last().unwrap().sensed.joints.unwrap();
    assert_eq!(j.stamp + PERIOD + PERIOD, rig.now, "read at rig.now - P, stamped one P before");
    assert_eq!(rig.node.stats().samples, 60);
    assert_eq!(s.heartbeats, 20);
    // Four command frames a tick but in the first, whose stop has no state to hold the arm at
    // (twist and gripper only).
    assert_eq!(s.tx_frames, 59 * 4 + 2 + 20);
    assert_eq!(s.rx_rejected + rig.ctrl.receiver_stats().lost + s.incomplete_samples, 0);
    assert_eq!(rig.node.stats().rejected, 0);
    assert_eq!(bus.stats().dropped, 0);
}

pub fn dropped_commands_make_the_robot_stop_by_itself() {
    let bus = Bus::new();
    let mut rig = Rig::new(&bus);
    rig.cruise();
    bus.drop_id(Some(protocol::TWIST_CMD.id));
    // The command sent in the last tick before the drop still arrives in the first tick; the
    // robot times out 4 ticks (> 100 ms) after it.
    let stopped = rig.until(10, |r, _| r.node.mode() == NodeMode::TimedOut).unwrap();
    assert_eq!(stopped, 1 + 4);
    let rest = rig.until(20, |r, _| r.node.twist().vx.get() == 0.0).unwrap();
    assert!(rest <= braking_ticks(0.3), "at rest {rest} ticks later");
    assert_eq!(rig.node.stats().timeouts, 1);
    // The controller learns why: one CommandTimeout fault (not latching).
    rig.run(2);
    assert_eq!(rig.ctrl.last_fault().map(|f| f.value), Some(FaultCode::CommandTimeout));
    assert_eq!(rig.cycle.safety().latched(), None);
    // Commands flow again: the robot resumes.
    bus.drop_id(None);
    rig.run(20);
    assert_eq!(rig.node.mode(), NodeMode::Active);
    assert!(rig.node.twist().vx.get() > 0.29);
    assert!(bus.stats().dropped >= 4);
}

pub fn lost_states_give_a_safe_stop_within_four_ticks() {
    let bus = Bus::new();
    let mut rig = Rig::new(&bus);
    rig.cruise();
    bus.drop_id(Some(protocol::JOINT_POS_B.id));
    let n = rig.until(10, |_, s| s.verdict.stop == Some(StopReason::StaleState)).unwrap();
    assert!(n <= 4, "{n}");
    let steps = rig.record::<3>();
    assert!(steps.iter().all(|s| s.verdict.base_stopped()));
    // Zero twists still reach the robot, which brakes.
    let rest = rig.until(20, |r, _| r.node.twist().vx.get() == 0.0).unwrap();
    assert!(rest <= braking_ticks(0.3));
    assert_eq!(rig.node.mode(), NodeMode::Active, "the robot was stopped, not timed out");
    let s = rig.ctrl.stats();
    assert!(s.incomplete_samples >= 5, "{s:?}");
    assert_eq!(rig.ctrl.receiver_stats().lost, 0, "the other parts arrive in sequence");
    // States come back: the loop resumes without a reset.
    bus.drop_id(None);
    let n = rig.until(5, |_, s| s.verdict.stop.is_none()).unwrap();
    assert!(n <= 2);
}

pub fn random_drops_are_counted_by_the_sequence_counters() {
    let bus = Bus::new();
    let mut rig = Rig::new(&bus);
    rig.run(2);
    bus.drop_randomly(50, 42);
    rig.run(300);
    bus.drop_randomly(0, 0);
    rig.run(6); // every identifier (10 Hz ones too) sends again, so trailing losses show
    let dropped = bus.stats().dropped;
    let lost = rig.ctrl.receiver_stats().lost + rig.node.receiver_stats().lost;
    assert!(dropped > 100, "{dropped}");
    assert_eq!(lost, dropped, "every dropped frame is seen as a gap");
    // 5 % loss costs samples but never lets a wrong one through.
    let s = rig.ctrl.stats();
    assert!(s.incomplete_samples > 0 && s.joint_samples < 304);
    assert_eq!(rig.ctrl.receiver_stats().stale, 0);
}

pub fn delays_are_tolerated_until_the_state_is_too_old() {
    let bus = Bus::new();
    let mut rig = Rig::new(&bus);
    rig.cruise();
    bus.set_delay(Duration::from_millis(20));
    let steps = rig.record::<30>();
    assert!(steps.iter().all(|s| s.verdict.stop.is_none()), "20 ms latency is fine");
    assert!(bus.stats().delayed > 0);
    assert_eq!(rig.node.mode(), NodeMode::Active);
    // The latency jumps to 150 ms: no sample arrives for 150 ms. The one in flight at the change
    // still lands in the next tick, stamped with the poll before it (the last time the queue
    // was seen empty, a lower bound of its arrival); 3 ticks after it that stamp is more than
    // the 100 ms state timeout old.
    bus.set_delay(Duration::from_millis(150));
    let n = rig.until(10, |_, s| s.verdict.stop == Some(StopReason::StaleState));
    assert_eq!(n, Some(1 + 3));
}

pub fn reordered_frames_are_rejected_as_stale() {
    let bus = Bus::new();
    let mut rig = Rig::new(&bus);
    rig.cruise();
    for _ in 0..20 {
        bus.reorder_next(1);
        rig.tick();
    }
    bus.reorder_next(0);
    rig.run(3);
    let stale = rig.ctrl.receiver_stats().stale + rig.node.receiver_stats().stale;
    let reordered = bus.stats().reordered;
    assert!(reordered >= 10, "{reordered}");
    assert_eq!(
        stale, reordered,
        "each frame overtaken by its successor of the same identifier is stale"
    );
    assert_eq!(rig.node.mode(), NodeMode::Active);
}

pub fn error_frames_are_counted_and_do_not_stop_by_themselves() {
    let bus = Bus::new();
    let mut rig = Rig::new(&bus);
    rig.cruise();
    for _ in 0..5 {
        bus.inject_error_frame(embedded_can::ErrorKind::Crc);
        let s = rig.tick();
        assert!(s.verdict.stop.is_none());
    }
    assert_eq!(rig.ctrl.stats().error_frames, 5);
    assert_eq!(rig.node.stats().rx_errors, 5);
    assert_eq!(rig.cycle.stats().last_error, Some(ErrorKind::Bus));
    assert_eq!(rig.cycle.safety().latched(), None);
}

pub fn bus_off_stops_in_the_same_tick_and_the_robot_stops_by_itself() {
    let bus = Bus::new();
    let mut rig = Rig::new(&bus);
    rig.cruise();
    bus.set_bus_off(rig.ctrl.link().index(), true);
    let s = rig.tick();
    assert_eq!(s.verdict.stop, Some(StopReason::Fault(ErrorKind::BusOff)), "the same tick");
    assert!(s.verdict.base_stopped());
    assert_eq!(rig.ctrl.stats().bus_off_events, 1);
    // Nothing reaches the robot: its own command timeout stops it.
    let n = rig.until(10, |r, _| r.node.mode() == NodeMode::TimedOut).unwrap();
    assert!(n <= 4, "{n}");
    let rest = rig.until(20, |r, _| r.node.at_rest()).unwrap();
    assert!(rest <= braking_ticks(0.3));
    // Recovery of the bus does not restart motion: the fault is latched until a reset.
    bus.clear_faults();
    let steps = rig.record::<10>();
    assert!(steps.iter().all(|s| s.verdict.base_stopped()));
    assert_eq!(rig.node.twist().vx.get(), 0.0);
    assert!(!rig.cycle.safety_mut().reset(false));
    rig.run(30);
    assert!(rig.node.twist().vx.get() > 0.29, "resumed after the operator reset");
}

pub fn robot_estop_latches_on_both_sides() {
    let bus = Bus::new();
    let mut rig = Rig::new(&bus);
    rig.cruise();
    rig.node.set_button(true);
    let n = rig.until(5, |_, s| s.verdict.stop == Some(StopReason::EStop)).unwrap();
    assert_eq!(n, 1, "the robot announces at once; the controller stops in that tick");
    assert_eq!(rig.node.mode(), NodeMode::EStop);
    let rest = rig.until(20, |r, _| r.node.at_rest()).unwrap();
    assert!(rest <= braking_ticks(0.3));
    // Releasing the button is not enough on either side.
    rig.node.set_button(false);
    rig.run(5);
    assert_eq!(rig.node.mode(), NodeMode::EStop);
    assert!(rig.cycle.safety().latched().is_some());
    // The operator resets the robot, then the controller.
    rig.ctrl.reset_robot(rig.now).unwrap();
    rig.run(2);
    assert_ne!(rig.ctrl.status().map(|s| s.value.mode), Some(NodeMode::EStop));
    assert!(!rig.cycle.safety_mut().reset(false));
    rig.run(30);
    assert_eq!(rig.node.mode(), NodeMode::Active);
    assert!(rig.node.twist().vx.get() > 0.29);
}

pub fn controller_estop_request_stops_the_robot() {
    use ramm_hal::device::EStop;
    let bus = Bus::new();
    let mut rig = Rig::new(&bus);
    rig.cruise();
    rig.ctrl.engage(rig.now).unwrap();
    rig.tick();
    assert_eq!(rig.node.mode(), NodeMode::EStop);
    assert_eq!(rig.node.estop_sources(), protocol::estop_source::CONTROLLER);
    let s = rig.tick();
    assert_eq!(s.verdict.stop, Some(StopReason::EStop), "reported back and latched");
}

/// A fault handler sends the frame `HsrCan::estop_frame` prepared after the last tick, on the
/// controller's own port, while the driver itself never runs again: the robot latches its e-stop
/// in its next step, long before its command timeout would have stopped it, and the driver's
/// own next e-stop uses the same counter (the frame was only prepared, not counted as sent).
pub fn the_prepared_estop_frame_stops_the_robot_without_the_driver() {
    use ramm_hal::device::EStop;
    let bus = Bus::new();
    let mut rig = Rig::new(&bus);
    rig.cruise();
    let frame = rig.ctrl.estop_frame().unwrap();
    let decoded = protocol::codec::decode(&frame).unwrap();
    assert_eq!(
        decoded.message,
        protocol::Message::EStopCmd { action: protocol::EStopAction::Engage }
    );
    // The controller faults: no more ticks; the handler's frame goes out on its port.
    bus.inject_frame(rig.ctrl.link().index(), frame).unwrap();
    rig.now += PERIOD;
    bus.set_time(rig.now);
    rig.node.step(rig.now);
    assert_eq!(rig.node.mode(), NodeMode::EStop, "latched at the robot's next step");
    assert_eq!(rig.node.estop_sources(), protocol::estop_source::CONTROLLER);
    let mut ticks = 1;
    while !rig.node.at_rest() && ticks < 20 {
        rig.now += PERIOD;
        bus.set_time(rig.now);
        rig.node.step(rig.now);
        ticks += 1;
    }
    assert!(ticks <= braking_ticks(0.3), "at rest after braking: {ticks} ticks");
    // Without the frame the robot would still be moving at its command timeout (4 ticks).
    let fresh = Bus::new();
    let mut idle = Rig::new(&fresh);
    idle.cruise();
    for _ in 0..3 {
        idle.now += PERIOD;
        fresh.set_time(idle.now);
        idle.node.step(idle.now);
    }
    assert_eq!(idle.node.mode(), NodeMode::Active, "the negative control still moves");
    // Preparing the frame did not advance the counter.
    let again = rig.ctrl.estop_frame().unwrap();
    assert_eq!(protocol::codec::decode(&again).unwrap().seq, decoded.seq);
    rig.ctrl.engage(rig.now).unwrap();
    assert_ne!(protocol::codec::decode(&rig.ctrl.estop_frame().unwrap()).unwrap().seq, decoded.seq);
}

pub fn a_drive_fault_stops_within_one_tick_of_its_frame() {
    let bus = Bus::new();
    let mut rig = Rig::new(&bus);
    rig.cruise();
    rig.node.inject_drive_fault();
    let s = rig.tick();
    assert_eq!(s.verdict.stop, Some(StopReason::Fault(ErrorKind::Fault)));
    assert_eq!(rig.node.mode(), NodeMode::Fault);
    assert_eq!(rig.ctrl.last_fault().map(|f| f.value), Some(FaultCode::DriveFault));
    let rest = rig.until(20, |r, _| r.node.at_rest()).unwrap();
    assert!(rest <= braking_ticks(0.3));
}

pub fn malformed_and_replayed_frames_are_rejected() {
    use embedded_can::blocking::Can;
    use embedded_can::{Frame, StandardId};
    use ramm_hal::can::CanFrame;
    let bus = Bus::new();
    let mut rig = Rig::new(&bus);
    let mut rogue = bus.attach().unwrap();
    rig.cruise();
    let rejected = rig.node.stats().rejected;
    // A twist command with a wrong DLC, one too fast, and an unknown identifier.
    let id = |i| StandardId::new(i).unwrap();
    rogue.transmit(&CanFrame::new(id(0x100), &[0, 0, 0]).unwrap()).unwrap();
    rogue.transmit(&CanFrame::new(id(0x100), &[200, 0xE8, 0x03, 0, 0, 0, 0]).unwrap()).unwrap();
    rogue.transmit(&CanFrame::new(id(0x7FF), &[1, 2, 3]).unwrap()).unwrap();
    rig.run(2);
    assert_eq!(rig.node.stats().rejected, rejected + 2);
    assert_eq!(rig.node.receiver_stats().unknown, 1);
    assert_eq!(rig.ctrl.last_fault().map(|f| f.value), Some(FaultCode::MalformedCommand));
    assert_eq!(rig.node.mode(), NodeMode::Active, "rejected frames do not stop the robot");
    assert!((rig.node.twist().vx.get() - 0.3).abs() < 1e-3);
    // A replayed (old) state frame reaches the controller: stale.
    let old = protocol::encode::<CanFrame>(&protocol::Packet {
        seq: rig.ctrl.stats().joint_samples as u8 - 5,
        message: protocol::Message::JointPosA {
            lift: ramm_hal::units::Metres(0.5),
            flex: ramm_hal::units::Radians(-1.0),
            roll: ramm_hal::units::Radians(0.0),
        },
    })
    .unwrap();
    let stale = rig.ctrl.receiver_stats().stale;
    rogue.transmit(&old).unwrap();
    let s = rig.tick();
    assert_eq!(rig.ctrl.receiver_stats().stale, stale + 1);
    assert!((s.sensed.joints.unwrap().value.position.lift.get() - 0.3).abs() < 1e-3);
    let _ = FORWARD;
}

/// A junk frame: an identifier the protocol does not know.
fn junk_frame() -> ramm_hal::can::CanFrame {
    use embedded_can::{Frame, StandardId};
    ramm_hal::can::CanFrame::new(StandardId::new(0x555).unwrap(), &[0xAA; 8]).unwrap()
}

/// `n` junk frames sent by a third node.
fn junk(port: &mut ramm_hal::vbus::Port<'_>, n: usize) {
    use embedded_can::blocking::Can;
    for _ in 0..n {
        port.transmit(&junk_frame()).unwrap();
    }
}

pub fn a_flood_of_100_junk_frames_a_tick_is_drained_and_the_states_stay_fresh() {
    let bus = Bus::new();
    let mut rig = Rig::new(&bus);
    let mut babbler = bus.attach().unwrap();
    rig.cruise();
    let before = *rig.ctrl.stats();
    for _ in 0..60 {
        junk(&mut babbler, 100);
        let s = rig.tick();
        assert_eq!(s.verdict.stop, None, "{:?}", s.verdict);
        // The sample read is the one the node sent this tick, stamped with the last drain.
        assert_eq!(s.sensed.joints.unwrap().stamp + PERIOD + PERIOD, rig.now);
    }
    let s = *rig.ctrl.stats();
    assert_eq!(s.rx_rejected - before.rx_rejected, 60 * 100, "every junk frame read and counted");
    assert_eq!(s.joint_samples - before.joint_samples, 60);
    assert_eq!(s.backlogged_polls, 0);
    assert_eq!(rig.ctrl.receiver_stats().lost, 0, "no state frame lost behind the junk");
}

/// A link that never runs dry: `junk` unknown frames before each frame of the bus, forever
/// (a babbling node at the bus's full rate in front of a deep receive queue). The robot's frames
/// still get through, but the queue is never seen empty.
struct Babbling<'b> {
    port: ramm_hal::vbus::Port<'b>,
    junk: u32,
    count: u32,
}

impl embedded_can::blocking::Can for Babbling<'_> {
    type Frame = ramm_hal::can::CanFrame;
    type Error = ramm_hal::vbus::VbusError;
    fn transmit(&mut self, frame: &Self::Frame) -> Result<(), Self::Error> {
        self.port.transmit(frame)
    }
    fn receive(&mut self) -> Result<Self::Frame, Self::Error> {
        self.count = (self.count + 1) % (self.junk + 1);
        if self.junk > 0 && self.count != 0 {
            return Ok(junk_frame());
        }
        match self.port.receive() {
            Err(ramm_hal::vbus::VbusError::Empty) if self.junk > 0 => Ok(junk_frame()),
            r => r,
        }
    }
}

impl ramm_hal::can::CanLink for Babbling<'_> {
    fn classify(e: &Self::Error) -> ramm_hal::can::LinkFault {
        ramm_hal::vbus::Port::classify(e)
    }
}

pub fn a_flood_that_never_drains_ages_the_states_until_the_robot_stops() {
    use ramm_hal::can::HsrCan;
    use ramm_hal::can::driver::MAX_RX_PER_POLL;
    use ramm_hal::cycle::Cycle;
    use ramm_hal::node::HsrNode;
    use ramm_hal::safety::SafetyConfig;
    use ramm_hal::units::Instant;
    let bus = Bus::new();
    let port = bus.attach().unwrap();
    let mut ctrl = HsrCan::new(Babbling { port, junk: 0, count: 0 });
    let mut node = HsrNode::new(bus.attach().unwrap(), Q0);
    let mut cycle = Cycle::new(SafetyConfig::HSR);
    let mut now = Instant::ZERO;
    let mut tick = |ctrl: &mut HsrCan<Babbling<'_>>, now: &mut Instant| {
        bus.set_time(*now);
        node.step(*now);
        let sensed = cycle.sense(*now, ctrl);
        let verdict = cycle.actuate(*now, ctrl, Some(&FORWARD), sensed.joints.as_ref());
        *now += PERIOD;
        (sensed, verdict)
    };
    for _ in 0..30 {
        tick(&mut ctrl, &mut now);
    }
    let (_, v) = tick(&mut ctrl, &mut now);
    assert_eq!(v.stop, None);
    // The flood, from the tick at `flood_from` on: every poll stops at MAX_RX_PER_POLL with
    // frames still queued, so the last drain stays the poll before it.
    let flood_from = now;
    ctrl.link_mut().junk = 50;
    let mut stopped = None;
    for k in 1..=10 {
        let (sensed, v) = tick(&mut ctrl, &mut now);
        // Samples still complete (one real frame in 51 reads, 20 per poll), but none is
        // stamped later than the last poll that drained the queue.
        let stamp = sensed.joints.unwrap().stamp;
        assert!(stamp < flood_from, "tick {k}: stamped {stamp:?}, after the last drain");
        if v.stop == Some(StopReason::StaleState) && stopped.is_none() {
            stopped = Some(k);
        }
        if stopped.is_some() {
            assert_eq!(v.stop, Some(StopReason::StaleState), "tick {k}: resumed during the flood");
        }
    }
    // The last drain was the poll before the flood: the samples read in flood tick k are
    // k periods old by their stamp, past the 100 ms state timeout from k = 4 (3 periods are
    // exactly 100 ms).
    assert_eq!(stopped, Some(4));
    let s = *ctrl.stats();
    assert_eq!(s.backlogged_polls, 10);
    assert!(s.joint_samples > 30 + 10 - 1, "the robot's samples kept arriving: {s:?}");
    assert!(s.rx_frames >= 30 + 10 * MAX_RX_PER_POLL as u64);
    // The flood ends: the next poll drains the queue and the state is fresh again.
    ctrl.link_mut().junk = 0;
    tick(&mut ctrl, &mut now);
    let (_, v) = tick(&mut ctrl, &mut now);
    assert_eq!(v.stop, None, "fresh again after the flood");
}
