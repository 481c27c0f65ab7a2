//! [`HsrNode`]: a simulated HSR drive/arm interface — the robot side of the ramm CAN protocol.
//!
//! It runs over any [`CanLink`]: the in-process [virtual bus](crate::vbus) in unit tests, a
//! `vcan0` SocketCAN interface in the VM test. Each [`HsrNode::step`]:
//!
//! 1. receives and decodes commands (malformed command frames are rejected, counted, and
//!    answered with a `FAULT` `MalformedCommand`; stale ones are counted);
//! 2. supervises: no valid `TWIST_CMD` for [`COMMAND_TIMEOUT`] or no heartbeat for
//!    [`HEARTBEAT_TIMEOUT`] → [`NodeMode::TimedOut`] (base target zero, arm held where it is,
//!    one `FAULT` frame), left on the next valid twist command; the e-stop (button or
//!    `ESTOP_CMD`) and latched faults stop the same way until an `ESTOP_CMD` reset;
//! 3. integrates a kinematic model to `now` in substeps of at most 1/120 s: the base follows
//!    its twist target under the HSR's acceleration limits (so a stop from 0.5 m/s takes
//!    0.5 / 1.6 ≈ 0.31 s), the arm joints are first-order servos (τ = 50 ms) under the URDF
//!    velocity limits, the hand moves at 1 rad/s;
//! 4. publishes the seven-frame state sample every [`STATE_PERIOD`] on an absolute schedule,
//!    `ROBOT_STATUS` and `ESTOP_STATE` every [`HEARTBEAT_PERIOD`] and on every mode change.

use crate::can::link::{CanLink, LinkFault};
use crate::limits::{HSR, HsrLimits};
use crate::protocol::seq::SeqCounter;
use crate::protocol::{
    COMMAND_TIMEOUT, EStopAction, FaultCode, HEARTBEAT_PERIOD, HEARTBEAT_TIMEOUT, Message,
    NodeMode, Packet, ProtocolError, Receiver, STATE_PERIOD, VERSION, encode, estop_source, spec,
};
use crate::types::{Odometry, Twist, wrap_angle};
use crate::units::{Duration, Instant, Metres, MetresPerSecond, Radians, RadiansPerSecond};
use ramm_core::action::Gripper;
use ramm_core::obs::ARM_JOINTS;

/// Largest heading the protocol carries (its range is ±3.1416 rad).
const YAW_MAX: f32 = core::f32::consts::PI;

/// Largest integration substep.
pub const SUBSTEP: Duration = Duration::from_micros(8_333);
/// Arm servo time constant (s), the simulator's choice (`sim-host` `ARM_TAU`).
pub const ARM_TAU: f32 = 0.05;
/// Hand motor speed (rad/s), `hand_motor_joint`'s velocity limit.
pub const HAND_SPEED: f32 = 1.0;

/// Counters of [`HsrNode`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct NodeStats {
    /// Valid command frames applied.
    pub commands: u64,
    /// Command frames rejected (malformed or stale).
    pub rejected: u64,
    /// Transitions into [`NodeMode::TimedOut`].
    pub timeouts: u64,
    /// `FAULT` frames sent.
    pub faults_sent: u64,
    /// State samples published.
    pub samples: u64,
    /// Transmit errors.
    pub tx_errors: u64,
    /// Receive errors (error frames, bus-off, I/O).
    pub rx_errors: u64,
}

/// The simulated drive/arm node.
#[derive(Debug)]
pub struct HsrNode<L: CanLink> {
    link: L,
    rx: Receiver,
    limits: HsrLimits,
    // Model.
    t: Option<Instant>,
    x: f32,
    y: f32,
    yaw: f32,
    twist: [f32; 3],
    twist_target: [f32; 3],
    q: [f32; ARM_JOINTS],
    qd: [f32; ARM_JOINTS],
    q_target: [f32; ARM_JOINTS],
    hand: f32,
    hand_vel: f32,
    hand_cmd: Gripper,
    // Protocol state.
    mode: NodeMode,
    fault: Option<FaultCode>,
    estop_sources: u8,
    button: bool,
    last_twist_cmd: Option<Instant>,
    last_arm_cmd: Option<Instant>,
    last_heartbeat: Option<Instant>,
    arm_a: Option<(u8, [f32; 3])>,
    next_state: Option<Instant>,
    next_status: Option<Instant>,
    announce: bool,
    state_seq: SeqCounter,
    status_seq: SeqCounter,
    estop_seq: SeqCounter,
    fault_seq: SeqCounter,
    stats: NodeStats,
}

impl<L: CanLink> HsrNode<L> {
    /// A node over `link` with the arm at `q0`, at rest at the odometry origin, hand open.
    pub fn new(link: L, q0: [f32; ARM_JOINTS]) -> Self {
        Self {
            link,
            rx: Receiver::new(),
            limits: HSR,
            t: None,
            x: 0.0,
            y: 0.0,
            yaw: 0.0,
            twist: [0.0; 3],
            twist_target: [0.0; 3],
            q: q0,
            qd: [0.0; ARM_JOINTS],
            q_target: q0,
            hand: 1.24,
            hand_vel: 0.0,
            hand_cmd: Gripper::Hold,
            mode: NodeMode::Boot,
            fault: None,
            estop_sources: 0,
            button: false,
            last_twist_cmd: None,
            last_arm_cmd: None,
            last_heartbeat: None,
            arm_a: None,
            next_state: None,
            next_status: None,
            announce: true,
            state_seq: SeqCounter::new(),
            status_seq: SeqCounter::new(),
            estop_seq: SeqCounter::new(),
            fault_seq: SeqCounter::new(),
            stats: NodeStats::default(),
        }
    }

    /// The link.
    pub fn link_mut(&mut self) -> &mut L {
        &mut self.link
    }
    /// Counters.
    pub fn stats(&self) -> &NodeStats {
        &self.stats
    }
    /// The mode.
    pub fn mode(&self) -> NodeMode {
        self.mode
    }
    /// The latched fault.
    pub fn fault(&self) -> Option<FaultCode> {
        self.fault
    }
    /// What holds the e-stop ([`estop_source`] bits).
    pub fn estop_sources(&self) -> u8 {
        self.estop_sources
    }
    /// The base's body twist now.
    pub fn twist(&self) -> Twist {
        Twist::from_array(self.twist)
    }
    /// The base's odometry now.
    pub fn odometry(&self) -> Odometry {
        Odometry {
            x: Metres(self.x),
            y: Metres(self.y),
            yaw: Radians(self.yaw),
            twist: self.twist(),
        }
    }
    /// Arm joint positions now.
    pub fn arm(&self) -> [f32; ARM_JOINTS] {
        self.q
    }
    /// Arm joint targets now.
    pub fn arm_targets(&self) -> [f32; ARM_JOINTS] {
        self.q_target
    }
    /// Hand motor angle now.
    pub fn hand(&self) -> f32 {
        self.hand
    }
    /// The decoder's counters.
    pub fn receiver_stats(&self) -> &crate::protocol::codec::ReceiverStats {
        self.rx.stats()
    }

    /// Presses (`true`) or releases the hardware e-stop button.
    pub fn set_button(&mut self, pressed: bool) {
        self.button = pressed;
        if pressed {
            self.estop_sources |= estop_source::BUTTON;
            self.enter(NodeMode::EStop);
        }
    }

    /// Injects a latched drive fault (sent as a `FAULT` frame at the next step).
    pub fn inject_drive_fault(&mut self) {
        self.raise(FaultCode::DriveFault, 0);
    }

    /// Whether the base is at rest and the arm is not moving (|v| < 1e-4).
    pub fn at_rest(&self) -> bool {
        self.twist.iter().chain(&self.qd).all(|v| v.abs() < 1e-4)
    }

    fn stop_motion(&mut self) {
        self.twist_target = [0.0; 3];
        self.q_target = self.q;
        self.hand_cmd = Gripper::Hold;
    }

    fn enter(&mut self, mode: NodeMode) {
        if mode == self.mode {
            return;
        }
        if mode != NodeMode::Active {
            self.stop_motion();
        }
        if mode == NodeMode::TimedOut {
            self.stats.timeouts += 1;
        }
        self.mode = mode;
        self.announce = true;
    }

    fn send(&mut self, seq: u8, message: Message) {
        let ok = encode::<L::Frame>(&Packet { seq, message })
            .ok()
            .is_some_and(|f| self.link.transmit(&f).is_ok());
        if !ok {
            self.stats.tx_errors += 1;
        }
    }

    fn raise(&mut self, code: FaultCode, detail: u16) {
        if code.latched() {
            self.fault = Some(code);
            self.estop_sources |= estop_source::FAULT;
            self.enter(NodeMode::Fault);
        }
        let seq = self.fault_seq.advance();
        self.send(seq, Message::Fault { code, detail });
        self.stats.faults_sent += 1;
    }

    fn heartbeat_ok(&self, now: Instant) -> bool {
        self.last_heartbeat.is_some_and(|t| now.saturating_since(t) <= HEARTBEAT_TIMEOUT)
    }

    fn handle(&mut self, now: Instant, frame: &L::Frame) {
        let packet = match self.rx.accept(frame) {
            Ok(a) => a.packet,
            Err(e) => {
                let command_id = match e {
                    ProtocolError::WrongDlc { id, .. } | ProtocolError::OutOfRange { id, .. } => {
                        spec(id).filter(|s| s.to_robot()).map(|s| s.id)
                    }
                    _ => None,
                };
                if matches!(e, ProtocolError::Stale { id, .. } if spec(id).is_some_and(|s| s.to_robot()))
                {
                    self.stats.rejected += 1;
                }
                if let Some(id) = command_id {
                    self.stats.rejected += 1;
                    self.raise(FaultCode::MalformedCommand, id);
                }
                return;
            }
        };
        let latched = matches!(self.mode, NodeMode::EStop | NodeMode::Fault);
        match packet.message {
            Message::CtrlHeartbeat { version, .. } => {
                if version != VERSION {
                    self.raise(FaultCode::VersionMismatch, u16::from(version));
                } else {
                    self.last_heartbeat = Some(now);
                    if self.mode == NodeMode::Boot {
                        self.enter(NodeMode::Ready);
                    }
                }
            }
            Message::TwistCmd { twist } if !latched && self.heartbeat_ok(now) => {
                self.stats.commands += 1;
                self.last_twist_cmd = Some(now);
                self.enter(NodeMode::Active);
                self.twist_target = twist.to_array();
            }
            Message::ArmCmdA { lift, flex, roll } => {
                self.arm_a = Some((packet.seq, [lift.0, flex.0, roll.0]));
            }
            Message::ArmCmdB { wrist_flex, wrist_roll } if !latched => {
                let pair = self.arm_a.take().filter(|(seq, _)| *seq == packet.seq);
                if let Some((_, [lift, flex, roll])) =
                    pair.filter(|_| self.mode == NodeMode::Active)
                {
                    self.stats.commands += 1;
                    self.last_arm_cmd = Some(now);
                    self.q_target = [lift, flex, roll, wrist_flex.0, wrist_roll.0];
                }
            }
            Message::GripperCmd { command } if self.mode == NodeMode::Active => {
                self.stats.commands += 1;
                self.hand_cmd = command;
            }
            Message::EStopCmd { action: EStopAction::Engage } => {
                self.estop_sources |= estop_source::CONTROLLER;
                self.enter(NodeMode::EStop);
            }
            Message::EStopCmd { action: EStopAction::Reset } if !self.button => {
                self.estop_sources = 0;
                self.fault = None;
                self.last_twist_cmd = None;
                self.enter(NodeMode::Ready);
            }
            _ => {}
        }
    }

    fn supervise(&mut self, now: Instant) {
        if self.button {
            self.estop_sources |= estop_source::BUTTON;
            self.enter(NodeMode::EStop);
        }
        if self.mode == NodeMode::Active {
            let cmd_late =
                self.last_twist_cmd.is_none_or(|t| now.saturating_since(t) > COMMAND_TIMEOUT);
            if cmd_late {
                self.enter(NodeMode::TimedOut);
                self.raise(FaultCode::CommandTimeout, 0);
            } else if !self.heartbeat_ok(now) {
                self.enter(NodeMode::TimedOut);
                self.raise(FaultCode::HeartbeatLost, 0);
            }
        }
        if self.mode == NodeMode::Active
            && self.last_arm_cmd.is_some_and(|t| now.saturating_since(t) > COMMAND_TIMEOUT)
        {
            self.last_arm_cmd = None;
            self.q_target = self.q;
        }
    }

    fn integrate(&mut self, dt: f32) {
        let accel = self.limits.base_accel;
        for ((v, &want), a) in self.twist.iter_mut().zip(&self.twist_target).zip(accel) {
            let dv = a * dt;
            *v = want.max(*v - dv).min(*v + dv);
        }
        let [vx, vy, wz] = self.twist;
        let th = wz * dt;
        let (s, c) = libm::sincosf(th);
        let (a, b) = if th.abs() < 1e-4 {
            (dt * (1.0 - th * th / 6.0), dt * th * 0.5)
        } else {
            (s / wz, (1.0 - c) / wz)
        };
        let (dx, dy) = (a * vx - b * vy, b * vx + a * vy);
        let (sy, cy) = libm::sincosf(self.yaw);
        self.x += cy * dx - sy * dy;
        self.y += sy * dx + cy * dy;
        self.yaw = wrap_angle(self.yaw + th);
        let vmax = self.limits.joint_velocity.to_array();
        for (((q, qd), &target), vmax) in
            self.q.iter_mut().zip(self.qd.iter_mut()).zip(&self.q_target).zip(vmax)
        {
            let v = ((target - *q) / ARM_TAU).max(-vmax).min(vmax);
            // Never overshoot the target within a substep.
            let step = (v * dt).max(-(target - *q).abs()).min((target - *q).abs());
            *q += step;
            *qd = if dt > 0.0 { step / dt } else { 0.0 };
        }
        let hand_target = match self.hand_cmd {
            Gripper::Hold => self.hand,
            Gripper::Open => self.limits.hand_upper.0,
            Gripper::Close => self.limits.hand_lower.0,
        };
        let step = (hand_target - self.hand).max(-HAND_SPEED * dt).min(HAND_SPEED * dt);
        self.hand += step;
        self.hand_vel = if dt > 0.0 { step / dt } else { 0.0 };
    }

    fn advance_model(&mut self, now: Instant) {
        let Some(mut t) = self.t else {
            self.t = Some(now);
            return;
        };
        // Bounded: at most one second of model time per step.
        let mut budget = 120u32;
        while t < now && budget > 0 {
            let dt = now.saturating_since(t).min(SUBSTEP);
            self.integrate(dt.as_secs_f32());
            t += dt;
            budget -= 1;
        }
        self.t = Some(now);
    }

    fn publish_sample(&mut self) {
        let seq = self.state_seq.advance();
        let clamp = |v: f32, lim: f32| v.max(-lim).min(lim);
        let o = [
            Message::OdomXy { x: Metres(clamp(self.x, 838.0)), y: Metres(clamp(self.y, 838.0)) },
            Message::OdomYaw { yaw: Radians(clamp(self.yaw, YAW_MAX)) },
            Message::OdomTwist {
                twist: Twist {
                    vx: MetresPerSecond(clamp(self.twist[0], 1.0)),
                    vy: MetresPerSecond(clamp(self.twist[1], 1.0)),
                    wz: RadiansPerSecond(clamp(self.twist[2], 2.0)),
                },
            },
        ];
        let [l, f, r, wf, wr] = self.q;
        let [dl, df, dr, dwf, dwr] = self.qd;
        let j = [
            Message::JointPosA { lift: Metres(l), flex: Radians(f), roll: Radians(r) },
            Message::JointPosB {
                wrist_flex: Radians(wf),
                wrist_roll: Radians(wr),
                hand: Radians(self.hand),
            },
            Message::JointVelA {
                lift: MetresPerSecond(dl),
                flex: RadiansPerSecond(df),
                roll: RadiansPerSecond(dr),
            },
            Message::JointVelB {
                wrist_flex: RadiansPerSecond(dwf),
                wrist_roll: RadiansPerSecond(dwr),
                hand: RadiansPerSecond(self.hand_vel),
            },
        ];
        for m in o.into_iter().chain(j) {
            self.send(seq, m);
        }
        self.stats.samples += 1;
    }

    fn publish_status(&mut self) {
        let seq = self.status_seq.advance();
        let rejected = self.stats.rejected.min(255) as u8;
        self.send(
            seq,
            Message::RobotStatus { version: VERSION, mode: self.mode, fault: self.fault, rejected },
        );
        let seq = self.estop_seq.advance();
        let engaged = self.mode == NodeMode::EStop || self.estop_sources & 3 != 0;
        self.send(seq, Message::EStopState { engaged, sources: self.estop_sources });
    }

    /// Runs the node up to `now` (see the module docs).
    pub fn step(&mut self, now: Instant) {
        for _ in 0..64 {
            match self.link.receive() {
                Ok(f) => self.handle(now, &f),
                Err(e) => match L::classify(&e) {
                    LinkFault::NoFrame => break,
                    LinkFault::ErrorFrame(_) => self.stats.rx_errors += 1,
                    _ => {
                        self.stats.rx_errors += 1;
                        break;
                    }
                },
            }
        }
        self.supervise(now);
        self.advance_model(now);
        let due = |next: Option<Instant>| next.is_none_or(|t| now >= t);
        if due(self.next_state) {
            self.publish_sample();
            let mut next = self.next_state.unwrap_or(now) + STATE_PERIOD;
            if next <= now {
                next = now + STATE_PERIOD; // behind by a whole period: skip, stay periodic
            }
            self.next_state = Some(next);
        }
        if due(self.next_status) {
            self.announce = false;
            self.publish_status();
            let mut next = self.next_status.unwrap_or(now) + HEARTBEAT_PERIOD;
            if next <= now {
                next = now + HEARTBEAT_PERIOD;
            }
            self.next_status = Some(next);
        } else if self.announce {
            self.announce = false;
            self.publish_status();
        }
    }
}
