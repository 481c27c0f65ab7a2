//! [`Session`]: a controller run by the operator's station over CAN, one tick at a time.
//!
//! The operator's frames ([`crate::operator`]) decide each tick: an episode starts on a Start
//! frame (the policy's memory and the episode frame are reset at that tick), β is the operator's
//! while fresh and the configured default otherwise, and the policy runs only while an episode
//! runs and a fresh goal is in force. Otherwise the tick still services the robot and sends the
//! safety layer's stop at once ([`Cycle::hold`]: not the last setpoint until the command
//! timeout), so the robot never moves without a running episode and a fresh goal.
//!
//! ```text
//! Start? ─▶ reset episode frame ─▶ goal fresh and episode running? ─yes─▶ Cycle::tick(policy(frame, β))
//!                                                                  └─no──▶ Cycle::sense + Cycle::hold
//! ```
//!
//! An operator reset (`EPISODE_CMD` Reset) sends the robot `ESTOP_CMD` Reset at once and clears
//! the safety layer's latched stop (an e-stop, a fault, a link fault such as a receive-queue
//! overrun) as soon as the robot reports its e-stop released, trying each tick for
//! [`RESET_WINDOW`]. A controller that restarted (a fault reset on the MCU) counts from 0
//! again, and the robot refuses such counters as stale until the [`RESYNC_AFTER`]-th one in a
//! row behind its last; so while the robot, reporting after a reset went out, still says its
//! e-stop is engaged by nothing but a controller's request, the session sends the reset again,
//! up to [`RESYNC_AFTER`] times. A stop its button or a fault of its own engaged gets no repeat:
//! a robot that still reports its e-stop engaged after the window (its button is pressed) keeps
//! the stop latched until the next reset; releasing the button later clears nothing. The reset
//! also ends the episode, so nothing moves before the operator's next Start.
//!
//! It also sets the controller state the heartbeat reports: `Starting` until the policy first
//! runs (or a stop latches), then `Running`, or `SafeStop` on a tick that stopped the robot. An
//! episode start that comes while no goal is fresh is kept until the policy's first tick, so
//! the policy's memory is reset for every episode.
//!
//! The host tests (`hal/tests/sim_loop.rs`) and the firmware (`firmware/src/bin/hal-loop.rs`)
//! run this same code.

use crate::can::{CanLink, HsrCan};
use crate::cycle::{Cycle, Sensed, TickInput};
use crate::protocol::seq::RESYNC_AFTER;
use crate::protocol::{CtrlState, RESET_WINDOW, estop_source};
use crate::safety::Verdict;
use crate::types::Odometry;
use crate::units::Instant;
use ramm_core::control::{Command, SensorFrame};
use ramm_core::obs::Task;

/// What one [`Session::tick`] did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SessionReport {
    /// What the sensors gave.
    pub sensed: Sensed,
    /// The policy's command (`None`: the policy did not run this tick).
    pub command: Option<Command>,
    /// What was sent.
    pub verdict: Verdict,
    /// The β in force (the operator's, or the default).
    pub beta: f32,
    /// This tick took an episode start from the operator.
    pub started: bool,
    /// No episode was running or no fresh goal was in force: the session held the robot.
    pub waiting: bool,
    /// An operator reset cleared the safety layer's latched stop before this tick.
    pub cleared: bool,
}

impl SessionReport {
    /// Why the controller stops, as [`CTRL_TELEMETRY`](crate::protocol::CTRL_TELEMETRY) reports
    /// it (0: it does not).
    pub fn stop_code(&self) -> u8 {
        use crate::protocol::stop_reason;
        match self.verdict.stop {
            Some(crate::safety::StopReason::Controller) if self.waiting => stop_reason::OPERATOR,
            Some(r) => stop_reason::code(r),
            None => 0,
        }
    }
}

/// A [`Cycle`] whose episodes, goal and β come from the operator (see the module docs).
#[derive(Clone, Debug)]
pub struct Session {
    cycle: Cycle,
    task: Task,
    /// The base's pose in the episode frame, as last measured.
    odom: Odometry,
    /// The policy has run since the start.
    ran: bool,
    /// An episode start taken from the operator that the policy has not seen yet (the start
    /// came while no goal was fresh): the policy's first tick gets it.
    start_pending: bool,
    /// An operator reset in progress: the session tries to clear the safety layer's latches
    /// each tick, waiting for the robot to report its e-stop released.
    reset: Option<ResetAttempt>,
}

/// An operator reset in progress.
#[derive(Clone, Copy, Debug)]
struct ResetAttempt {
    /// The end of its window.
    until: Instant,
    /// How many more times it may send `ESTOP_CMD` Reset again.
    resends: u8,
    /// The robot's `ESTOP_STATE` count taken the tick after the last `ESTOP_CMD` Reset went out
    /// (`None` until then): a report counted after it answered that reset.
    reports: Option<u32>,
}

impl ResetAttempt {
    /// While the robot still reports its e-stop engaged, it may have refused the reset as a
    /// stale counter (a controller restarted after a fault counts from 0 again, and the robot
    /// follows it only at the [`RESYNC_AFTER`]-th frame behind its last). Sends `ESTOP_CMD`
    /// Reset again, at most [`RESYNC_AFTER`] times (one more than the robot needs, for one lost
    /// on the bus), each only after the robot has reported its e-stop since the tick after the
    /// previous one (so the report answers it) and only while neither its button nor a fault
    /// of its own holds it: those take an operator's new reset, never a repeated one.
    fn resend<L: CanLink>(&mut self, now: Instant, robot: &mut HsrCan<L>, engaged: bool) {
        let reports = robot.estop_reports();
        let Some(since) = self.reports else {
            self.reports = Some(reports);
            return;
        };
        let held = robot.robot_estop_sources() & (estop_source::BUTTON | estop_source::FAULT);
        if engaged && held == 0 && reports != since && self.resends > 0 {
            // A transmit error here is the link's, which the tick's own sensing reports.
            let _ = robot.reset_robot(now);
            self.resends -= 1;
            self.reports = None;
        }
    }
}

impl Session {
    /// A session running `task` through `cycle`.
    pub fn new(cycle: Cycle, task: Task) -> Self {
        Self {
            cycle,
            task,
            odom: Odometry::default(),
            ran: false,
            start_pending: false,
            reset: None,
        }
    }

    /// The cycle (its safety layer and counters).
    pub fn cycle(&self) -> &Cycle {
        &self.cycle
    }

    /// The cycle, mutably (an operator reset of the safety layer).
    pub fn cycle_mut(&mut self) -> &mut Cycle {
        &mut self.cycle
    }

    /// One tick at `now`: `policy` gets the sensor frame and the β in force when it runs.
    /// A robot without an [`Operator`](crate::operator::Operator) never runs the policy.
    pub fn tick<L, P>(
        &mut self,
        now: Instant,
        robot: &mut HsrCan<L>,
        depth: &[f32],
        depth_stamp: Instant,
        policy: P,
    ) -> SessionReport
    where
        L: CanLink,
        P: FnOnce(&SensorFrame<'_>, f32) -> Command,
    {
        let (started, reset, beta, task) = match robot.operator_mut() {
            Some(op) => {
                let started = op.take_start();
                if started {
                    self.odom = Odometry::default();
                }
                let reset = op.take_reset();
                let beta = op.beta(now);
                (started, reset, beta, op.task_input(now, self.task, &self.odom))
            }
            None => (false, false, 0.0, None),
        };
        if reset {
            // A transmit error here is the link's, which the tick's own sensing reports.
            let _ = robot.reset_robot(now);
            self.reset = Some(ResetAttempt {
                until: now + RESET_WINDOW,
                resends: RESYNC_AFTER,
                reports: None,
            });
        }
        let mut cleared = false;
        if let Some(attempt) = self.reset.as_mut() {
            // The robot's e-stop as last reported (an unknown state counts as engaged).
            let engaged = crate::device::EStop::engaged(robot).unwrap_or(true);
            let was = self.cycle.safety().latched().is_some();
            let still = self.cycle.safety_mut().reset(engaged);
            cleared = was && !still;
            if !still || now >= attempt.until {
                self.reset = None;
            } else if !reset {
                attempt.resend(now, robot, engaged);
            }
        }
        if started {
            self.cycle.start_episode();
            self.start_pending = true;
        }
        let waiting = task.is_none();
        let (sensed, command, verdict) = match task {
            Some(task) => {
                let episode_start = core::mem::take(&mut self.start_pending);
                let input = TickInput { task, depth, depth_stamp, episode_start };
                let r = self.cycle.tick(now, robot, &input, |f| policy(f, beta));
                (r.sensed, r.command, r.verdict)
            }
            None => {
                let sensed = self.cycle.sense(now, robot);
                let verdict = self.cycle.hold(now, robot, sensed.joints.as_ref());
                (sensed, None, verdict)
            }
        };
        if let Some(o) = sensed.odom {
            self.odom = o.value;
        }
        // The state the heartbeat and telemetry report from the next poll on.
        self.ran |= command.is_some();
        let latched = self.cycle.safety().latched().is_some();
        robot.set_ctrl_state(match (self.ran, verdict.stop) {
            (false, _) if !latched => CtrlState::Starting,
            (_, None) => CtrlState::Running,
            (_, Some(_)) => CtrlState::SafeStop,
        });
        SessionReport { sensed, command, verdict, beta, started, waiting, cleared }
    }
}
