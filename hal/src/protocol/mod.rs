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
//! - operator → controller: [`RISK_CMD`] (β) and [`GOAL_CMD`] (the goal in the episode frame)
//!   at 10 Hz, [`EPISODE_CMD`] (start, stop) on demand; controller → operator at 10 Hz
//!   [`CTRL_TELEMETRY`] (state, stop reason, overruns, β in force); the robot ignores them;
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
/// Period of the operator's [`RISK_CMD`] and [`GOAL_CMD`].
pub const OPERATOR_PERIOD: Duration = Duration::from_millis(100);
/// The controller drops the operator's β, and its goal, when no valid [`RISK_CMD`] (or
/// [`GOAL_CMD`]) arrived for this long (five periods): β falls back to the controller's
/// configured one, and without a goal the controller stops.
pub const OPERATOR_TIMEOUT: Duration = Duration::from_millis(500);

/// Who sends a message.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Sender {
    /// The onboard controller running ramm.
    Controller,
    /// The robot's drive/arm interface.
    Robot,
    /// The operator's station: what the controller needs at run time (β, the goal, episodes).
    Operator,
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
///
/// The robot reads the controller's messages but [`CTRL_TELEMETRY`] ([`MessageSpec::to_robot`]);
/// the controller reads the robot's and the operator's.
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

impl MessageSpec {
    /// Whether the robot reads it: the controller's commands and heartbeat (not its telemetry,
    /// which is the operator's).
    pub fn to_robot(&self) -> bool {
        self.sender == Sender::Controller && self.id != CTRL_TELEMETRY.id
    }
}

use Width::{I16, I24, U8, U16};

const M: f64 = 0.001;
const FINE: f64 = 0.0001;
const ANGLE: f64 = 0.0002;
const CMD: Option<Duration> = Some(STATE_PERIOD);
const SLOW: Option<Duration> = Some(HEARTBEAT_PERIOD);
const OP: Option<Duration> = Some(OPERATOR_PERIOD);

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
/// Operator → controller: the risk parameter β the policy runs with.
pub const RISK_CMD: MessageSpec = MessageSpec {
    id: 0x120,
    name: "RISK_CMD",
    dlc: 3,
    sender: Sender::Operator,
    period: OP,
    signals: &[Signal::new("beta", 1, I16, FINE, (-10000, 10000), "")],
};
/// Operator → controller: the task's goal point in the episode frame (the odometry frame of the
/// episode's start): the end-effector target (navigation) or the object's target (pick).
pub const GOAL_CMD: MessageSpec = MessageSpec {
    id: 0x121,
    name: "GOAL_CMD",
    dlc: 7,
    sender: Sender::Operator,
    period: OP,
    signals: &[
        Signal::new("x", 1, I16, M, (-20000, 20000), "m"),
        Signal::new("y", 3, I16, M, (-20000, 20000), "m"),
        Signal::new("z", 5, I16, M, (0, 2000), "m"),
    ],
};
/// Operator → controller: start an episode (the policy's memory and the episode frame are
/// reset), stop it (the controller commands its safe stop until the next start), or reset the
/// latched stops of the robot and the controller.
pub const EPISODE_CMD: MessageSpec = MessageSpec {
    id: 0x122,
    name: "EPISODE_CMD",
    dlc: 2,
    sender: Sender::Operator,
    period: None,
    signals: &[Signal::new("action", 1, U8, 1.0, (1, 3), "")],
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

/// Controller → operator: what the controller is doing (its state, why it stops, its overruns,
/// the β in force).
pub const CTRL_TELEMETRY: MessageSpec = MessageSpec {
    id: 0x300,
    name: "CTRL_TELEMETRY",
    dlc: 7,
    sender: Sender::Controller,
    period: SLOW,
    signals: &[
        Signal::new("state", 1, U8, 1.0, (0, 2), ""),
        Signal::new("stop_reason", 2, U8, 1.0, (0, 10), ""),
        Signal::new("overruns", 3, U16, 1.0, (0, 65535), ""),
        Signal::new("beta", 5, I16, FINE, (-10000, 10000), ""),
    ],
};

/// Every message, by ascending identifier (arbitration priority).
pub const MESSAGES: [MessageSpec; 20] = [
    ESTOP_CMD,
    ESTOP_STATE,
    FAULT,
    TWIST_CMD,
    ARM_CMD_A,
    ARM_CMD_B,
    GRIPPER_CMD,
    RISK_CMD,
    GOAL_CMD,
    EPISODE_CMD,
    CTRL_HEARTBEAT,
    ODOM_XY,
    ODOM_YAW,
    ODOM_TWIST,
    JOINT_POS_A,
    JOINT_POS_B,
    JOINT_VEL_A,
    JOINT_VEL_B,
    ROBOT_STATUS,
    CTRL_TELEMETRY,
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

/// What an [`EPISODE_CMD`] asks.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum EpisodeAction {
    /// Start an episode.
    Start = 1,
    /// Stop the episode: the controller commands its safe stop until the next start.
    Stop = 2,
    /// The operator's reset: the controller asks the robot to reset its e-stop and faults
    /// (`ESTOP_CMD` Reset) and clears its own latched stop once the robot's e-stop is released
    /// (within [`RESET_WINDOW`]); the episode state does not change.
    Reset = 3,
}

/// How long after an [`EpisodeAction::Reset`] the controller keeps trying to clear its latched
/// stop, waiting for the robot to report its e-stop released: five state periods of the robot's
/// `ESTOP_STATE` (100 ms).
pub const RESET_WINDOW: Duration = Duration::from_millis(500);

/// Why the controller stops, in [`CTRL_TELEMETRY`] (0: it does not).
pub mod stop_reason {
    use crate::safety::StopReason;

    /// The operator stopped the episode ([`super::EpisodeAction::Stop`]) or none was started.
    pub const OPERATOR: u8 = 10;

    /// The wire value of a safety layer's reason.
    pub const fn code(r: StopReason) -> u8 {
        match r {
            StopReason::EStop => 1,
            StopReason::Fault(_) => 2,
            StopReason::NoState => 3,
            StopReason::StaleState => 4,
            StopReason::InvalidState => 5,
            StopReason::CommandTimeout => 6,
            StopReason::InvalidCommand => 7,
            StopReason::Shutdown => 8,
            StopReason::Controller => 9,
        }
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

impl CtrlState {
    /// From the wire value.
    pub const fn from_raw(v: u8) -> Option<Self> {
        Some(match v {
            0 => Self::Starting,
            1 => Self::Running,
            2 => Self::SafeStop,
            _ => return None,
        })
    }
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
