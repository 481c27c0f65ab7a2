//! [`Cycle`]: one control tick through the HAL — sense, decide, gate, actuate — generic over
//! the device traits. The generic user of [`crate::device`].
//!
//! ```text
//! poll ─▶ e-stop? ─▶ joint state + odometry ─▶ RobotState ─▶ policy (ControlLoop::tick) ─▶ Safety::gate ─▶ twist, arm, gripper
//!   └──────── errors reported to Safety (a latching one stops this very tick) ─────────┘
//! ```
//!
//! Odometry is re-based to the episode's start pose ([`Cycle::start_episode`]), as the
//! core's observation layout expects; the end-effector pose comes from
//! [`kinematics::ee_pose`](crate::kinematics::ee_pose).

use crate::device::{ArmDrive, BaseDrive, EStop, GripperDrive, JointSensor, OdometrySensor, Poll};
use crate::error::{Error, ErrorKind};
use crate::safety::{Safety, SafetyConfig, Verdict};
use crate::types::{JointState, Odometry, Stamped, robot_state};
use crate::units::Instant;
use ramm_core::action::Setpoint;
use ramm_core::control::{Command, Mode, SensorFrame};
use ramm_core::obs::{RobotState, TaskInput};

/// What [`Cycle::sense`] found.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sensed {
    /// The latest joint state.
    pub joints: Option<Stamped<JointState>>,
    /// The latest odometry, in the episode frame.
    pub odom: Option<Stamped<Odometry>>,
    /// The core's robot state, when both are known; stamped with the older of the two.
    pub robot: Option<Stamped<RobotState>>,
    /// Whether the robot reports its e-stop engaged.
    pub estop: bool,
}

/// Counters of a [`Cycle`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct CycleStats {
    /// Ticks.
    pub ticks: u64,
    /// Errors from `poll`.
    pub poll_errors: u64,
    /// Errors reading sensors.
    pub sensor_errors: u64,
    /// Errors sending commands.
    pub actuator_errors: u64,
    /// Ticks without a robot state (no policy step was possible).
    pub no_state: u64,
    /// The kind of the last error.
    pub last_error: Option<ErrorKind>,
}

/// The per-tick inputs beside the robot.
#[derive(Clone, Copy, Debug)]
pub struct TickInput<'a> {
    /// The operator's task input.
    pub task: TaskInput,
    /// The latest depth frame.
    pub depth: &'a [f32],
    /// When it was captured.
    pub depth_stamp: Instant,
    /// First tick of an episode.
    pub episode_start: bool,
}

/// What a tick did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TickReport {
    /// What the sensors gave.
    pub sensed: Sensed,
    /// The policy's command (`None` when no robot state was available).
    pub command: Option<Command>,
    /// What was sent.
    pub verdict: Verdict,
}

/// Sense → safety → actuate, one tick at a time.
#[derive(Clone, Debug)]
pub struct Cycle {
    safety: Safety,
    origin: Option<Odometry>,
    rebase: bool,
    stats: CycleStats,
}

impl Cycle {
    /// A cycle with a fresh safety layer of `cfg`; the first odometry is the episode origin.
    pub const fn new(cfg: SafetyConfig) -> Self {
        Self {
            safety: Safety::new(cfg),
            origin: None,
            rebase: true,
            stats: CycleStats {
                ticks: 0,
                poll_errors: 0,
                sensor_errors: 0,
                actuator_errors: 0,
                no_state: 0,
                last_error: None,
            },
        }
    }

    /// The safety layer.
    pub fn safety(&self) -> &Safety {
        &self.safety
    }
    /// The safety layer, mutably (reset, e-stop).
    pub fn safety_mut(&mut self) -> &mut Safety {
        &mut self.safety
    }
    /// Counters.
    pub fn stats(&self) -> &CycleStats {
        &self.stats
    }
    /// The next odometry sample becomes the episode's origin.
    pub fn start_episode(&mut self) {
        self.rebase = true;
    }

    fn report(&mut self, kind: ErrorKind) {
        self.stats.last_error = Some(kind);
        self.safety.report(kind);
    }

    /// Services the robot and reads its state; every error goes to the safety layer.
    pub fn sense<R>(&mut self, now: Instant, robot: &mut R) -> Sensed
    where
        R: Poll + JointSensor + OdometrySensor + EStop,
    {
        if let Err(e) = robot.poll(now) {
            self.stats.poll_errors += 1;
            self.report(e.kind());
        }
        let estop = match robot.engaged() {
            Ok(e) => e,
            Err(e) => {
                self.stats.sensor_errors += 1;
                self.report(e.kind());
                false
            }
        };
        if estop {
            self.safety.engage_estop();
        }
        let joints = robot.joint_state().unwrap_or_else(|e| {
            self.stats.sensor_errors += 1;
            self.report(e.kind());
            None
        });
        let raw_odom = robot.odometry().unwrap_or_else(|e| {
            self.stats.sensor_errors += 1;
            self.report(e.kind());
            None
        });
        if let Some(o) = raw_odom.filter(|_| self.rebase) {
            self.origin = Some(o.value);
            self.rebase = false;
        }
        let odom = raw_odom.map(|o| {
            let origin = self.origin.unwrap_or_default();
            Stamped::new(o.stamp, o.value.relative_to(&origin))
        });
        let robot = match (joints, odom) {
            (Some(j), Some(o)) => {
                Some(Stamped::new(j.stamp.min(o.stamp), robot_state(&j.value, &o.value)))
            }
            _ => None,
        };
        Sensed { joints, odom, robot, estop }
    }

    /// Gates `command` through the safety layer and sends the result.
    pub fn actuate<R>(
        &mut self,
        now: Instant,
        robot: &mut R,
        command: Option<&Setpoint>,
        measured: Option<&Stamped<JointState>>,
    ) -> Verdict
    where
        R: BaseDrive + ArmDrive + GripperDrive,
    {
        let verdict = self.safety.gate(now, command, measured);
        self.send(now, robot, verdict)
    }

    /// Like [`Cycle::actuate`] for a `ramm-core` [`Command`]: a policy command is gated, the
    /// core's safe command ([`Mode::Safe`]) becomes the HAL's own safe stop
    /// ([`Safety::hold`](crate::safety::Safety::hold)).
    pub fn actuate_command<R>(
        &mut self,
        now: Instant,
        robot: &mut R,
        command: Option<&Command>,
        measured: Option<&Stamped<JointState>>,
    ) -> Verdict
    where
        R: BaseDrive + ArmDrive + GripperDrive,
    {
        match command {
            Some(c) if matches!(c.mode, Mode::Safe(_)) => self.hold(now, robot, measured),
            c => self.actuate(now, robot, c.map(|c| &c.setpoint), measured),
        }
    }

    /// Sends the safety layer's stop at once: zero twist, the arm held where it is measured
    /// ([`Safety::hold`](crate::safety::Safety::hold)). For a controller that decides not to
    /// move (its safe command; no episode or goal), unlike [`Cycle::actuate`] with no command,
    /// which keeps the last setpoint until the command timeout.
    pub fn hold<R>(
        &mut self,
        now: Instant,
        robot: &mut R,
        measured: Option<&Stamped<JointState>>,
    ) -> Verdict
    where
        R: BaseDrive + ArmDrive + GripperDrive,
    {
        let verdict = self.safety.hold(now, measured);
        self.send(now, robot, verdict)
    }

    fn send<R>(&mut self, now: Instant, robot: &mut R, verdict: Verdict) -> Verdict
    where
        R: BaseDrive + ArmDrive + GripperDrive,
    {
        let mut failed = None;
        if let Err(e) = robot.set_twist(now, &verdict.twist) {
            failed = Some(e.kind());
        }
        if let Some(Err(e)) = verdict.arm.map(|arm| robot.set_arm_targets(now, &arm)) {
            failed = failed.or(Some(e.kind()));
        }
        if let Err(e) = robot.set_gripper(now, verdict.gripper) {
            failed = failed.or(Some(e.kind()));
        }
        if let Some(kind) = failed {
            self.stats.actuator_errors += 1;
            self.report(kind);
        }
        verdict
    }

    /// One whole tick: [`Cycle::sense`], then `policy` on the sensor frame (skipped when no
    /// robot state is known), then [`Cycle::actuate_command`].
    pub fn tick<R, P>(
        &mut self,
        now: Instant,
        robot: &mut R,
        input: &TickInput<'_>,
        policy: P,
    ) -> TickReport
    where
        R: Poll + JointSensor + OdometrySensor + EStop + BaseDrive + ArmDrive + GripperDrive,
        P: FnOnce(&SensorFrame<'_>) -> Command,
    {
        self.stats.ticks += 1;
        if input.episode_start {
            self.rebase = true;
        }
        let sensed = self.sense(now, robot);
        let command = sensed.robot.map(|r| {
            policy(&SensorFrame {
                proprio_stamp: r.stamp,
                robot: r.value,
                task: input.task,
                depth_stamp: input.depth_stamp,
                depth: input.depth,
                episode_start: input.episode_start,
            })
        });
        if command.is_none() {
            self.stats.no_state += 1;
        }
        let verdict = self.actuate_command(now, robot, command.as_ref(), sensed.joints.as_ref());
        TickReport { sensed, command, verdict }
    }
}
