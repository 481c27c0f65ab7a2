//! The safety layer every command passes through on its way to a backend. Pure and no_std.
//!
//! [`Safety::gate`] turns the controller's setpoint (or its absence) into what is sent. Rules,
//! in priority order:
//!
//! | condition | output | until |
//! |---|---|---|
//! | e-stop (robot reports it, [`Safety::engage_estop`], an [`ErrorKind::EStop`] report) | safe stop, **latched** | [`Safety::reset`] with the e-stop released |
//! | a reported error whose kind [latches](ErrorKind::latches) (bus-off, robot fault, unknown) | safe stop, **latched** | [`Safety::reset`] |
//! | [`Safety::shut_down`] (the control loop ends) | safe stop, **latched** | [`Safety::reset`] |
//! | no joint state yet, or one older than `state_timeout` (or stamped in the future) | safe stop | a fresh state |
//! | no setpoint for longer than `command_timeout` | safe stop | the next setpoint |
//! | a setpoint with NaN/∞ | safe stop this tick | the next valid setpoint |
//! | a missing setpoint within `command_timeout` | the previous output again | — |
//! | the controller's own safe command ([`Safety::hold`]) | safe stop | the next setpoint |
//! | otherwise | the setpoint, limited (below) | — |
//!
//! A report takes effect at the next `gate`, which [`Cycle`](crate::cycle::Cycle) calls in the
//! same tick: **a fault observed in a tick already stops that tick's command**.
//!
//! **Safe stop**: zero twist; arm targets held at the joint positions measured when the stop
//! began (or the last targets sent, or none at all if neither is known — the robot then holds by
//! its own command timeout); gripper held.
//!
//! **Limits** on a normal output, each counted in [`SafetyStats`]: twist clamped to the HSR's
//! command speeds and rate-limited to its accelerations against the previous output (slowing
//! toward zero is never limited); arm targets clamped to the joint limits, to within
//! `arm_lead` of the measured positions, and rate-limited to the joint velocity limits against
//! the previous targets (5 % tolerance, so the core's own identical limits never trigger it).
//! After a stop, outputs ramp up again from rest and from the hold position.

use crate::error::ErrorKind;
use crate::limits::{HSR, HsrLimits};
use crate::types::{ArmPose, JointState, Stamped, Twist};
use crate::units::{Duration, Instant, PERIOD};
use ramm_core::action::{Gripper, Setpoint};
use ramm_core::obs::ARM_JOINTS;

/// Tunables of the safety layer.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SafetyConfig {
    /// The envelope.
    pub limits: HsrLimits,
    /// Longest gap between setpoints before a safe stop.
    pub command_timeout: Duration,
    /// Oldest joint state a command may be based on.
    pub state_timeout: Duration,
    /// Control period (caps the `dt` of the rate limits after a gap).
    pub period: Duration,
}

impl SafetyConfig {
    /// The HSR at 30 Hz: 100 ms command and state timeouts (three periods, the protocol's
    /// [`COMMAND_TIMEOUT`](crate::protocol::COMMAND_TIMEOUT)).
    pub const HSR: SafetyConfig = SafetyConfig {
        limits: HSR,
        command_timeout: crate::protocol::COMMAND_TIMEOUT,
        state_timeout: Duration::from_millis(100),
        period: PERIOD,
    };
}

/// Why the output is a safe stop.
#[non_exhaustive]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StopReason {
    /// A latched e-stop.
    EStop,
    /// A latched fault of this kind.
    Fault(ErrorKind),
    /// No joint state has arrived.
    NoState,
    /// The joint state is too old.
    StaleState,
    /// The joint state holds a NaN or infinite position: no limit can be computed from it
    /// (NaN drops out of `min`/`max`), so nothing moves until a finite state arrives, and the
    /// arm is held at the last targets, never at the reading.
    InvalidState,
    /// No setpoint for longer than the command timeout (or none ever).
    CommandTimeout,
    /// The setpoint had a NaN or infinite value.
    InvalidCommand,
    /// The control loop is shutting down (latched).
    Shutdown,
    /// The controller asked for its safe command (`ramm-core`'s `Mode::Safe`: stale or
    /// invalid sensor data); the HAL holds where the robot is.
    Controller,
}

/// What to send this tick.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Verdict {
    /// Base twist.
    pub twist: Twist,
    /// Arm targets (`None`: send none).
    pub arm: Option<ArmPose>,
    /// Gripper.
    pub gripper: Gripper,
    /// Set when this is a safe stop.
    pub stop: Option<StopReason>,
    /// Whether a limit changed the setpoint.
    pub limited: bool,
}

impl Verdict {
    /// Whether the base is commanded to stand still.
    pub fn base_stopped(&self) -> bool {
        self.twist.is_zero()
    }
}

/// Counters of [`Safety`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SafetyStats {
    /// Calls of [`Safety::gate`].
    pub gated: u64,
    /// Safe-stop outputs.
    pub safe_ticks: u64,
    /// Outputs changed by a limit.
    pub limited: u64,
    /// Twist components clamped to the speed limits.
    pub speed_clamps: u64,
    /// Twist components rate-limited.
    pub accel_clamps: u64,
    /// Arm targets clamped to the joint limits.
    pub position_clamps: u64,
    /// Arm targets clamped to the lead limit.
    pub lead_clamps: u64,
    /// Arm targets rate-limited.
    pub rate_clamps: u64,
    /// Setpoints with NaN/∞.
    pub invalid_commands: u64,
    /// Ticks stopped for a command timeout.
    pub command_timeouts: u64,
    /// Ticks stopped for a missing or stale state.
    pub stale_states: u64,
    /// Joint states with a non-finite position.
    pub invalid_states: u64,
    /// Errors reported.
    pub reports: u64,
    /// Transitions into a latched e-stop.
    pub estops: u64,
    /// Transitions into a latched fault.
    pub faults: u64,
}

/// The safety layer.
#[derive(Clone, Debug)]
pub struct Safety {
    cfg: SafetyConfig,
    estop: bool,
    fault: Option<ErrorKind>,
    shutdown: bool,
    last_command: Option<Instant>,
    prev: Option<(Instant, Twist, Option<ArmPose>, Gripper)>,
    hold: Option<ArmPose>,
    stopped: bool,
    stats: SafetyStats,
}

fn clamp(x: f32, lo: f32, hi: f32) -> f32 {
    x.max(lo).min(hi)
}

/// Whether every measured joint position is finite.
fn finite(m: &Stamped<JointState>) -> bool {
    m.value.position.to_array().iter().all(|v| v.is_finite())
}

impl Safety {
    /// A layer with `cfg`, nothing latched.
    pub const fn new(cfg: SafetyConfig) -> Self {
        Self {
            cfg,
            estop: false,
            fault: None,
            shutdown: false,
            last_command: None,
            prev: None,
            hold: None,
            stopped: true,
            stats: SafetyStats {
                gated: 0,
                safe_ticks: 0,
                limited: 0,
                speed_clamps: 0,
                accel_clamps: 0,
                position_clamps: 0,
                lead_clamps: 0,
                rate_clamps: 0,
                invalid_commands: 0,
                command_timeouts: 0,
                stale_states: 0,
                invalid_states: 0,
                reports: 0,
                estops: 0,
                faults: 0,
            },
        }
    }

    /// The configuration.
    pub const fn config(&self) -> &SafetyConfig {
        &self.cfg
    }
    /// Counters.
    pub const fn stats(&self) -> &SafetyStats {
        &self.stats
    }
    /// What is latched, if anything.
    pub fn latched(&self) -> Option<StopReason> {
        if self.estop {
            Some(StopReason::EStop)
        } else if self.shutdown {
            Some(StopReason::Shutdown)
        } else {
            self.fault.map(StopReason::Fault)
        }
    }

    /// Latches the e-stop.
    pub fn engage_estop(&mut self) {
        if !self.estop {
            self.stats.estops += 1;
        }
        self.estop = true;
    }

    /// Latches a safe stop for the end of the control loop (cleared by [`Safety::reset`]).
    pub fn shut_down(&mut self) {
        self.shutdown = true;
    }

    /// Reports a device error; e-stops and [latching](ErrorKind::latches) kinds latch a safe
    /// stop, the others are only counted.
    pub fn report(&mut self, kind: ErrorKind) {
        self.stats.reports += 1;
        if kind == ErrorKind::EStop {
            self.engage_estop();
        } else if kind.latches() && self.fault.is_none() {
            self.stats.faults += 1;
            self.fault = Some(kind);
        }
    }

    /// Clears the latches — unless the e-stop input is still engaged. Returns whether
    /// anything is latched afterwards.
    pub fn reset(&mut self, estop_input_engaged: bool) -> bool {
        if !estop_input_engaged {
            self.estop = false;
            self.fault = None;
            self.shutdown = false;
        }
        self.latched().is_some()
    }

    /// `measured` if it is from the past and no older than the state timeout.
    fn timely<'a>(
        &self,
        now: Instant,
        measured: Option<&'a Stamped<JointState>>,
    ) -> Option<&'a Stamped<JointState>> {
        measured
            .filter(|m| m.stamp <= now && now.saturating_since(m.stamp) <= self.cfg.state_timeout)
    }

    /// The pose a stop holds: the one already held, else the measured one, else the last
    /// target — within the joint limits, so that it can always be sent (a reading a little
    /// outside them, such as a lift of −0.04 m, is inside the sensor's margin but not in the
    /// command's encodable range).
    fn hold_at(&mut self, measured: Option<&Stamped<JointState>>) -> Option<ArmPose> {
        let pose = self
            .hold
            .or(measured.map(|m| m.value.position))
            .or(self.prev.and_then(|(_, _, arm, _)| arm))?;
        let (lo, hi) =
            (self.cfg.limits.joint_lower.to_array(), self.cfg.limits.joint_upper.to_array());
        let q = pose.to_array();
        let mut held = q;
        for (h, (l, u)) in held.iter_mut().zip(lo.into_iter().zip(hi)) {
            *h = clamp(*h, l, u);
        }
        if held != q {
            self.stats.position_clamps += 1;
        }
        Some(ArmPose::from_array(held))
    }

    fn stop(
        &mut self,
        now: Instant,
        reason: StopReason,
        fresh: Option<&Stamped<JointState>>,
    ) -> Verdict {
        if !self.stopped || self.hold.is_none() {
            self.hold = self.hold_at(fresh);
        }
        self.stopped = true;
        self.stats.safe_ticks += 1;
        self.prev = Some((now, Twist::ZERO, self.hold, Gripper::Hold));
        Verdict {
            twist: Twist::ZERO,
            arm: self.hold,
            gripper: Gripper::Hold,
            stop: Some(reason),
            limited: false,
        }
    }

    /// A safe stop the controller asked for: zero twist, the arm held where it is measured
    /// (not wherever the controller's own safe command put the targets), gripper held. The
    /// controller is alive, so this also counts as a command for the command timeout.
    pub fn hold(&mut self, now: Instant, measured: Option<&Stamped<JointState>>) -> Verdict {
        self.stats.gated += 1;
        self.last_command = Some(now);
        let fresh = self.timely(now, measured).filter(|m| finite(m));
        let reason = self.latched().unwrap_or(StopReason::Controller);
        self.stop(now, reason, fresh)
    }

    /// What to send at `now` for the setpoint `command` (`None`: the controller produced
    /// none this tick), given the latest joint state.
    pub fn gate(
        &mut self,
        now: Instant,
        command: Option<&Setpoint>,
        measured: Option<&Stamped<JointState>>,
    ) -> Verdict {
        self.stats.gated += 1;
        let timely = self.timely(now, measured);
        let fresh = timely.filter(|m| finite(m));
        if let Some(reason) = self.latched() {
            return self.stop(now, reason, fresh);
        }
        let Some(state) = fresh else {
            let reason = match (measured, timely) {
                (Some(_), Some(_)) => {
                    self.stats.invalid_states += 1;
                    StopReason::InvalidState
                }
                (Some(_), None) => {
                    self.stats.stale_states += 1;
                    StopReason::StaleState
                }
                (None, _) => {
                    self.stats.stale_states += 1;
                    StopReason::NoState
                }
            };
            return self.stop(now, reason, None);
        };
        let command = match command {
            Some(c) => {
                let finite = c.base_twist.iter().chain(&c.arm_targets).all(|v| v.is_finite());
                if !finite {
                    self.stats.invalid_commands += 1;
                    return self.stop(now, StopReason::InvalidCommand, fresh);
                }
                self.last_command = Some(now);
                *c
            }
            None => {
                let recent = self
                    .last_command
                    .is_some_and(|t| now.saturating_since(t) <= self.cfg.command_timeout);
                match self.prev {
                    Some((_, twist, arm, gripper)) if recent && !self.stopped => {
                        self.prev = Some((now, twist, arm, gripper));
                        return Verdict { twist, arm, gripper, stop: None, limited: false };
                    }
                    _ => {
                        self.stats.command_timeouts += 1;
                        return self.stop(now, StopReason::CommandTimeout, fresh);
                    }
                }
            }
        };
        let dt = self
            .prev
            .map_or(self.cfg.period, |(t, ..)| now.saturating_since(t))
            .min(self.cfg.period.saturating_mul(2))
            .as_secs_f32();
        let l = &self.cfg.limits;
        let mut limited = false;

        // Base twist.
        let prev_twist = self.prev.map_or([0.0; 3], |(_, t, ..)| t.to_array());
        let speed = l.base_speed.to_array();
        let mut twist = [0.0f32; 3];
        let base = twist
            .iter_mut()
            .zip(command.base_twist)
            .zip(prev_twist)
            .zip(speed.into_iter().zip(l.base_accel));
        for (((out, want), prev), (vmax, accel)) in base {
            let mut v = clamp(want, -vmax, vmax);
            if v != want {
                self.stats.speed_clamps += 1;
                limited = true;
            }
            let slowing = v * prev >= 0.0 && v.abs() <= prev.abs();
            if !slowing {
                let step = accel * dt * 1.05 + 1e-6;
                let r = clamp(v, prev - step, prev + step);
                if r != v {
                    self.stats.accel_clamps += 1;
                    limited = true;
                }
                v = r;
            }
            *out = v;
        }

        // Arm targets.
        let q = state.value.position.to_array();
        let prev_targets = self.prev.and_then(|(_, _, arm, _)| arm).map_or(q, |a| a.to_array());
        let bounds = l.joint_lower.to_array().into_iter().zip(l.joint_upper.to_array());
        let rates = l.joint_velocity.to_array().into_iter().zip(l.arm_lead.to_array());
        let mut targets = [0.0f32; ARM_JOINTS];
        let arm = targets
            .iter_mut()
            .zip(command.arm_targets)
            .zip(q.into_iter().zip(prev_targets))
            .zip(bounds.zip(rates));
        for (((out, want), (q, prev)), ((lo, hi), (vel, lead))) in arm {
            let mut v = clamp(want, lo, hi);
            if v != want {
                self.stats.position_clamps += 1;
                limited = true;
            }
            let led = clamp(v, q - lead, q + lead);
            if led != v {
                self.stats.lead_clamps += 1;
                limited = true;
            }
            v = led;
            let step = vel * dt * 1.05 + 1e-6;
            let r = clamp(v, prev - step, prev + step);
            if r != v {
                self.stats.rate_clamps += 1;
                limited = true;
            }
            *out = clamp(r, lo, hi);
        }
        if limited {
            self.stats.limited += 1;
        }
        self.stopped = false;
        self.hold = None;
        let twist = Twist::from_array(twist);
        let arm = Some(ArmPose::from_array(targets));
        self.prev = Some((now, twist, arm, command.gripper));
        Verdict { twist, arm, gripper: command.gripper, stop: None, limited }
    }
}
