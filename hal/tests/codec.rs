//! The ramm CAN codec: property-tested round trips of every message, typed rejections of
//! malformed frames, and the DBC file checked against the codec's tables.
//!
//! Overwrite switch for the DBC file: `RAMM_BLESS=1 cargo test -p ramm-hal --test codec`.

use embedded_can::{ExtendedId, Frame, StandardId};
use proptest::prelude::*;
use ramm_hal::can::CanFrame;
use ramm_hal::protocol::codec::decode_indexed;
use ramm_hal::protocol::{
    self, MESSAGES, Message, MessageSpec, Packet, ProtocolError, Receiver, Width,
};
use ramm_hal::types::Twist;

/// A frame of `spec` with the raw signal values `raw` and sequence counter `seq`.
fn raw_frame(spec: &MessageSpec, seq: u8, raw: &[i32]) -> CanFrame {
    let mut data = [0u8; 8];
    data[0] = seq;
    for (s, &r) in spec.signals.iter().zip(raw) {
        let b = r.to_le_bytes();
        data[s.byte..s.byte + s.width.bytes()].copy_from_slice(&b[..s.width.bytes()]);
    }
    CanFrame::new(StandardId::new(spec.id).unwrap(), &data[..spec.dlc]).unwrap()
}

fn raws(spec: &'static MessageSpec) -> impl Strategy<Value = Vec<i32>> {
    spec.signals.iter().map(|s| s.raw_min..=s.raw_max).collect::<Vec<_>>()
}

fn any_message() -> impl Strategy<Value = (&'static MessageSpec, u8, Vec<i32>)> {
    (0..MESSAGES.len()).prop_flat_map(|i| {
        let spec = &MESSAGES[i];
        (Just(spec), any::<u8>(), raws(spec))
    })
}

/// The messages with scaled (physical) signals.
const SCALED: [u16; 12] =
    [0x100, 0x101, 0x102, 0x120, 0x121, 0x200, 0x201, 0x202, 0x210, 0x211, 0x212, 0x213];

fn build(id: u16, v: &[f32]) -> Message {
    use ramm_hal::units::{
        Metres as M, MetresPerSecond as Mps, Radians as R, RadiansPerSecond as Rps,
    };
    let tw = || Twist { vx: Mps(v[0]), vy: Mps(v[1]), wz: Rps(v[2]) };
    match id {
        0x100 => Message::TwistCmd { twist: tw() },
        0x101 => Message::ArmCmdA { lift: M(v[0]), flex: R(v[1]), roll: R(v[2]) },
        0x102 => Message::ArmCmdB { wrist_flex: R(v[0]), wrist_roll: R(v[1]) },
        0x120 => Message::RiskCmd { beta: v[0] },
        0x121 => Message::GoalCmd { x: M(v[0]), y: M(v[1]), z: M(v[2]) },
        0x200 => Message::OdomXy { x: M(v[0]), y: M(v[1]) },
        0x201 => Message::OdomYaw { yaw: R(v[0]) },
        0x202 => Message::OdomTwist { twist: tw() },
        0x210 => Message::JointPosA { lift: M(v[0]), flex: R(v[1]), roll: R(v[2]) },
        0x211 => Message::JointPosB { wrist_flex: R(v[0]), wrist_roll: R(v[1]), hand: R(v[2]) },
        0x212 => Message::JointVelA { lift: Mps(v[0]), flex: Rps(v[1]), roll: Rps(v[2]) },
        0x213 => {
            Message::JointVelB { wrist_flex: Rps(v[0]), wrist_roll: Rps(v[1]), hand: Rps(v[2]) }
        }
        _ => unreachable!(),
    }
}

fn values(m: &Message) -> Vec<f32> {
    match *m {
        Message::TwistCmd { twist } | Message::OdomTwist { twist } => twist.to_array().to_vec(),
        Message::ArmCmdA { lift, flex, roll } | Message::JointPosA { lift, flex, roll } => {
            vec![lift.0, flex.0, roll.0]
        }
        Message::ArmCmdB { wrist_flex, wrist_roll } => vec![wrist_flex.0, wrist_roll.0],
        Message::RiskCmd { beta } => vec![beta],
        Message::GoalCmd { x, y, z } => vec![x.0, y.0, z.0],
        Message::OdomXy { x, y } => vec![x.0, y.0],
        Message::OdomYaw { yaw } => vec![yaw.0],
        Message::JointPosB { wrist_flex, wrist_roll, hand } => {
            vec![wrist_flex.0, wrist_roll.0, hand.0]
        }
        Message::JointVelA { lift, flex, roll } => vec![lift.0, flex.0, roll.0],
        Message::JointVelB { wrist_flex, wrist_roll, hand } => {
            vec![wrist_flex.0, wrist_roll.0, hand.0]
        }
        _ => vec![],
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    /// Raw → decode → encode gives the same bytes, for every message and every in-range value.
    #[test]
    fn raw_round_trip((spec, seq, raw) in any_message()) {
        let f = raw_frame(spec, seq, &raw);
        let (index, p) = decode_indexed(&f).unwrap();
        prop_assert_eq!(MESSAGES[index].id, spec.id);
        prop_assert_eq!(p.seq, seq);
        let back: CanFrame = protocol::encode(&p).unwrap();
        prop_assert_eq!(back, f);
    }

    /// Physical → encode → decode is within half a bit of the value (plus f32 rounding), for
    /// every scaled message and values anywhere in range.
    #[test]
    fn physical_round_trip(i in 0usize..SCALED.len(), u in proptest::collection::vec(0.0f64..=1.0, 3), seq in any::<u8>()) {
        let spec = protocol::spec(SCALED[i]).unwrap();
        let v: Vec<f32> = spec.signals.iter().zip(&u).map(|(s, &u)| (s.min() + u * (s.max() - s.min())) as f32).collect();
        let p = Packet { seq, message: build(spec.id, &v) };
        let f: CanFrame = protocol::encode(&p).unwrap();
        let back = protocol::decode(&f).unwrap();
        prop_assert_eq!(back.seq, seq);
        for ((s, a), b) in spec.signals.iter().zip(&v).zip(values(&back.message)) {
            let tol = s.factor / 2.0 + 1e-6 * (*a as f64).abs() + 1e-9;
            prop_assert!(((b - a) as f64).abs() <= tol, "{}.{}: {a} -> {b}", spec.name, s.name);
        }
    }

    /// Any DLC other than the message's is rejected with `WrongDlc`.
    #[test]
    fn wrong_dlc_is_rejected((spec, seq, raw) in any_message(), dlc in 0usize..=8) {
        prop_assume!(dlc != spec.dlc);
        let good = raw_frame(spec, seq, &raw);
        let mut data = [0u8; 8];
        data[..spec.dlc].copy_from_slice(good.data());
        let f = CanFrame::new(StandardId::new(spec.id).unwrap(), &data[..dlc]).unwrap();
        prop_assert_eq!(
            protocol::decode(&f),
            Err(ProtocolError::WrongDlc { id: spec.id, expected: spec.dlc as u8, found: dlc as u8 })
        );
    }

    /// Every standard identifier outside the table is `UnknownId`; every extended one is
    /// `ExtendedId`.
    #[test]
    fn unknown_ids_are_rejected(id in 0u16..0x800, ext in 0u32..0x2000_0000, dlc in 0usize..=8) {
        let data = [0u8; 8];
        let f = CanFrame::new(StandardId::new(id).unwrap(), &data[..dlc]).unwrap();
        if protocol::spec(id).is_none() {
            prop_assert_eq!(protocol::decode(&f), Err(ProtocolError::UnknownId { id }));
        }
        let e = CanFrame::new(ExtendedId::new(ext).unwrap(), &data[..dlc]).unwrap();
        prop_assert_eq!(protocol::decode(&e), Err(ProtocolError::ExtendedId { raw: ext }));
    }

    /// A raw value just outside a signal's range is `OutOfRange`, naming the signal.
    #[test]
    fn out_of_range_values_are_rejected((spec, seq, raw) in any_message(), which in 0usize..4, above in any::<bool>()) {
        let Some(s) = spec.signals.get(which % spec.signals.len()) else { return Ok(()) };
        let i = which % spec.signals.len();
        let (lo, hi) = match s.width {
            Width::U8 => (0, 255),
            Width::U16 => (0, 65535),
            Width::I16 => (-32768, 32767),
            Width::I24 => (-8_388_608, 8_388_607),
        };
        let bad = if above { s.raw_max + 1 } else { s.raw_min - 1 };
        prop_assume!(bad >= lo && bad <= hi);
        let mut raw = raw.clone();
        raw[i] = bad;
        let f = raw_frame(spec, seq, &raw);
        // An earlier signal cannot fail: they are in range.
        prop_assert_eq!(
            protocol::decode(&f),
            Err(ProtocolError::OutOfRange { id: spec.id, signal: s.name, raw: bad })
        );
    }

    /// The receiver accepts strictly increasing counters, rejects repeats and older counters
    /// as `Stale`, and counts lost frames from the gaps.
    #[test]
    fn stale_counters_are_rejected((spec, _seq, raw) in any_message(), start in any::<u8>(), gap in 1u8..100, back in 1u8..100) {
        let mut rx = Receiver::new();
        rx.accept(&raw_frame(spec, start, &raw)).unwrap();
        let next = start.wrapping_add(gap);
        let a = rx.accept(&raw_frame(spec, next, &raw)).unwrap();
        prop_assert_eq!(a.lost, gap - 1);
        prop_assert_eq!(
            rx.accept(&raw_frame(spec, next, &raw)),
            Err(ProtocolError::Stale { id: spec.id, last: next, got: next })
        );
        let old = next.wrapping_sub(back);
        prop_assert_eq!(
            rx.accept(&raw_frame(spec, old, &raw)),
            Err(ProtocolError::Stale { id: spec.id, last: next, got: old })
        );
        prop_assert_eq!(rx.stats().stale, 2);
        prop_assert_eq!(rx.stats().lost, u64::from(gap - 1));
    }
}

#[test]
fn remote_frames_and_out_of_range_sends_are_rejected() {
    let f = CanFrame::new_remote(StandardId::new(0x100).unwrap(), 7).unwrap();
    assert_eq!(protocol::decode(&f), Err(ProtocolError::RemoteFrame { id: 0x100 }));
    for vx in [0.6, -0.51, f32::NAN, f32::INFINITY] {
        let p = Packet {
            seq: 0,
            message: Message::TwistCmd { twist: Twist::from_array([vx, 0.0, 0.0]) },
        };
        assert_eq!(
            protocol::encode::<CanFrame>(&p),
            Err(ProtocolError::ValueOutOfRange { id: 0x100, signal: "vx" }),
            "{vx}"
        );
    }
    let ok = Packet {
        seq: 0,
        message: Message::TwistCmd { twist: Twist::from_array([0.5, -0.5, 1.8]) },
    };
    assert!(protocol::encode::<CanFrame>(&ok).is_ok(), "the limits themselves are in range");
}

#[test]
fn the_twist_frame_layout_is_little_endian_millimetres_per_second() {
    let p = Packet {
        seq: 7,
        message: Message::TwistCmd { twist: Twist::from_array([0.25, -0.1, 1.0]) },
    };
    let f: CanFrame = protocol::encode(&p).unwrap();
    assert_eq!(f.data(), &[7, 0xFA, 0x00, 0x9C, 0xFF, 0xE8, 0x03]);
}

#[test]
fn the_table_is_consistent() {
    let mut ids: Vec<u16> = MESSAGES.iter().map(|m| m.id).collect();
    let sorted = ids.clone();
    ids.sort_unstable();
    ids.dedup();
    assert_eq!(ids, sorted, "unique and ascending (priority order)");
    for m in &MESSAGES {
        assert!(m.id < 0x800 && m.dlc <= 8, "{}", m.name);
        let mut end = 1;
        for s in m.signals {
            assert_eq!(s.byte, end, "{}.{} packed after the sequence byte", m.name, s.name);
            end += s.width.bytes();
            assert!(s.raw_min <= s.raw_max);
        }
        assert_eq!(end, m.dlc, "{}: DLC covers exactly the signals", m.name);
    }
}

// ---------------------------------------------------------------- the DBC file

/// Enumeration value names for the DBC `VAL_` lines: (message, signal, [(value, name)]).
/// `(value, name)` pairs of one enumeration.
type Names = &'static [(i32, &'static str)];

const VALUES: &[(&str, &str, Names)] = &[
    ("ESTOP_CMD", "action", &[(1, "Engage"), (2, "Reset")]),
    ("FAULT", "code", FAULTS),
    ("GRIPPER_CMD", "command", &[(0, "Hold"), (1, "Open"), (2, "Close")]),
    ("EPISODE_CMD", "action", &[(1, "Start"), (2, "Stop"), (3, "Reset")]),
    ("CTRL_HEARTBEAT", "state", &[(0, "Starting"), (1, "Running"), (2, "SafeStop")]),
    (
        "ROBOT_STATUS",
        "mode",
        &[(0, "Boot"), (1, "Ready"), (2, "Active"), (3, "TimedOut"), (4, "EStop"), (5, "Fault")],
    ),
    (
        "ROBOT_STATUS",
        "fault",
        &[
            (0, "None"),
            (1, "CommandTimeout"),
            (2, "HeartbeatLost"),
            (3, "VersionMismatch"),
            (4, "MalformedCommand"),
            (5, "DriveFault"),
            (6, "LimitExceeded"),
        ],
    ),
    ("CTRL_TELEMETRY", "state", &[(0, "Starting"), (1, "Running"), (2, "SafeStop")]),
    ("CTRL_TELEMETRY", "stop_reason", STOP_REASONS),
];
const STOP_REASONS: &[(i32, &str)] = &[
    (0, "None"),
    (1, "EStop"),
    (2, "Fault"),
    (3, "NoState"),
    (4, "StaleState"),
    (5, "InvalidState"),
    (6, "CommandTimeout"),
    (7, "InvalidCommand"),
    (8, "Shutdown"),
    (9, "Controller"),
    (10, "Operator"),
];
const FAULTS: &[(i32, &str)] = &[
    (1, "CommandTimeout"),
    (2, "HeartbeatLost"),
    (3, "VersionMismatch"),
    (4, "MalformedCommand"),
    (5, "DriveFault"),
    (6, "LimitExceeded"),
];

fn num(x: f64) -> String {
    let s = format!("{x:.4}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" { "0".into() } else { s.into() }
}

/// The DBC text of the codec's tables.
fn render_dbc() -> String {
    use protocol::Sender;
    let node = |s: Sender| match s {
        Sender::Controller => "CTRL",
        Sender::Robot => "ROBOT",
        Sender::Operator => "OPERATOR",
    };
    // The controller's telemetry goes to the operator, its other frames to the robot.
    let peer = |m: &MessageSpec| match m.sender {
        Sender::Controller if m.id == protocol::CTRL_TELEMETRY.id => "OPERATOR",
        Sender::Controller => "ROBOT",
        Sender::Robot | Sender::Operator => "CTRL",
    };
    let mut out = String::new();
    out.push_str(&format!("VERSION \"ramm-can {}\"\n\n", protocol::VERSION));
    out.push_str("NS_ :\n\tCM_\n\tBA_DEF_\n\tBA_\n\tVAL_\n\nBS_:\n\nBU_: CTRL ROBOT OPERATOR\n\n");
    for m in &MESSAGES {
        out.push_str(&format!("BO_ {} {}: {} {}\n", m.id, m.name, m.dlc, node(m.sender)));
        out.push_str(&format!(" SG_ seq : 0|8@1+ (1,0) [0|255] \"\" {}\n", peer(m)));
        for s in m.signals {
            let sign = if s.width.signed() { '-' } else { '+' };
            out.push_str(&format!(
                " SG_ {} : {}|{}@1{} ({},0) [{}|{}] \"{}\" {}\n",
                s.name,
                8 * s.byte,
                8 * s.width.bytes(),
                sign,
                num(s.factor),
                num(s.min()),
                num(s.max()),
                s.unit,
                peer(m)
            ));
        }
        out.push('\n');
    }
    out.push_str("CM_ \"ramm CAN protocol: the link between the onboard controller (CTRL), the HSR drive/arm interface (ROBOT) and the operator's station (OPERATOR: beta, goal, episodes; telemetry back). Classic CAN, 11-bit identifiers, little-endian signals, byte 0 is a rolling sequence counter. See docs/can-protocol.md.\";\n");
    for m in &MESSAGES {
        out.push_str(&format!("CM_ SG_ {} seq \"Rolling sequence counter; stale (repeated or older) frames are rejected.\";\n", m.id));
    }
    out.push_str("BA_DEF_ BO_ \"GenMsgCycleTime\" INT 0 10000;\n");
    out.push_str("BA_DEF_ BO_ \"GenMsgSendType\" STRING ;\n");
    out.push_str("BA_DEF_DEF_ \"GenMsgCycleTime\" 0;\n");
    out.push_str("BA_DEF_DEF_ \"GenMsgSendType\" \"Cyclic\";\n");
    for m in &MESSAGES {
        match m.period {
            Some(p) => out.push_str(&format!(
                "BA_ \"GenMsgCycleTime\" BO_ {} {};\n",
                m.id,
                p.as_micros().div_ceil(1000)
            )),
            None => out.push_str(&format!("BA_ \"GenMsgSendType\" BO_ {} \"Event\";\n", m.id)),
        }
    }
    for (msg, sig, vals) in VALUES {
        let m = MESSAGES.iter().find(|m| m.name == *msg).unwrap();
        out.push_str(&format!("VAL_ {} {}", m.id, sig));
        for (v, n) in *vals {
            out.push_str(&format!(" {v} \"{n}\""));
        }
        out.push_str(" ;\n");
    }
    out
}

#[test]
fn dbc_file_matches_the_codec_tables() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("ramm.dbc");
    let got = render_dbc();
    if std::env::var("RAMM_BLESS").as_deref() == Ok("1") {
        std::fs::write(&path, &got).unwrap();
    }
    let want = std::fs::read_to_string(&path).expect("hal/ramm.dbc; RAMM_BLESS=1 to write it");
    assert_eq!(want, got, "hal/ramm.dbc differs from the codec's tables");
}

#[test]
fn protocol_document_names_every_message() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../docs/can-protocol.md");
    let doc = std::fs::read_to_string(&path).expect("docs/can-protocol.md");
    for m in &MESSAGES {
        let id = format!("0x{:03X}", m.id);
        let row = doc.lines().find(|l| l.contains(&format!("`{id}`")) && l.contains(m.name));
        let row = row
            .unwrap_or_else(|| panic!("docs/can-protocol.md has no table row for {id} {}", m.name));
        assert!(row.contains(&format!("| {} |", m.dlc)), "{}: DLC {} in {row}", m.name, m.dlc);
    }
    assert!(doc.contains(&format!("version {}", protocol::VERSION)));
}
