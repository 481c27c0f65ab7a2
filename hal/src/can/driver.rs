//! [`HsrCan`]: the controller side of the ramm CAN protocol over any [`CanLink`].
//!
//! - **Commands.** [`BaseDrive`] sends a [`TWIST_CMD`](crate::protocol::TWIST_CMD),
//!   [`ArmDrive`] an `ARM_CMD_A` + `ARM_CMD_B` pair sharing one sequence counter,
//!   [`GripperDrive`] a `GRIPPER_CMD`, [`EStop::engage`] an `ESTOP_CMD`.
//! - **Servicing.** [`Poll::poll`] receives until the bus is quiet (at most
//!   [`MAX_RX_PER_POLL`] frames), decodes with a [`Receiver`] (malformed and stale frames are
//!   counted and dropped), assembles the robot's seven-frame state samples, and sends a
//!   `CTRL_HEARTBEAT` every [`HEARTBEAT_PERIOD`]. It returns the most severe event of the poll:
//!   bus-off, a robot fault, a protocol-version mismatch, a newly engaged e-stop, a bus error.
//! - **Samples.** A joint state is complete when `JOINT_POS_A/B` and `JOINT_VEL_A/B` of one
//!   sequence counter have arrived, odometry when `ODOM_XY`, `ODOM_YAW` and `ODOM_TWIST` have.
//! - **Stamps.** A sample is stamped with the last time before its first part arrived at which
//!   the receive queue was seen empty: the `now` of the last poll that drained the queue. That is
//!   a lower bound of its arrival, so its age is never under-stated — by at most one poll period
//!   when every poll drains the queue. A flood that leaves frames queued past a poll's
//!   [`MAX_RX_PER_POLL`] does not move the bound, so the samples read behind it age until the
//!   safety layer's state timeout stops the robot: a backlogged sample is never passed as fresh
//!   (before, samples were stamped on receipt, and a flood of 100 junk frames per tick let a
//!   0.13 s old sample through as new). Samples completed before the queue was first seen
//!   empty have no bound and are not used (counted in
//!   [`HsrCanStats::unbounded_samples`]); the first poll that drains the queue sets it.

use super::link::{CanLink, LinkFault};
use crate::device::{ArmDrive, BaseDrive, EStop, GripperDrive, JointSensor, OdometrySensor, Poll};
use crate::error::{Error, ErrorKind, ErrorType};
use crate::operator::{Operator, OperatorConfig};
use crate::protocol::seq::SeqCounter;
use crate::protocol::{
    CtrlState, EStopAction, FaultCode, HEARTBEAT_PERIOD, Message, NodeMode, Packet, ProtocolError,
    Receiver, VERSION, codec::ReceiverStats, encode,
};
use crate::types::{ArmPose, JointState, Odometry, Stamped, Twist};
use crate::units::Instant;
use ramm_core::action::Gripper;

/// Frames one [`Poll::poll`] receives at most: more than a 1 Mbit/s CAN bus can carry in one
/// 30 Hz period (its shortest frames, 47 bits with no data, come at most 21 277 a second, 710 a
/// period), so a flood the bus can deliver is drained every poll; the bound keeps the poll's
/// work finite (a frame's decode is a few hundred instructions) whatever the link returns.
pub const MAX_RX_PER_POLL: usize = 1024;

/// Errors of [`HsrCan`].
#[non_exhaustive]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum HsrCanError {
    /// The CAN controller is bus-off.
    BusOff,
    /// A transmit or receive error of the link.
    Link(LinkFault),
    /// A frame to send or a received frame broke the protocol.
    Protocol(ProtocolError),
    /// The robot reported a fault.
    RobotFault(FaultCode),
    /// The robot engaged its e-stop.
    EStop,
    /// The robot speaks another protocol version.
    VersionMismatch {
        /// The robot's version.
        theirs: u8,
    },
}

impl Error for HsrCanError {
    fn kind(&self) -> ErrorKind {
        match self {
            HsrCanError::BusOff => ErrorKind::BusOff,
            HsrCanError::Link(LinkFault::NoFrame) => ErrorKind::Timeout,
            HsrCanError::Link(LinkFault::BusOff) => ErrorKind::BusOff,
            // A dropped frame may have been an episode stop or a robot fault: latch a stop.
            HsrCanError::Link(LinkFault::RxOverrun) => ErrorKind::Other,
            HsrCanError::Link(_) => ErrorKind::Bus,
            HsrCanError::Protocol(p) => p.kind(),
            HsrCanError::RobotFault(c) if c.latched() => ErrorKind::Fault,
            // The robot stopped because our commands or heartbeats did not arrive.
            HsrCanError::RobotFault(FaultCode::CommandTimeout | FaultCode::HeartbeatLost) => {
                ErrorKind::Timeout
            }
            HsrCanError::RobotFault(_) => ErrorKind::Protocol,
            HsrCanError::EStop => ErrorKind::EStop,
            HsrCanError::VersionMismatch { .. } => ErrorKind::Fault,
        }
    }
}

impl core::fmt::Display for HsrCanError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            HsrCanError::BusOff => f.write_str("the CAN controller is bus-off"),
            HsrCanError::Link(LinkFault::NoFrame) => f.write_str("CAN link: no frame in time"),
            HsrCanError::Link(LinkFault::ErrorFrame(k)) => write!(f, "CAN link: error frame ({k})"),
            HsrCanError::Link(LinkFault::BusOff) => f.write_str("CAN link: bus-off"),
            HsrCanError::Link(LinkFault::TxFull) => f.write_str("CAN link: transmit queue full"),
            HsrCanError::Link(LinkFault::Io) => f.write_str("CAN link: I/O error"),
            HsrCanError::Link(LinkFault::RxOverrun) => {
                f.write_str("CAN link: received frames were dropped (receive queue full)")
            }
            HsrCanError::Protocol(p) => write!(f, "CAN protocol: {p}"),
            HsrCanError::RobotFault(c) => write!(f, "robot fault: {c}"),
            HsrCanError::EStop => f.write_str("the robot engaged its e-stop"),
            HsrCanError::VersionMismatch { theirs } => {
                write!(f, "the robot speaks protocol version {theirs}, expected {VERSION}")
            }
        }
    }
}

impl core::error::Error for HsrCanError {}

impl HsrCanError {
    /// Ordering for "the most severe event of a poll": every latching kind above every other,
    /// so a later, milder event of the same poll cannot hide a stop.
    fn severity(&self) -> u8 {
        match self.kind() {
            ErrorKind::BusOff => 5,
            ErrorKind::Fault | ErrorKind::Other => 4,
            ErrorKind::EStop => 3,
            ErrorKind::Timeout => 2,
            ErrorKind::Bus => 1,
            _ => 0,
        }
    }
}

/// The robot's last `ROBOT_STATUS`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RobotStatus {
    /// Protocol version.
    pub version: u8,
    /// Mode.
    pub mode: NodeMode,
    /// Latched fault.
    pub fault: Option<FaultCode>,
    /// Command frames the robot rejected (saturating).
    pub rejected: u8,
}

/// Counters of [`HsrCan`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct HsrCanStats {
    /// Frames sent.
    pub tx_frames: u64,
    /// Transmit errors.
    pub tx_errors: u64,
    /// Frames received (before decoding).
    pub rx_frames: u64,
    /// Received frames the protocol rejected (see [`HsrCan::receiver_stats`] for why).
    pub rx_rejected: u64,
    /// Error frames received.
    pub error_frames: u64,
    /// Other receive errors.
    pub rx_errors: u64,
    /// Times the link went bus-off.
    pub bus_off_events: u64,
    /// Complete joint-state samples.
    pub joint_samples: u64,
    /// Complete odometry samples.
    pub odom_samples: u64,
    /// Samples abandoned incomplete (a part lost or out of order).
    pub incomplete_samples: u64,
    /// Complete samples not used because the receive queue had not yet been seen empty, so
    /// their age had no bound.
    pub unbounded_samples: u64,
    /// Polls that stopped at [`MAX_RX_PER_POLL`] frames with the queue not drained (a flood):
    /// the samples behind them keep the older stamp.
    pub backlogged_polls: u64,
    /// `FAULT` frames received.
    pub faults: u64,
    /// Heartbeats sent.
    pub heartbeats: u64,
    /// Operator frames (β, goal, episode) handed to the [`Operator`].
    pub operator_frames: u64,
    /// `CTRL_TELEMETRY` frames sent.
    pub telemetry: u64,
}

/// What `CTRL_TELEMETRY` reports besides the controller's state.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Telemetry {
    /// Why the controller stops ([`crate::protocol::stop_reason`]; 0: it does not).
    pub stop_reason: u8,
    /// Ticks that overran their period so far (saturating).
    pub overruns: u16,
    /// The β in force.
    pub beta: f32,
}

/// Assembles one sample from parts that share a sequence counter.
#[derive(Clone, Copy, Debug, Default)]
struct Assembly<T> {
    seq: Option<u8>,
    have: u8,
    value: T,
    /// The arrival bound of the sample's first part (see the module's "Stamps").
    since: Option<Instant>,
}

impl<T: Default + Copy> Assembly<T> {
    /// Adds part `bit` of sample `seq`, which arrived after `since`; returns the sample with
    /// the bound of its first part when every bit of `all` is in.
    fn add(
        &mut self,
        seq: u8,
        bit: u8,
        all: u8,
        since: Option<Instant>,
        incomplete: &mut u64,
        f: impl FnOnce(&mut T),
    ) -> Option<(Option<Instant>, T)> {
        if self.seq != Some(seq) {
            if self.seq.is_some() && self.have != 0 {
                *incomplete += 1;
            }
            *self = Self { seq: Some(seq), have: 0, value: T::default(), since };
        }
        f(&mut self.value);
        self.have |= bit;
        if self.have == all {
            self.have = 0;
            self.seq = None;
            Some((self.since, self.value))
        } else {
            None
        }
    }
}

/// The controller side of the ramm CAN protocol.
#[derive(Debug)]
pub struct HsrCan<L: CanLink> {
    link: L,
    rx: Receiver,
    twist_seq: SeqCounter,
    arm_seq: SeqCounter,
    gripper_seq: SeqCounter,
    heartbeat_seq: SeqCounter,
    estop_seq: SeqCounter,
    ctrl_state: CtrlState,
    next_heartbeat: Option<Instant>,
    joint_parts: Assembly<JointState>,
    odom_parts: Assembly<Odometry>,
    joints: Option<Stamped<JointState>>,
    odom: Option<Stamped<Odometry>>,
    robot_estop: bool,
    /// What holds the robot's e-stop ([`estop_source`](crate::protocol::estop_source) bits), as
    /// its last `ESTOP_STATE` reported it.
    robot_estop_sources: u8,
    /// `ESTOP_STATE` frames accepted (wrapping).
    estop_reports: u32,
    status: Option<Stamped<RobotStatus>>,
    last_fault: Option<Stamped<FaultCode>>,
    last_rejection: Option<ProtocolError>,
    bus_off: bool,
    pending: Option<HsrCanError>,
    /// The `now` of the last poll that found the receive queue empty.
    drained_at: Option<Instant>,
    /// The operator's inputs, when the controller takes them over this bus.
    operator: Option<Operator>,
    telemetry: Option<Telemetry>,
    telemetry_seq: SeqCounter,
    stats: HsrCanStats,
}

impl<L: CanLink> HsrCan<L> {
    /// A driver over `link`; nothing is sent until the first command or poll.
    pub fn new(link: L) -> Self {
        Self {
            link,
            rx: Receiver::new(),
            twist_seq: SeqCounter::new(),
            arm_seq: SeqCounter::new(),
            gripper_seq: SeqCounter::new(),
            heartbeat_seq: SeqCounter::new(),
            estop_seq: SeqCounter::new(),
            ctrl_state: CtrlState::Starting,
            next_heartbeat: None,
            joint_parts: Assembly::default(),
            odom_parts: Assembly::default(),
            joints: None,
            odom: None,
            robot_estop: false,
            robot_estop_sources: 0,
            estop_reports: 0,
            status: None,
            last_fault: None,
            last_rejection: None,
            bus_off: false,
            pending: None,
            drained_at: None,
            operator: None,
            telemetry: None,
            telemetry_seq: SeqCounter::new(),
            stats: HsrCanStats::default(),
        }
    }

    /// Takes the operator's β, goal and episode frames from the bus into an [`Operator`] of
    /// `cfg` (without, they are decoded and ignored).
    #[must_use]
    pub fn with_operator(mut self, cfg: OperatorConfig) -> Self {
        self.operator = Some(Operator::new(cfg));
        self
    }

    /// The operator's inputs (with [`HsrCan::with_operator`]).
    pub fn operator(&self) -> Option<&Operator> {
        self.operator.as_ref()
    }

    /// The operator's inputs, mutably (β, goal and starts are read through it).
    pub fn operator_mut(&mut self) -> Option<&mut Operator> {
        self.operator.as_mut()
    }

    /// What the next `CTRL_TELEMETRY` frames report; they go out with the heartbeats (10 Hz)
    /// from the first call on.
    pub fn set_telemetry(&mut self, telemetry: Telemetry) {
        self.telemetry = Some(telemetry);
    }

    /// The link.
    pub fn link(&self) -> &L {
        &self.link
    }
    /// The link, mutably.
    pub fn link_mut(&mut self) -> &mut L {
        &mut self.link
    }
    /// Counters.
    pub fn stats(&self) -> &HsrCanStats {
        &self.stats
    }
    /// The decoder's counters (accepted, lost, stale, malformed, …).
    pub fn receiver_stats(&self) -> &ReceiverStats {
        self.rx.stats()
    }
    /// The robot's last status frame.
    pub fn status(&self) -> Option<&Stamped<RobotStatus>> {
        self.status.as_ref()
    }
    /// What holds the robot's e-stop as its last `ESTOP_STATE` reported it
    /// ([`estop_source`](crate::protocol::estop_source) bits; 0 before the first report). The
    /// robot keeps a source's bit until a reset is accepted, so `BUTTON` means the button was
    /// pressed since the last reset, not that it still is.
    pub fn robot_estop_sources(&self) -> u8 {
        self.robot_estop_sources
    }
    /// `ESTOP_STATE` frames accepted so far (wrapping): a change tells that the robot reported
    /// its e-stop again.
    pub fn estop_reports(&self) -> u32 {
        self.estop_reports
    }
    /// The last fault the robot reported.
    pub fn last_fault(&self) -> Option<&Stamped<FaultCode>> {
        self.last_fault.as_ref()
    }
    /// Why the last rejected frame was rejected.
    pub fn last_rejection(&self) -> Option<&ProtocolError> {
        self.last_rejection.as_ref()
    }
    /// Whether the link is bus-off (cleared by the next frame received).
    pub fn is_bus_off(&self) -> bool {
        self.bus_off
    }
    /// Sets the state the heartbeat announces.
    pub fn set_ctrl_state(&mut self, state: CtrlState) {
        self.ctrl_state = state;
    }

    fn note(&mut self, e: HsrCanError) {
        if self.pending.is_none_or(|p| e.severity() >= p.severity()) {
            self.pending = Some(e);
        }
    }

    fn link_error(&mut self, fault: LinkFault) -> HsrCanError {
        if fault == LinkFault::BusOff {
            if !self.bus_off {
                self.stats.bus_off_events += 1;
            }
            self.bus_off = true;
            HsrCanError::BusOff
        } else {
            HsrCanError::Link(fault)
        }
    }

    /// Sends one message with sequence counter `seq`.
    fn send(&mut self, seq: u8, message: Message) -> Result<(), HsrCanError> {
        let frame: L::Frame = encode(&Packet { seq, message }).map_err(HsrCanError::Protocol)?;
        match self.link.transmit(&frame) {
            Ok(()) => {
                self.stats.tx_frames += 1;
                Ok(())
            }
            Err(e) => {
                self.stats.tx_errors += 1;
                Err(self.link_error(L::classify(&e)))
            }
        }
    }

    /// The `ESTOP_CMD` Engage frame [`EStop::engage`] would send next, without sending it or
    /// advancing the counter: a fault handler that cannot reach this driver (it may have
    /// faulted inside it) sends this frame on the peripheral itself before the MCU resets, so
    /// the robot latches its e-stop at once instead of braking only at its 100 ms command
    /// timeout. Taken again after each tick, it carries the counter the robot accepts next.
    ///
    /// # Errors
    /// The codec's (none for this message).
    pub fn estop_frame(&self) -> Result<L::Frame, HsrCanError> {
        let message = Message::EStopCmd { action: EStopAction::Engage };
        encode(&Packet { seq: self.estop_seq.peek(), message }).map_err(HsrCanError::Protocol)
    }

    /// Asks the robot to reset its latched e-stop and faults (effective only with the
    /// hardware button released).
    ///
    /// # Errors
    /// Transmit errors.
    pub fn reset_robot(&mut self, _now: Instant) -> Result<(), HsrCanError> {
        let seq = self.estop_seq.advance();
        self.send(seq, Message::EStopCmd { action: EStopAction::Reset })
    }

    fn handle(&mut self, now: Instant, frame: &L::Frame) {
        self.stats.rx_frames += 1;
        let packet = match self.rx.accept(frame) {
            Ok(a) => a.packet,
            Err(e) => {
                self.stats.rx_rejected += 1;
                self.last_rejection = Some(e);
                return;
            }
        };
        if let Some(op) = self.operator.as_mut()
            && op.on_message(now, &packet.message)
        {
            self.stats.operator_frames += 1;
            return;
        }
        let seq = packet.seq;
        const JP_A: u8 = 1;
        const JP_B: u8 = 2;
        const JV_A: u8 = 4;
        const JV_B: u8 = 8;
        const ALL_J: u8 = 15;
        const O_XY: u8 = 1;
        const O_YAW: u8 = 2;
        const O_TW: u8 = 4;
        const ALL_O: u8 = 7;
        let since = self.drained_at;
        let inc = &mut self.stats.incomplete_samples;
        let joint = match packet.message {
            Message::JointPosA { lift, flex, roll } => {
                self.joint_parts.add(seq, JP_A, ALL_J, since, inc, |j| {
                    j.position.lift = lift;
                    j.position.flex = flex;
                    j.position.roll = roll;
                })
            }
            Message::JointPosB { wrist_flex, wrist_roll, hand } => {
                self.joint_parts.add(seq, JP_B, ALL_J, since, inc, |j| {
                    j.position.wrist_flex = wrist_flex;
                    j.position.wrist_roll = wrist_roll;
                    j.hand = hand;
                })
            }
            Message::JointVelA { lift, flex, roll } => {
                self.joint_parts.add(seq, JV_A, ALL_J, since, inc, |j| {
                    j.velocity.lift = lift;
                    j.velocity.flex = flex;
                    j.velocity.roll = roll;
                })
            }
            Message::JointVelB { wrist_flex, wrist_roll, hand } => {
                self.joint_parts.add(seq, JV_B, ALL_J, since, inc, |j| {
                    j.velocity.wrist_flex = wrist_flex;
                    j.velocity.wrist_roll = wrist_roll;
                    j.hand_velocity = hand;
                })
            }
            _ => None,
        };
        if let Some((since, j)) = joint {
            self.stats.joint_samples += 1;
            match since {
                Some(t) => self.joints = Some(Stamped::new(t, j)),
                None => self.stats.unbounded_samples += 1,
            }
        }
        let inc = &mut self.stats.incomplete_samples;
        let odom = match packet.message {
            Message::OdomXy { x, y } => self.odom_parts.add(seq, O_XY, ALL_O, since, inc, |o| {
                o.x = x;
                o.y = y;
            }),
            Message::OdomYaw { yaw } => {
                self.odom_parts.add(seq, O_YAW, ALL_O, since, inc, |o| o.yaw = yaw)
            }
            Message::OdomTwist { twist } => {
                self.odom_parts.add(seq, O_TW, ALL_O, since, inc, |o| o.twist = twist)
            }
            _ => None,
        };
        if let Some((since, o)) = odom {
            self.stats.odom_samples += 1;
            match since {
                Some(t) => self.odom = Some(Stamped::new(t, o)),
                None => self.stats.unbounded_samples += 1,
            }
        }
        match packet.message {
            Message::EStopState { engaged, sources } => {
                if engaged && !self.robot_estop {
                    self.note(HsrCanError::EStop);
                }
                self.robot_estop = engaged;
                self.robot_estop_sources = sources;
                self.estop_reports = self.estop_reports.wrapping_add(1);
            }
            Message::Fault { code, .. } => {
                self.stats.faults += 1;
                self.last_fault = Some(Stamped::new(now, code));
                self.note(HsrCanError::RobotFault(code));
            }
            Message::RobotStatus { version, mode, fault, rejected } => {
                if version != VERSION {
                    self.note(HsrCanError::VersionMismatch { theirs: version });
                }
                if mode == NodeMode::EStop && !self.robot_estop {
                    self.robot_estop = true;
                    self.note(HsrCanError::EStop);
                }
                if let Some(c) = fault.filter(|c| c.latched()) {
                    self.note(HsrCanError::RobotFault(c));
                }
                self.status =
                    Some(Stamped::new(now, RobotStatus { version, mode, fault, rejected }));
            }
            _ => {}
        }
    }
}

impl<L: CanLink> ErrorType for HsrCan<L> {
    type Error = HsrCanError;
}

impl<L: CanLink> Poll for HsrCan<L> {
    fn poll(&mut self, now: Instant) -> Result<(), HsrCanError> {
        // Whether the loop ended on an empty queue (`Some(true)`), on a link error
        // (`Some(false)`) or at the frame bound (`None`).
        let mut drained = None;
        for _ in 0..MAX_RX_PER_POLL {
            match self.link.receive() {
                Ok(frame) => {
                    self.bus_off = false;
                    self.handle(now, &frame);
                }
                Err(e) => match L::classify(&e) {
                    LinkFault::NoFrame => {
                        drained = Some(true);
                        break;
                    }
                    LinkFault::ErrorFrame(_) => {
                        self.stats.error_frames += 1;
                        self.note(HsrCanError::Link(LinkFault::ErrorFrame(
                            embedded_can::ErrorKind::Other,
                        )));
                    }
                    // Frames were lost before us; those still queued are good: read on (a
                    // link that stopped here would stay full, and report the overrun forever).
                    LinkFault::RxOverrun => {
                        self.stats.rx_errors += 1;
                        self.note(HsrCanError::Link(LinkFault::RxOverrun));
                    }
                    fault => {
                        self.stats.rx_errors += 1;
                        let err = self.link_error(fault);
                        self.note(err);
                        drained = Some(false);
                        break;
                    }
                },
            }
        }
        match drained {
            Some(true) => self.drained_at = Some(now),
            Some(false) => {}
            None => self.stats.backlogged_polls += 1,
        }
        if self.next_heartbeat.is_none_or(|t| now >= t) {
            // On the grid `first + k·period`, so 30 Hz polls give exactly 10 Hz heartbeats.
            let mut next = self.next_heartbeat.unwrap_or(now) + HEARTBEAT_PERIOD;
            if next <= now {
                next = now + HEARTBEAT_PERIOD;
            }
            self.next_heartbeat = Some(next);
            let seq = self.heartbeat_seq.advance();
            let state = self.ctrl_state;
            match self.send(seq, Message::CtrlHeartbeat { version: VERSION, state }) {
                Ok(()) => self.stats.heartbeats += 1,
                Err(e) => self.note(e),
            }
            if let Some(t) = self.telemetry {
                let seq = self.telemetry_seq.advance();
                let m = Message::CtrlTelemetry {
                    state,
                    stop_reason: t.stop_reason,
                    overruns: t.overruns,
                    beta: t.beta,
                };
                match self.send(seq, m) {
                    Ok(()) => self.stats.telemetry += 1,
                    Err(e) => self.note(e),
                }
            }
        }
        if self.bus_off {
            self.note(HsrCanError::BusOff);
        }
        match self.pending.take() {
            Some(e) => Err(e),
            None => Ok(()),
        }
    }
}

impl<L: CanLink> BaseDrive for HsrCan<L> {
    fn set_twist(&mut self, _now: Instant, twist: &Twist) -> Result<(), HsrCanError> {
        let seq = self.twist_seq.advance();
        self.send(seq, Message::TwistCmd { twist: *twist })
    }
}

impl<L: CanLink> ArmDrive for HsrCan<L> {
    fn set_arm_targets(&mut self, _now: Instant, t: &ArmPose) -> Result<(), HsrCanError> {
        // Encode both halves before sending either, so a value out of range sends nothing.
        let seq = self.arm_seq.peek();
        let a = Message::ArmCmdA { lift: t.lift, flex: t.flex, roll: t.roll };
        let b = Message::ArmCmdB { wrist_flex: t.wrist_flex, wrist_roll: t.wrist_roll };
        for m in [a, b] {
            encode::<L::Frame>(&Packet { seq, message: m }).map_err(HsrCanError::Protocol)?;
        }
        let seq = self.arm_seq.advance();
        self.send(seq, a)?;
        self.send(seq, b)
    }
}

impl<L: CanLink> GripperDrive for HsrCan<L> {
    fn set_gripper(&mut self, _now: Instant, command: Gripper) -> Result<(), HsrCanError> {
        let seq = self.gripper_seq.advance();
        self.send(seq, Message::GripperCmd { command })
    }
}

impl<L: CanLink> JointSensor for HsrCan<L> {
    fn joint_state(&mut self) -> Result<Option<Stamped<JointState>>, HsrCanError> {
        Ok(self.joints)
    }
}

impl<L: CanLink> OdometrySensor for HsrCan<L> {
    fn odometry(&mut self) -> Result<Option<Stamped<Odometry>>, HsrCanError> {
        Ok(self.odom)
    }
}

impl<L: CanLink> EStop for HsrCan<L> {
    fn engaged(&mut self) -> Result<bool, HsrCanError> {
        Ok(self.robot_estop)
    }
    fn engage(&mut self, _now: Instant) -> Result<(), HsrCanError> {
        let seq = self.estop_seq.advance();
        self.send(seq, Message::EStopCmd { action: EStopAction::Engage })
    }
}
