//! candump record and replay: a recorded controller–robot session (golden file), the robot's
//! side of it replayed into a fresh controller, and a hand-written log of bad traffic.
//!
//! Overwrite switch for the golden log: `RAMM_BLESS=1 cargo test -p ramm-hal --test candump_replay`.

mod common;

use common::{FORWARD, Q0};
use ramm_hal::can::HsrCan;
use ramm_hal::can::candump::{Content, Recorder, Replay, parse_line};
use ramm_hal::cycle::Cycle;
use ramm_hal::device::{JointSensor, Poll};
use ramm_hal::node::HsrNode;
use ramm_hal::protocol::{self, Sender};
use ramm_hal::safety::SafetyConfig;
use ramm_hal::types::{JointState, Stamped};
use ramm_hal::units::{Instant, PERIOD};
use ramm_hal::vbus::Bus;

/// The new joint sample of a poll, if it brought one: a sample is stamped with the last poll
/// that drained the receive queue, so a new one has a new stamp.
fn new_sample(
    got: Option<Stamped<JointState>>,
    samples: &[Stamped<JointState>],
) -> Option<Stamped<JointState>> {
    got.filter(|j| samples.last().is_none_or(|l| l.stamp != j.stamp))
}

/// Runs `ticks` of the standard session, recording on the controller's port; returns the log
/// and the joint samples the controller got (none in the first tick: its sample arrived
/// before the queue was first seen empty, so its age has no bound and it is not used).
fn session(ticks: usize) -> (String, Vec<Stamped<JointState>>) {
    let bus = Bus::new();
    let port = bus.attach().unwrap();
    let mut ctrl = HsrCan::new(Recorder::new(port, String::new(), "can0", || bus.now()));
    let mut node = HsrNode::new(bus.attach().unwrap(), Q0);
    let mut cycle = Cycle::new(SafetyConfig::HSR);
    let mut now = Instant::from_micros(1_700_000_000_000_000);
    let mut samples = Vec::new();
    for _ in 0..ticks {
        bus.set_time(now);
        node.step(now);
        let sensed = cycle.sense(now, &mut ctrl);
        if let Some(j) = new_sample(sensed.joints, &samples) {
            assert_eq!(j.stamp + PERIOD, now, "stamped with the previous poll, which drained");
            samples.push(j);
        }
        cycle.actuate(now, &mut ctrl, Some(&FORWARD), sensed.joints.as_ref());
        now += PERIOD;
    }
    (ctrl.link().sink().clone(), samples)
}

#[test]
fn recorded_session_matches_the_golden_log() {
    let (log, _) = session(6);
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/session.log");
    if std::env::var("RAMM_BLESS").as_deref() == Ok("1") {
        std::fs::write(&path, &log).unwrap();
    }
    let want = std::fs::read_to_string(&path).expect("golden log; RAMM_BLESS=1 to write it");
    assert_eq!(log, want);
    assert!(log.lines().all(|l| parse_line(l).is_ok()));
    assert!(log.starts_with("(1700000000.000000) can0 200#00"), "{}", &log[..60]);
}

#[test]
fn replaying_the_robot_side_reproduces_the_samples() {
    let (log, original) = session(90);
    assert_eq!(original.len(), 89);
    // Keep only what the robot sent.
    let robot: String = log
        .lines()
        .filter(|l| match parse_line(l).unwrap().content {
            Content::Frame(f) => {
                let Some((_, p)) = protocol::codec::decode_indexed(&f).ok() else { return false };
                p.message.spec().sender == Sender::Robot
            }
            Content::Error { .. } => true,
        })
        .map(|l| format!("{l}\n"))
        .collect();
    let bus = Bus::new();
    let player = bus.attach().unwrap();
    let mut ctrl = HsrCan::new(bus.attach().unwrap());
    let start = Instant::from_micros(1_700_000_000_000_000);
    let mut replay = Replay::new(&robot, Some("can0"), start);
    let mut now = start;
    let mut replayed = Vec::new();
    while !replay.is_done() || replayed.len() < original.len() {
        bus.set_time(now);
        replay.pump(&bus, player.index(), now);
        ctrl.poll(now).unwrap();
        if let Some(j) = new_sample(ctrl.joint_state().unwrap(), &replayed) {
            replayed.push(j);
        }
        now += PERIOD;
        assert!(now < start + PERIOD.saturating_mul(200), "replay ran away");
    }
    assert_eq!(replayed, original, "the same samples at the same times");
    assert_eq!(replay.stats().frames as usize, robot.lines().count());
    assert_eq!(ctrl.receiver_stats().lost + ctrl.stats().rx_rejected, 0);
}

#[test]
fn bad_traffic_in_a_log_is_rejected_and_counted() {
    // Hand-written: a good sample, then a wrong DLC, an out-of-range joint, an unknown and an
    // extended identifier, a repeated (stale) frame, an error frame and a line that is no
    // record at all.
    let log = "\
(1000.000000) can0 200#00000000000000
(1000.000000) can0 201#000000
(1000.000000) can0 202#00000000000000
(1000.000000) can0 210#00B80B56E10000
(1000.000000) can0 211#00000000000000
(1000.000000) can0 212#00000000000000
(1000.000000) can0 213#00000000000000
(1000.033333) can0 210#01B80B
(1000.033333) can0 211#0100000000FF7F
(1000.033333) can0 555#01
(1000.033333) can0 12345678#01
(1000.033333) can0 213#00000000000000
(1000.033333) can0 20000004#0000000000000000
garbage
";
    let bus = Bus::new();
    let player = bus.attach().unwrap();
    let mut ctrl = HsrCan::new(bus.attach().unwrap());
    let start = Instant::from_micros(5_000_000);
    let mut replay = Replay::new(log, None, start);
    let mut errors = Vec::new();
    // A poll of the still empty queue first: it bounds the age of what arrives after it.
    ctrl.poll(Instant::from_micros(5_000_000 - 33_333)).unwrap();
    for k in 0..3 {
        let now = start + PERIOD.saturating_mul(k);
        bus.set_time(now);
        replay.pump(&bus, player.index(), now);
        if let Err(e) = ctrl.poll(now) {
            errors.push(e);
        }
    }
    let j = ctrl.joint_state().unwrap().unwrap().value;
    assert!(
        (j.position.lift.get() - 0.3).abs() < 1e-4 && (j.position.flex.get() + 1.57).abs() < 1e-4
    );
    let rx = *ctrl.receiver_stats();
    assert_eq!(rx.accepted, 7);
    assert_eq!(rx.wrong_dlc, 1);
    assert_eq!(rx.out_of_range, 1);
    assert_eq!(rx.unknown, 2);
    assert_eq!(rx.stale, 1);
    assert_eq!(ctrl.stats().error_frames, 1);
    assert_eq!(replay.stats().skipped, 1);
    assert_eq!(replay.stats().error_frames, 1);
    assert!(!errors.is_empty(), "the error frame is reported by poll");
}

/// The golden log is also valid for the socketcan crate's candump parser (a second,
/// independent implementation of the format).
#[cfg(feature = "socketcan")]
#[test]
fn the_golden_log_parses_with_socketcan() {
    use embedded_can::Frame;
    // The committed file, not a fresh recording.
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/session.log");
    let log = std::fs::read_to_string(&path).expect("the golden log");
    assert!(log.lines().count() > 10, "the golden log has {} lines", log.lines().count());
    let theirs: Vec<_> = socketcan::dump::Reader::from_reader(log.as_bytes())
        .map(|r| r.expect("socketcan parses the record"))
        .collect();
    assert_eq!(theirs.len(), log.lines().count());
    for (line, rec) in log.lines().zip(&theirs) {
        let Content::Frame(ours) = parse_line(line).unwrap().content else { panic!() };
        let socketcan::CanAnyFrame::Normal(f) = rec.frame else { panic!("{line}") };
        assert_eq!((f.id(), f.data()), (ours.id(), ours.data()), "{line}");
        assert_eq!(rec.to_string(), line);
    }
}
