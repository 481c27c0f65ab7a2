//! Packing and unpacking ramm CAN frames, over any [`embedded_can::Frame`]. Pure and no_std.
//!
//! [`encode`] refuses values outside a signal's range (the safety layer bounds commands before
//! they get here; the codec does not clamp silently). [`decode`] is stateless and rejects, with
//! a typed [`ProtocolError`]: extended or remote frames, unknown identifiers, a DLC other than
//! the message's, and raw values outside a signal's range (which also covers undefined
//! enumeration values). [`Receiver`] adds the per-identifier sequence check
//! ([`super::seq`]) and counts every rejection.

use super::seq::{Accept, SeqTracker};
use super::{
    ARM_CMD_A, ARM_CMD_B, CTRL_HEARTBEAT, CTRL_TELEMETRY, CtrlState, EPISODE_CMD, ESTOP_CMD,
    ESTOP_STATE, EStopAction, EpisodeAction, FAULT, FaultCode, GOAL_CMD, GRIPPER_CMD, JOINT_POS_A,
    JOINT_POS_B, JOINT_VEL_A, JOINT_VEL_B, MESSAGES, MessageSpec, NodeMode, ODOM_TWIST, ODOM_XY,
    ODOM_YAW, RISK_CMD, ROBOT_STATUS, Signal, TWIST_CMD,
};
use crate::error::{Error, ErrorKind};
use crate::types::Twist;
use crate::units::{Metres, MetresPerSecond, Radians, RadiansPerSecond};
use core::fmt;
use embedded_can::{Frame, Id, StandardId};
use ramm_core::action::Gripper;

/// Signals per message at most.
const MAX_SIGNALS: usize = 4;

/// A decoded message, in physical units.
#[derive(Clone, Copy, Debug, PartialEq)]
#[allow(missing_docs)] // the fields are the signals documented on the specs
pub enum Message {
    /// [`ESTOP_CMD`].
    EStopCmd { action: EStopAction },
    /// [`ESTOP_STATE`].
    EStopState { engaged: bool, sources: u8 },
    /// [`FAULT`].
    Fault { code: FaultCode, detail: u16 },
    /// [`TWIST_CMD`].
    TwistCmd { twist: Twist },
    /// [`ARM_CMD_A`].
    ArmCmdA { lift: Metres, flex: Radians, roll: Radians },
    /// [`ARM_CMD_B`].
    ArmCmdB { wrist_flex: Radians, wrist_roll: Radians },
    /// [`GRIPPER_CMD`].
    GripperCmd { command: Gripper },
    /// [`RISK_CMD`].
    RiskCmd { beta: f32 },
    /// [`GOAL_CMD`].
    GoalCmd { x: Metres, y: Metres, z: Metres },
    /// [`EPISODE_CMD`].
    EpisodeCmd { action: EpisodeAction },
    /// [`CTRL_HEARTBEAT`].
    CtrlHeartbeat { version: u8, state: CtrlState },
    /// [`ODOM_XY`].
    OdomXy { x: Metres, y: Metres },
    /// [`ODOM_YAW`].
    OdomYaw { yaw: Radians },
    /// [`ODOM_TWIST`].
    OdomTwist { twist: Twist },
    /// [`JOINT_POS_A`].
    JointPosA { lift: Metres, flex: Radians, roll: Radians },
    /// [`JOINT_POS_B`].
    JointPosB { wrist_flex: Radians, wrist_roll: Radians, hand: Radians },
    /// [`JOINT_VEL_A`].
    JointVelA { lift: MetresPerSecond, flex: RadiansPerSecond, roll: RadiansPerSecond },
    /// [`JOINT_VEL_B`].
    JointVelB { wrist_flex: RadiansPerSecond, wrist_roll: RadiansPerSecond, hand: RadiansPerSecond },
    /// [`ROBOT_STATUS`].
    RobotStatus { version: u8, mode: NodeMode, fault: Option<FaultCode>, rejected: u8 },
    /// [`CTRL_TELEMETRY`].
    CtrlTelemetry { state: CtrlState, stop_reason: u8, overruns: u16, beta: f32 },
}

/// A message and its sequence counter: one frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Packet {
    /// Byte 0.
    pub seq: u8,
    /// The payload.
    pub message: Message,
}

/// Why a frame was refused.
#[non_exhaustive]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ProtocolError {
    /// An extended (29-bit) identifier; the protocol uses standard identifiers only.
    ExtendedId {
        /// The identifier.
        raw: u32,
    },
    /// A standard identifier the protocol does not define.
    UnknownId {
        /// The identifier.
        id: u16,
    },
    /// A remote (RTR) frame; the protocol uses data frames only.
    RemoteFrame {
        /// The identifier.
        id: u16,
    },
    /// The data length differs from the message's.
    WrongDlc {
        /// The identifier.
        id: u16,
        /// The message's DLC.
        expected: u8,
        /// The frame's DLC.
        found: u8,
    },
    /// A received raw value outside its signal's range.
    OutOfRange {
        /// The identifier.
        id: u16,
        /// The signal.
        signal: &'static str,
        /// The raw value.
        raw: i32,
    },
    /// A value to send is outside its signal's range, or not finite.
    ValueOutOfRange {
        /// The identifier.
        id: u16,
        /// The signal.
        signal: &'static str,
    },
    /// The sequence counter is not ahead of the last accepted one.
    Stale {
        /// The identifier.
        id: u16,
        /// The last accepted counter.
        last: u8,
        /// The frame's counter.
        got: u8,
    },
    /// The peer speaks another protocol version.
    VersionMismatch {
        /// [`super::VERSION`].
        ours: u8,
        /// The peer's.
        theirs: u8,
    },
    /// The frame type refused to build a frame (it cannot hold 8 bytes).
    FrameType,
}

impl Error for ProtocolError {
    fn kind(&self) -> ErrorKind {
        match self {
            ProtocolError::ValueOutOfRange { .. } => ErrorKind::LimitViolation,
            _ => ErrorKind::Protocol,
        }
    }
}

impl fmt::Display for ProtocolError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            ProtocolError::ExtendedId { raw } => write!(f, "extended identifier {raw:#010x}"),
            ProtocolError::UnknownId { id } => write!(f, "unknown identifier {id:#05x}"),
            ProtocolError::RemoteFrame { id } => write!(f, "remote frame {id:#05x}"),
            ProtocolError::WrongDlc { id, expected, found } => {
                write!(f, "{id:#05x}: DLC {found}, expected {expected}")
            }
            ProtocolError::OutOfRange { id, signal, raw } => {
                write!(f, "{id:#05x}: {signal} raw {raw} out of range")
            }
            ProtocolError::ValueOutOfRange { id, signal } => {
                write!(f, "{id:#05x}: {signal} to send is out of range")
            }
            ProtocolError::Stale { id, last, got } => {
                write!(f, "{id:#05x}: stale sequence counter {got} (last {last})")
            }
            ProtocolError::VersionMismatch { ours, theirs } => {
                write!(f, "protocol version {theirs}, expected {ours}")
            }
            ProtocolError::FrameType => f.write_str("frame type cannot hold the message"),
        }
    }
}

impl core::error::Error for ProtocolError {}

impl Message {
    /// The message's spec.
    pub const fn spec(&self) -> &'static MessageSpec {
        match self {
            Message::EStopCmd { .. } => &ESTOP_CMD,
            Message::EStopState { .. } => &ESTOP_STATE,
            Message::Fault { .. } => &FAULT,
            Message::TwistCmd { .. } => &TWIST_CMD,
            Message::ArmCmdA { .. } => &ARM_CMD_A,
            Message::ArmCmdB { .. } => &ARM_CMD_B,
            Message::GripperCmd { .. } => &GRIPPER_CMD,
            Message::RiskCmd { .. } => &RISK_CMD,
            Message::GoalCmd { .. } => &GOAL_CMD,
            Message::EpisodeCmd { .. } => &EPISODE_CMD,
            Message::CtrlHeartbeat { .. } => &CTRL_HEARTBEAT,
            Message::OdomXy { .. } => &ODOM_XY,
            Message::OdomYaw { .. } => &ODOM_YAW,
            Message::OdomTwist { .. } => &ODOM_TWIST,
            Message::JointPosA { .. } => &JOINT_POS_A,
            Message::JointPosB { .. } => &JOINT_POS_B,
            Message::JointVelA { .. } => &JOINT_VEL_A,
            Message::JointVelB { .. } => &JOINT_VEL_B,
            Message::RobotStatus { .. } => &ROBOT_STATUS,
            Message::CtrlTelemetry { .. } => &CTRL_TELEMETRY,
        }
    }

    /// The physical signal values, in spec order (unused slots 0).
    fn values(&self) -> [f64; MAX_SIGNALS] {
        let f = |x: f32| x as f64;
        let b = |x: u8| x as f64;
        match *self {
            Message::EStopCmd { action } => [b(action as u8), 0.0, 0.0, 0.0],
            Message::EStopState { engaged, sources } => [b(engaged as u8), b(sources), 0.0, 0.0],
            Message::Fault { code, detail } => [b(code as u8), detail as f64, 0.0, 0.0],
            Message::TwistCmd { twist } | Message::OdomTwist { twist } => {
                [f(twist.vx.0), f(twist.vy.0), f(twist.wz.0), 0.0]
            }
            Message::ArmCmdA { lift, flex, roll } | Message::JointPosA { lift, flex, roll } => {
                [f(lift.0), f(flex.0), f(roll.0), 0.0]
            }
            Message::ArmCmdB { wrist_flex, wrist_roll } => {
                [f(wrist_flex.0), f(wrist_roll.0), 0.0, 0.0]
            }
            Message::GripperCmd { command } => [b(gripper_raw(command)), 0.0, 0.0, 0.0],
            Message::RiskCmd { beta } => [f(beta), 0.0, 0.0, 0.0],
            Message::GoalCmd { x, y, z } => [f(x.0), f(y.0), f(z.0), 0.0],
            Message::EpisodeCmd { action } => [b(action as u8), 0.0, 0.0, 0.0],
            Message::CtrlHeartbeat { version, state } => [b(version), b(state as u8), 0.0, 0.0],
            Message::OdomXy { x, y } => [f(x.0), f(y.0), 0.0, 0.0],
            Message::OdomYaw { yaw } => [f(yaw.0), 0.0, 0.0, 0.0],
            Message::JointPosB { wrist_flex, wrist_roll, hand } => {
                [f(wrist_flex.0), f(wrist_roll.0), f(hand.0), 0.0]
            }
            Message::JointVelA { lift, flex, roll } => [f(lift.0), f(flex.0), f(roll.0), 0.0],
            Message::JointVelB { wrist_flex, wrist_roll, hand } => {
                [f(wrist_flex.0), f(wrist_roll.0), f(hand.0), 0.0]
            }
            Message::RobotStatus { version, mode, fault, rejected } => {
                [b(version), b(mode as u8), b(fault.map_or(0, |c| c as u8)), b(rejected)]
            }
            Message::CtrlTelemetry { state, stop_reason, overruns, beta } => {
                [b(state as u8), b(stop_reason), f64::from(overruns), f(beta)]
            }
        }
    }

    /// Rebuilds a message of `spec` from raw values that passed the range checks.
    fn from_raw(spec: &MessageSpec, raw: [i32; MAX_SIGNALS]) -> Option<Message> {
        let phys = |i: usize| -> f32 {
            let factor = spec.signals.get(i).map_or(0.0, |s| s.factor);
            (raw.get(i).copied().unwrap_or(0) as f64 * factor) as f32
        };
        let byte = |i: usize| raw.get(i).copied().unwrap_or(0) as u8;
        let twist = || Twist {
            vx: MetresPerSecond(phys(0)),
            vy: MetresPerSecond(phys(1)),
            wz: RadiansPerSecond(phys(2)),
        };
        Some(match spec.id {
            0x010 => Message::EStopCmd {
                action: match byte(0) {
                    1 => EStopAction::Engage,
                    2 => EStopAction::Reset,
                    _ => return None,
                },
            },
            0x011 => Message::EStopState { engaged: byte(0) == 1, sources: byte(1) },
            0x020 => Message::Fault {
                code: FaultCode::from_raw(byte(0))?,
                detail: raw.get(1).copied().unwrap_or(0) as u16,
            },
            0x100 => Message::TwistCmd { twist: twist() },
            0x101 => Message::ArmCmdA {
                lift: Metres(phys(0)),
                flex: Radians(phys(1)),
                roll: Radians(phys(2)),
            },
            0x102 => {
                Message::ArmCmdB { wrist_flex: Radians(phys(0)), wrist_roll: Radians(phys(1)) }
            }
            0x103 => Message::GripperCmd {
                command: match byte(0) {
                    0 => Gripper::Hold,
                    1 => Gripper::Open,
                    2 => Gripper::Close,
                    _ => return None,
                },
            },
            0x120 => Message::RiskCmd { beta: phys(0) },
            0x121 => {
                Message::GoalCmd { x: Metres(phys(0)), y: Metres(phys(1)), z: Metres(phys(2)) }
            }
            0x122 => Message::EpisodeCmd {
                action: match byte(0) {
                    1 => EpisodeAction::Start,
                    2 => EpisodeAction::Stop,
                    3 => EpisodeAction::Reset,
                    _ => return None,
                },
            },
            0x180 => {
                Message::CtrlHeartbeat { version: byte(0), state: CtrlState::from_raw(byte(1))? }
            }
            0x200 => Message::OdomXy { x: Metres(phys(0)), y: Metres(phys(1)) },
            0x201 => Message::OdomYaw { yaw: Radians(phys(0)) },
            0x202 => Message::OdomTwist { twist: twist() },
            0x210 => Message::JointPosA {
                lift: Metres(phys(0)),
                flex: Radians(phys(1)),
                roll: Radians(phys(2)),
            },
            0x211 => Message::JointPosB {
                wrist_flex: Radians(phys(0)),
                wrist_roll: Radians(phys(1)),
                hand: Radians(phys(2)),
            },
            0x212 => Message::JointVelA {
                lift: MetresPerSecond(phys(0)),
                flex: RadiansPerSecond(phys(1)),
                roll: RadiansPerSecond(phys(2)),
            },
            0x213 => Message::JointVelB {
                wrist_flex: RadiansPerSecond(phys(0)),
                wrist_roll: RadiansPerSecond(phys(1)),
                hand: RadiansPerSecond(phys(2)),
            },
            0x280 => Message::RobotStatus {
                version: byte(0),
                mode: NodeMode::from_raw(byte(1))?,
                fault: match byte(2) {
                    0 => None,
                    c => Some(FaultCode::from_raw(c)?),
                },
                rejected: byte(3),
            },
            0x300 => Message::CtrlTelemetry {
                state: CtrlState::from_raw(byte(0))?,
                stop_reason: byte(1),
                overruns: raw.get(2).copied().unwrap_or(0) as u16,
                beta: phys(3),
            },
            _ => return None,
        })
    }
}

const fn gripper_raw(g: Gripper) -> u8 {
    match g {
        Gripper::Hold => 0,
        Gripper::Open => 1,
        Gripper::Close => 2,
    }
}

fn put(data: &mut [u8; 8], s: &Signal, raw: i32) {
    let bytes = raw.to_le_bytes();
    let n = s.width.bytes();
    if let (Some(dst), Some(src)) = (data.get_mut(s.byte..s.byte + n), bytes.get(..n)) {
        dst.copy_from_slice(src);
    }
}

fn get(data: &[u8], s: &Signal) -> i32 {
    let n = s.width.bytes();
    let mut b = [0u8; 4];
    if let (Some(dst), Some(src)) = (b.get_mut(..n), data.get(s.byte..s.byte + n)) {
        dst.copy_from_slice(src);
    }
    let u = u32::from_le_bytes(b);
    if s.width.signed() {
        // Sign-extend from the signal's width.
        let shift = 32 - 8 * n as u32;
        ((u << shift) as i32) >> shift
    } else {
        u as i32
    }
}

/// The raw value of a physical value, or `None` when outside the signal's range or not finite.
fn to_raw(s: &Signal, v: f64) -> Option<i32> {
    let r = libm::round(v / s.factor);
    if !(r >= s.raw_min as f64 && r <= s.raw_max as f64) {
        return None; // also NaN
    }
    Some(r as i32)
}

/// The frame of `packet`.
///
/// # Errors
/// [`ProtocolError::ValueOutOfRange`] for a value outside its signal's range (or NaN/∞);
/// [`ProtocolError::FrameType`] if `F` cannot hold the payload.
pub fn encode<F: Frame>(packet: &Packet) -> Result<F, ProtocolError> {
    let spec = packet.message.spec();
    let values = packet.message.values();
    let mut data = [0u8; 8];
    data[0] = packet.seq;
    for (s, &v) in spec.signals.iter().zip(&values) {
        let raw =
            to_raw(s, v).ok_or(ProtocolError::ValueOutOfRange { id: spec.id, signal: s.name })?;
        put(&mut data, s, raw);
    }
    let id = StandardId::new(spec.id).ok_or(ProtocolError::UnknownId { id: spec.id })?;
    let payload = data.get(..spec.dlc).ok_or(ProtocolError::FrameType)?;
    F::new(id, payload).ok_or(ProtocolError::FrameType)
}

/// The spec index and packet of `frame`, without the sequence check.
///
/// # Errors
/// See the module docs.
pub fn decode_indexed<F: Frame>(frame: &F) -> Result<(usize, Packet), ProtocolError> {
    let id = match frame.id() {
        Id::Standard(s) => s.as_raw(),
        Id::Extended(e) => return Err(ProtocolError::ExtendedId { raw: e.as_raw() }),
    };
    if frame.is_remote_frame() {
        return Err(ProtocolError::RemoteFrame { id });
    }
    let index = MESSAGES.iter().position(|m| m.id == id).ok_or(ProtocolError::UnknownId { id })?;
    let spec = MESSAGES.get(index).ok_or(ProtocolError::UnknownId { id })?;
    let data = frame.data();
    if data.len() != spec.dlc {
        return Err(ProtocolError::WrongDlc {
            id,
            expected: spec.dlc as u8,
            found: data.len() as u8,
        });
    }
    let seq = data.first().copied().unwrap_or(0);
    let mut raw = [0i32; MAX_SIGNALS];
    for (s, r) in spec.signals.iter().zip(raw.iter_mut()) {
        let v = get(data, s);
        if v < s.raw_min || v > s.raw_max {
            return Err(ProtocolError::OutOfRange { id, signal: s.name, raw: v });
        }
        *r = v;
    }
    let message = Message::from_raw(spec, raw).ok_or(ProtocolError::OutOfRange {
        id,
        signal: spec.signals.first().map_or("", |s| s.name),
        raw: raw[0],
    })?;
    Ok((index, Packet { seq, message }))
}

/// The packet of `frame`, without the sequence check.
///
/// # Errors
/// See the module docs.
pub fn decode<F: Frame>(frame: &F) -> Result<Packet, ProtocolError> {
    decode_indexed(frame).map(|(_, p)| p)
}

/// Counters of a [`Receiver`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ReceiverStats {
    /// Frames accepted.
    pub accepted: u64,
    /// Frames missing according to the sequence counters.
    pub lost: u64,
    /// Frames refused as stale (repeated or behind).
    pub stale: u64,
    /// Frames refused for their identifier (unknown, extended, remote).
    pub unknown: u64,
    /// Frames refused for their DLC.
    pub wrong_dlc: u64,
    /// Frames refused for a value out of range.
    pub out_of_range: u64,
    /// Times a restarted sender was followed.
    pub resyncs: u64,
}

/// What [`Receiver::accept`] returns for an accepted frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Accepted {
    /// The frame's content.
    pub packet: Packet,
    /// Frames of this identifier missing before it.
    pub lost: u8,
}

/// A decoder with one sequence tracker per identifier.
#[derive(Clone, Debug, Default)]
pub struct Receiver {
    trackers: [SeqTracker; MESSAGES.len()],
    stats: ReceiverStats,
}

impl Receiver {
    /// Nothing seen yet.
    pub const fn new() -> Self {
        Self {
            trackers: [SeqTracker::new(); MESSAGES.len()],
            stats: ReceiverStats {
                accepted: 0,
                lost: 0,
                stale: 0,
                unknown: 0,
                wrong_dlc: 0,
                out_of_range: 0,
                resyncs: 0,
            },
        }
    }

    /// Counters.
    pub const fn stats(&self) -> &ReceiverStats {
        &self.stats
    }

    /// Forgets every sequence history (a peer reboot announced out of band).
    pub fn reset_sequences(&mut self) {
        self.trackers.iter_mut().for_each(SeqTracker::reset);
    }

    /// Decodes `frame` and checks its sequence counter.
    ///
    /// # Errors
    /// Every [`decode`] error, and [`ProtocolError::Stale`]; each is counted.
    pub fn accept<F: Frame>(&mut self, frame: &F) -> Result<Accepted, ProtocolError> {
        let (index, packet) = match decode_indexed(frame) {
            Ok(x) => x,
            Err(e) => {
                match e {
                    ProtocolError::WrongDlc { .. } => self.stats.wrong_dlc += 1,
                    ProtocolError::OutOfRange { .. } => self.stats.out_of_range += 1,
                    _ => self.stats.unknown += 1,
                }
                return Err(e);
            }
        };
        let id = packet.message.spec().id;
        let Some(tracker) = self.trackers.get_mut(index) else {
            self.stats.unknown += 1;
            return Err(ProtocolError::UnknownId { id });
        };
        match tracker.check(packet.seq) {
            Ok(a) => {
                let lost = match a {
                    Accept::Next { lost } => lost,
                    Accept::Resync => {
                        self.stats.resyncs += 1;
                        0
                    }
                    Accept::First => 0,
                };
                self.stats.accepted += 1;
                self.stats.lost += u64::from(lost);
                Ok(Accepted { packet, lost })
            }
            Err(s) => {
                self.stats.stale += 1;
                Err(ProtocolError::Stale { id, last: s.last, got: packet.seq })
            }
        }
    }
}
