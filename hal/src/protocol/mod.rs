//! The ramm CAN protocol, version [`VERSION`]: the link between the onboard controller and the
//! HSR's drive/arm interface.
//!
//! The HSR publishes no CAN protocol, so ramm defines this one (`docs/can-protocol.md` is the
//! prose specification, `hal/ramm.dbc` the machine-readable one; a test checks that both agree
//! with the tables here). Summary:
//!
//! - classic CAN 2.0A: 11-bit identifiers only, data frames only, 500 kbit/s recommended;
//! - every frame starts with an 8-bit rolling **sequence counter** (byte 0), then its signals in
//!   **little-endian** two's complement, scaled by a fixed factor; the DLC is exact;
//! - controller → robot at 30 Hz: [`TWIST_CMD`], [`ARM_CMD_A`] + [`ARM_CMD_B`] (paired by their
//!   sequence counter), [`GRIPPER_CMD`]; at 10 Hz [`CTRL_HEARTBEAT`] (carries [`VERSION`]);
//!   [`ESTOP_CMD`] on demand;
//! - robot → controller at 30 Hz: one **sample** of seven frames sharing one sequence counter
//!   ([`ODOM_XY`], [`ODOM_YAW`], [`ODOM_TWIST`], [`JOINT_POS_A`], [`JOINT_POS_B`],
//!   [`JOINT_VEL_A`], [`JOINT_VEL_B`]); at 10 Hz and on change [`ROBOT_STATUS`] and
//!   [`ESTOP_STATE`]; [`FAULT`] on each fault;
//! - the robot stops the base and holds the arm when no valid twist command arrived for
//!   [`COMMAND_TIMEOUT`] (100 ms, three periods) or no heartbeat for [`HEARTBEAT_TIMEOUT`];
//!   e-stops and faults latch on the robot until an [`EStopAction::Reset`].
//!
//! [`codec`] packs and unpacks frames over any [`embedded_can::Frame`]; [`seq`] tracks
//! sequence counters and rejects stale frames.

pub mod codec;
pub mod seq;

pub use codec::{Message, Packet, ProtocolError, Receiver, decode, encode};

use crate::units::Duration;

/// Protocol version carried by [`CTRL_HEARTBEAT`] and [`ROBOT_STATUS`]; a mismatch is a fault.
pub const VERSION: u8 = 1;

/// The robot stops when no valid [`TWIST_CMD`] arrived for this long (three 30 Hz periods).
pub const COMMAND_TIMEOUT: Duration = Duration::from_millis(100);
/// Period of [`CTRL_HEARTBEAT`], [`ROBOT_STATUS`] and [`ESTOP_STATE`].
pub const HEARTBEAT_PERIOD: Duration = Duration::from_millis(100);
/// The robot stops when no [`CTRL_HEARTBEAT`] arrived for this long.
pub const HEARTBEAT_TIMEOUT: Duration = Duration::from_millis(500);
/// Period of the robot's state samples (30 Hz).
pub const STATE_PERIOD: Duration = crate::units::PERIOD;

/// Who sends a message.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Sender {
    /// The onboard controller running ramm.
    Controller,
    /// The robot's drive/arm interface.
    Robot,
}

/// The on-wire width of a signal.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Width {
    /// Unsigned 8-bit.
    U8,
    /// Unsigned 16-bit little-endian.
    U16,
    /// Signed 16-bit little-endian.
    I16,
    /// Signed 24-bit little-endian.
    I24,
}

impl Width {
    /// Bytes on the wire.
    pub const fn bytes(self) -> usize {
        match self {
            Width::U8 => 1,
            Width::U16 | Width::I16 => 2,
            Width::I24 => 3,
        }
    }
    /// Whether the value is two's complement.
    pub const fn signed(self) -> bool {
        matches!(self, Width::I16 | Width::I24)
    }
}

/// One signal of a message: `physical = raw · factor`, `raw ∈ [raw_min, raw_max]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Signal {
    /// Name (as in the DBC file).
    pub name: &'static str,
    /// First byte in the payload (byte 0 is the sequence counter).
    pub byte: usize,
    /// On-wire width.
    pub width: Width,
    /// Scale: physical units per bit.
    pub factor: f64,
    /// Smallest valid raw value.
    pub raw_min: i32,
    /// Largest valid raw value.
    pub raw_max: i32,
    /// Physical unit (empty for enumerations and counts).
    pub unit: &'static str,
}

impl Signal {
    const fn new(
        name: &'static str,
        byte: usize,
        width: Width,
        factor: f64,
        raw: (i32, i32),
        unit: &'static str,
    ) -> Self {
        Self { name, byte, width, factor, raw_min: raw.0, raw_max: raw.1, unit }
    }
    /// Smallest valid physical value.
    pub fn min(&self) -> f64 {
        self.raw_min as f64 * self.factor
    }
    /// Largest valid physical value.
    pub fn max(&self) -> f64 {
        self.raw_max as f64 * self.factor
    }
}

/// One message: identifier, exact DLC, sender, period and signals (after the sequence byte).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MessageSpec {
    /// 11-bit identifier.
    pub id: u16,
    /// Name (as in the DBC file).
    pub name: &'static str,
    /// Exact data length.
    pub dlc: usize,
    /// Sender.
    pub sender: Sender,
    /// Nominal period; `None` for event messages.
    pub period: Option<Duration>,
    /// Signals after the sequence counter.
    pub signals: &'static [Signal],
}

use Width::{I16, I24, U8, U16};

const M: f64 = 0.001;
const FINE: f64 = 0.0001;
const ANGLE: f64 = 0.0002;
const CMD: Option<Duration> = Some(STATE_PERIOD);
const SLOW: Option<Duration> = Some(HEARTBEAT_PERIOD);

/// Controller → robot: engage the e-stop or reset the robot's latched e-stop and faults.
pub const ESTOP_CMD: MessageSpec = MessageSpec {
    id: 0x010,
    name: "ESTOP_CMD",
    dlc: 2,
    sender: Sender::Controller,
    period: None,
    signals: &[Signal::new("action", 1, U8, 1.0, (1, 2), "")],
};
/// Robot → controller: e-stop state and what engaged it.
pub const ESTOP_STATE: MessageSpec = MessageSpec {
    id: 0x011,
    name: "ESTOP_STATE",
    dlc: 3,
    sender: Sender::Robot,
    period: SLOW,
    signals: &[
        Signal::new("engaged", 1, U8, 1.0, (0, 1), ""),
        Signal::new("sources", 2, U8, 1.0, (0, 7), ""),
    ],
};
/// Robot → controller: a fault occurred.
pub const FAULT: MessageSpec = MessageSpec {
    id: 0x020,
    name: "FAULT",
    dlc: 4,
    sender: Sender::Robot,
    period: None,
    signals: &[
        Signal::new("code", 1, U8, 1.0, (1, 6), ""),
        Signal::new("detail", 2, U16, 1.0, (0, 65535), ""),
    ],
};
/// Controller → robot: base body twist.
pub const TWIST_CMD: MessageSpec = MessageSpec {
    id: 0x100,
    name: "TWIST_CMD",
    dlc: 7,
    sender: Sender::Controller,
    period: CMD,
    signals: &[
        Signal::new("vx", 1, I16, M, (-500, 500), "m/s"),
        Signal::new("vy", 3, I16, M, (-500, 500), "m/s"),
        Signal::new("wz", 5, I16, M, (-1800, 1800), "rad/s"),
    ],
};
/// Controller → robot: arm targets, first half (applied with the [`ARM_CMD_B`] of the same
/// sequence counter).
pub const ARM_CMD_A: MessageSpec = MessageSpec {
    id: 0x101,
    name: "ARM_CMD_A",
    dlc: 7,
    sender: Sender::Controller,
    period: CMD,
    signals: &[
        Signal::new("lift", 1, I16, FINE, (0, 6900), "m"),
        Signal::new("flex", 3, I16, ANGLE, (-13100, 0), "rad"),
        Signal::new("roll", 5, I16, ANGLE, (-10450, 19200), "rad"),
    ],
};
/// Controller → robot: arm targets, second half.
pub const ARM_CMD_B: MessageSpec = MessageSpec {
    id: 0x102,
    name: "ARM_CMD_B",
    dlc: 5,
    sender: Sender::Controller,
    period: CMD,
    signals: &[
        Signal::new("wrist_flex", 1, I16, ANGLE, (-9600, 6100), "rad"),
        Signal::new("wrist_roll", 3, I16, ANGLE, (-9600, 18350), "rad"),
    ],
};
/// Controller → robot: gripper hold / open / close.
pub const GRIPPER_CMD: MessageSpec = MessageSpec {
    id: 0x103,
    name: "GRIPPER_CMD",
    dlc: 2,
    sender: Sender::Controller,
    period: CMD,
    signals: &[Signal::new("command", 1, U8, 1.0, (0, 2), "")],
};
/// Controller → robot: liveness and protocol version.
pub const CTRL_HEARTBEAT: MessageSpec = MessageSpec {
    id: 0x180,
    name: "CTRL_HEARTBEAT",
    dlc: 3,
    sender: Sender::Controller,
    period: SLOW,
    signals: &[
        Signal::new("version", 1, U8, 1.0, (0, 255), ""),
        Signal::new("state", 2, U8, 1.0, (0, 2), ""),
    ],
};
/// Robot → controller: odometry position.
pub const ODOM_XY: MessageSpec = MessageSpec {
    id: 0x200,
    name: "ODOM_XY",
    dlc: 7,
    sender: Sender::Robot,
    period: CMD,
    signals: &[
        Signal::new("x", 1, I24, FINE, (-8_388_607, 8_388_607), "m"),
        Signal::new("y", 4, I24, FINE, (-8_388_607, 8_388_607), "m"),
    ],
};
/// Robot → controller: odometry heading.
pub const ODOM_YAW: MessageSpec = MessageSpec {
    id: 0x201,
    name: "ODOM_YAW",
    dlc: 3,
    sender: Sender::Robot,
    period: CMD,
    signals: &[Signal::new("yaw", 1, I16, FINE, (-31416, 31416), "rad")],
};
/// Robot → controller: measured body twist.
pub const ODOM_TWIST: MessageSpec = MessageSpec {
    id: 0x202,
    name: "ODOM_TWIST",
    dlc: 7,
    sender: Sender::Robot,
    period: CMD,
    signals: &[
        Signal::new("vx", 1, I16, M, (-1000, 1000), "m/s"),
        Signal::new("vy", 3, I16, M, (-1000, 1000), "m/s"),
        Signal::new("wz", 5, I16, M, (-2000, 2000), "rad/s"),
    ],
};
/// Robot → controller: joint positions, first half (joint limits ± 0.1).
pub const JOINT_POS_A: MessageSpec = MessageSpec {
    id: 0x210,
    name: "JOINT_POS_A",
    dlc: 7,
    sender: Sender::Robot,
    period: CMD,
    signals: &[
        Signal::new("lift", 1, I16, FINE, (-500, 7400), "m"),
        Signal::new("flex", 3, I16, ANGLE, (-13600, 500), "rad"),
        Signal::new("roll", 5, I16, ANGLE, (-10950, 19700), "rad"),
    ],
};
/// Robot → controller: joint positions, second half, and the hand motor.
pub const JOINT_POS_B: MessageSpec = MessageSpec {
    id: 0x211,
    name: "JOINT_POS_B",
    dlc: 7,
    sender: Sender::Robot,
    period: CMD,
    signals: &[
        Signal::new("wrist_flex", 1, I16, ANGLE, (-10100, 6600), "rad"),
        Signal::new("wrist_roll", 3, I16, ANGLE, (-10100, 18850), "rad"),
        Signal::new("hand", 5, I16, ANGLE, (-4490, 6700), "rad"),
    ],
};
/// Robot → controller: joint velocities, first half.
pub const JOINT_VEL_A: MessageSpec = MessageSpec {
    id: 0x212,
    name: "JOINT_VEL_A",
    dlc: 7,
    sender: Sender::Robot,
    period: CMD,
    signals: &[
        Signal::new("lift_vel", 1, I16, M, (-1000, 1000), "m/s"),
        Signal::new("flex_vel", 3, I16, M, (-5000, 5000), "rad/s"),
        Signal::new("roll_vel", 5, I16, M, (-5000, 5000), "rad/s"),
    ],
};
/// Robot → controller: joint velocities, second half, and the hand motor.
pub const JOINT_VEL_B: MessageSpec = MessageSpec {
    id: 0x213,
    name: "JOINT_VEL_B",
    dlc: 7,
    sender: Sender::Robot,
    period: CMD,
    signals: &[
        Signal::new("wrist_flex_vel", 1, I16, M, (-5000, 5000), "rad/s"),
        Signal::new("wrist_roll_vel", 3, I16, M, (-5000, 5000), "rad/s"),
        Signal::new("hand_vel", 5, I16, M, (-5000, 5000), "rad/s"),
    ],
};
/// Robot → controller: heartbeat, protocol version, mode, latched fault, rejected commands.
pub const ROBOT_STATUS: MessageSpec = MessageSpec {
    id: 0x280,
    name: "ROBOT_STATUS",
    dlc: 5,
    sender: Sender::Robot,
    period: SLOW,
    signals: &[
        Signal::new("version", 1, U8, 1.0, (0, 255), ""),
        Signal::new("mode", 2, U8, 1.0, (0, 5), ""),
        Signal::new("fault", 3, U8, 1.0, (0, 6), ""),
        Signal::new("rejected", 4, U8, 1.0, (0, 255), ""),
    ],
};

/// Every message, by ascending identifier (arbitration priority).
pub const MESSAGES: [MessageSpec; 16] = [
    ESTOP_CMD,
    ESTOP_STATE,
    FAULT,
    TWIST_CMD,
    ARM_CMD_A,
    ARM_CMD_B,
    GRIPPER_CMD,
    CTRL_HEARTBEAT,
    ODOM_XY,
    ODOM_YAW,
    ODOM_TWIST,
    JOINT_POS_A,
    JOINT_POS_B,
    JOINT_VEL_A,
    JOINT_VEL_B,
    ROBOT_STATUS,
];

/// The index into [`MESSAGES`] of identifier `id`.
pub fn spec_index(id: u16) -> Option<usize> {
    MESSAGES.iter().position(|m| m.id == id)
}

/// The spec of identifier `id`.
pub fn spec(id: u16) -> Option<&'static MessageSpec> {
    MESSAGES.iter().find(|m| m.id == id)
}

/// What an [`ESTOP_CMD`] asks.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum EStopAction {
    /// Engage (latched on the robot).
    Engage = 1,
    /// Reset a latched e-stop and latched faults (only effective with the button released).
    Reset = 2,
}

/// Bits of [`ESTOP_STATE`]'s `sources`.
pub mod estop_source {
    /// The robot's hardware button.
    pub const BUTTON: u8 = 1;
    /// An [`ESTOP_CMD`](super::ESTOP_CMD) from the controller.
    pub const CONTROLLER: u8 = 2;
    /// A robot-side fault.
    pub const FAULT: u8 = 4;
}

/// Fault codes of [`FAULT`] and [`ROBOT_STATUS`] (0 = none).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FaultCode {
    /// No valid [`TWIST_CMD`] for [`COMMAND_TIMEOUT`]: the robot stopped (recovers on the next
    /// valid command).
    CommandTimeout = 1,
    /// No [`CTRL_HEARTBEAT`] for [`HEARTBEAT_TIMEOUT`]: the robot stopped (recovers).
    HeartbeatLost = 2,
    /// The controller's heartbeat carries another protocol version (latched).
    VersionMismatch = 3,
    /// A malformed command frame was rejected (`detail` = the identifier).
    MalformedCommand = 4,
    /// The drive or an arm servo faulted (latched).
    DriveFault = 5,
    /// A joint left its limits (latched).
    LimitExceeded = 6,
}

impl FaultCode {
    /// From the wire value.
    pub const fn from_raw(v: u8) -> Option<Self> {
        Some(match v {
            1 => Self::CommandTimeout,
            2 => Self::HeartbeatLost,
            3 => Self::VersionMismatch,
            4 => Self::MalformedCommand,
            5 => Self::DriveFault,
            6 => Self::LimitExceeded,
            _ => return None,
        })
    }
    /// Whether the robot latches this fault until a reset.
    pub const fn latched(self) -> bool {
        matches!(self, Self::VersionMismatch | Self::DriveFault | Self::LimitExceeded)
    }
}

impl core::fmt::Display for FaultCode {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            Self::CommandTimeout => "command timeout",
            Self::HeartbeatLost => "controller heartbeat lost",
            Self::VersionMismatch => "protocol version mismatch",
            Self::MalformedCommand => "malformed command",
            Self::DriveFault => "drive fault",
            Self::LimitExceeded => "joint limit exceeded",
        })
    }
}

/// The controller's state in [`CTRL_HEARTBEAT`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CtrlState {
    /// Starting; no policy commands yet.
    Starting = 0,
    /// Running the policy.
    Running = 1,
    /// Commanding a safe stop.
    SafeStop = 2,
}

/// The robot's mode in [`ROBOT_STATUS`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum NodeMode {
    /// Booting.
    Boot = 0,
    /// Waiting for a heartbeat of the right version and a first command.
    Ready = 1,
    /// Following commands.
    Active = 2,
    /// Stopped because commands or heartbeats stopped; recovers on the next valid command.
    TimedOut = 3,
    /// E-stop engaged (latched).
    EStop = 4,
    /// Latched fault.
    Fault = 5,
}

impl NodeMode {
    /// From the wire value.
    pub const fn from_raw(v: u8) -> Option<Self> {
        Some(match v {
            0 => Self::Boot,
            1 => Self::Ready,
            2 => Self::Active,
            3 => Self::TimedOut,
            4 => Self::EStop,
            5 => Self::Fault,
            _ => return None,
        })
    }
    /// Whether the robot may move in this mode.
    pub const fn moves(self) -> bool {
        matches!(self, Self::Active)
    }
}
