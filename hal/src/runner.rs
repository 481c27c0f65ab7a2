//! The std real-time runner: a drift-free periodic loop on absolute deadlines.
//!
//! [`Runner::run`] sleeps until each deadline of a [`Schedule`] (the grid `start + k·period`),
//! runs the [`Periodic`] task, and applies the schedule's overrun rule (skip the missed ticks
//! and count them). It asks for `SCHED_FIFO` and memory locking first ([`crate::rt`]) and
//! reports what it got, and gives the thread its old scheduling back when it ends (threads a
//! `SCHED_FIFO` thread spawns inherit `SCHED_FIFO`: spawn helpers before `run`, or from
//! another thread). It stops when the task returns [`ControlFlow::Break`], after
//! `max_ticks`, or when the [`StopHandle`] is triggered (e.g. from a signal handler or another
//! thread) — then it calls [`Periodic::shutdown`] once, where the task sends its safe stop.
//!
//! Time comes from a [`Clock`] + [`Sleeper`]: [`StdTime`] on the machine, the
//! [`ManualClock`]-based [`ManualTime`] in tests.

use crate::cycle::{Cycle, Sensed};
use crate::device::{
    ArmDrive, BaseDrive, Clock, EStop, GripperDrive, JointSensor, OdometrySensor, Poll,
};
use crate::rt::{self, RtRequest, RtStatus};
use crate::schedule::{ManualClock, Schedule};
use crate::units::{Duration, Instant, PERIOD};
use core::ops::ControlFlow;
use ramm_core::action::Setpoint;
use std::format;
use std::string::String;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::vec::Vec;

/// Sleeps until a deadline on its clock.
pub trait Sleeper {
    /// Returns at `deadline` or later.
    fn sleep_until(&mut self, deadline: Instant);
}

/// The machine's monotonic clock (`std::time::Instant`, CLOCK_MONOTONIC on Linux), in µs since
/// construction, with a sleeper that recomputes the remaining time from the absolute deadline.
#[derive(Clone, Copy, Debug)]
pub struct StdTime {
    origin: std::time::Instant,
}

impl Default for StdTime {
    fn default() -> Self {
        Self::new()
    }
}

impl StdTime {
    /// Time zero is now.
    pub fn new() -> Self {
        Self { origin: std::time::Instant::now() }
    }
}

impl Clock for StdTime {
    fn now(&mut self) -> Instant {
        Instant::from_micros(self.origin.elapsed().as_micros() as u64)
    }
}

impl Sleeper for StdTime {
    fn sleep_until(&mut self, deadline: Instant) {
        let target = self.origin + std::time::Duration::from_micros(deadline.as_micros());
        let now = std::time::Instant::now();
        if target > now {
            std::thread::sleep(target - now);
        }
    }
}

/// Manual time for tests: sleeping jumps the clock to the deadline plus a chosen lateness.
#[derive(Debug)]
pub struct ManualTime<'a> {
    /// The clock.
    pub clock: &'a ManualClock,
    /// Added to every wake-up.
    pub lateness: Duration,
}

impl Clock for ManualTime<'_> {
    fn now(&mut self) -> Instant {
        self.clock.get()
    }
}

impl Sleeper for ManualTime<'_> {
    fn sleep_until(&mut self, deadline: Instant) {
        self.clock.set(deadline + self.lateness);
    }
}

/// What a tick is told.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TickInfo {
    /// Ticks run before this one.
    pub index: u64,
    /// This tick's deadline.
    pub deadline: Instant,
    /// When the loop woke up.
    pub now: Instant,
    /// `now − deadline`.
    pub lateness: Duration,
    /// Deadlines skipped so far.
    pub skipped: u64,
}

/// A periodic task.
pub trait Periodic {
    /// One tick.
    fn tick(&mut self, info: &TickInfo) -> ControlFlow<()>;
    /// Called once when the loop ends, whatever ended it.
    fn shutdown(&mut self, now: Instant);
}

/// Stops a running [`Runner`] from elsewhere.
#[derive(Clone, Debug, Default)]
pub struct StopHandle(Arc<AtomicBool>);

impl StopHandle {
    /// Asks the loop to stop after the current tick.
    pub fn stop(&self) {
        self.0.store(true, Ordering::Release);
    }
    /// Whether a stop was asked for.
    pub fn is_stopped(&self) -> bool {
        self.0.load(Ordering::Acquire)
    }
}

/// Tunables of the runner.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RunnerConfig {
    /// Period.
    pub period: Duration,
    /// Stop after this many ticks.
    pub max_ticks: Option<u64>,
    /// Real-time scheduling to ask for.
    pub realtime: RtRequest,
}

impl Default for RunnerConfig {
    /// 30 Hz, unbounded, `SCHED_FIFO` 80 and memory locking requested.
    fn default() -> Self {
        Self {
            period: PERIOD,
            max_ticks: None,
            realtime: RtRequest { fifo_priority: Some(80), lock_memory: true },
        }
    }
}

/// Why the loop ended ([`StopCause::Requested`] also covers SIGINT/SIGTERM after
/// [`rt::stop_on_signals`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StopCause {
    /// The task returned `Break`.
    Task,
    /// `max_ticks` reached.
    MaxTicks,
    /// The [`StopHandle`].
    Requested,
}

/// Wake-up lateness samples and their summary.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Lateness {
    samples: Vec<u64>,
}

/// Upper edges (µs) of the histogram buckets of [`Lateness::histogram`].
pub const BUCKETS_US: [u64; 12] =
    [10, 20, 50, 100, 200, 500, 1_000, 2_000, 5_000, 10_000, 33_333, u64::MAX];

impl Lateness {
    /// Adds one sample.
    pub fn push(&mut self, d: Duration) {
        self.samples.push(d.as_micros());
    }
    /// Samples.
    pub fn len(&self) -> usize {
        self.samples.len()
    }
    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.samples.is_empty()
    }
    /// The `q`-quantile (nearest rank), in µs; 0 without samples.
    pub fn quantile(&self, q: f64) -> u64 {
        let mut s = self.samples.clone();
        s.sort_unstable();
        if s.is_empty() {
            return 0;
        }
        let rank = ((q.clamp(0.0, 1.0) * s.len() as f64).ceil() as usize).clamp(1, s.len());
        s.get(rank - 1).copied().unwrap_or(0)
    }
    /// The largest sample, in µs.
    pub fn max(&self) -> u64 {
        self.samples.iter().copied().max().unwrap_or(0)
    }
    /// Counts per bucket of [`BUCKETS_US`].
    pub fn histogram(&self) -> [u64; BUCKETS_US.len()] {
        let mut h = [0u64; BUCKETS_US.len()];
        for &s in &self.samples {
            if let Some(c) = BUCKETS_US.iter().position(|&edge| s < edge).and_then(|i| h.get_mut(i))
            {
                *c += 1;
            }
        }
        h
    }
    /// The histogram as text, one bucket per line with a bar.
    pub fn render(&self) -> String {
        let h = self.histogram();
        let top = h.iter().copied().max().unwrap_or(1).max(1);
        let mut out = String::new();
        let mut lo = 0u64;
        for (edge, n) in BUCKETS_US.iter().zip(h) {
            let label = if *edge == u64::MAX {
                format!("≥{lo} µs")
            } else {
                format!("{lo}–{edge} µs")
            };
            let bar = "#".repeat(((n * 50).div_ceil(top)) as usize);
            out.push_str(&format!("{label:>16} {n:>6} {bar}\n"));
            lo = *edge;
        }
        out
    }
}

/// What a run did.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RunReport {
    /// Ticks run.
    pub ticks: u64,
    /// Deadlines skipped by the overrun rule.
    pub skipped: u64,
    /// Wake-up lateness of every tick.
    pub lateness: Lateness,
    /// What real-time setup was achieved.
    pub rt: RtStatus,
    /// Why it ended.
    pub stopped_by: StopCause,
}

/// The periodic loop.
#[derive(Debug)]
pub struct Runner<T> {
    time: T,
    cfg: RunnerConfig,
    stop: StopHandle,
    watchdog: Option<crate::watchdog::Kicker>,
}

impl<T: Clock + Sleeper> Runner<T> {
    /// A runner on `time` with `cfg`.
    pub fn new(time: T, cfg: RunnerConfig) -> Self {
        Self { time, cfg, stop: StopHandle::default(), watchdog: None }
    }

    /// Kicks `kicker` after every finished tick (a [`crate::watchdog::spawn`]ed watchdog on
    /// the same clock stops the robot when the ticks stop).
    pub fn with_watchdog(mut self, kicker: crate::watchdog::Kicker) -> Self {
        self.watchdog = Some(kicker);
        self
    }

    /// A handle that stops the loop.
    pub fn stop_handle(&self) -> StopHandle {
        self.stop.clone()
    }

    /// Runs `task` until it ends (see the module docs); the first deadline is now.
    pub fn run<P: Periodic>(&mut self, task: &mut P) -> RunReport {
        let rt = rt::apply(&self.cfg.realtime);
        let mut schedule = Schedule::new(self.cfg.period);
        schedule.start(self.time.now());
        let mut lateness = Lateness::default();
        let stopped_by = loop {
            if self.stop.is_stopped() || rt::signalled() {
                break StopCause::Requested;
            }
            if self.cfg.max_ticks.is_some_and(|m| schedule.ticks() >= m) {
                break StopCause::MaxTicks;
            }
            let Some(deadline) = schedule.deadline() else { break StopCause::Task };
            self.time.sleep_until(deadline);
            let now = self.time.now();
            let Some(due) = schedule.wake(now) else { continue };
            lateness.push(due.lateness);
            let info = TickInfo {
                index: due.index,
                deadline: due.deadline,
                now,
                lateness: due.lateness,
                skipped: schedule.skipped(),
            };
            let flow = task.tick(&info);
            let done = self.time.now();
            if let Some(k) = &self.watchdog {
                k.kick(done);
            }
            schedule.finish(done);
            if flow.is_break() {
                break StopCause::Task;
            }
        };
        task.shutdown(self.time.now());
        if self.cfg.realtime.lock_memory {
            rt::unlock_memory();
        }
        rt::restore(&rt);
        RunReport { ticks: schedule.ticks(), skipped: schedule.skipped(), lateness, rt, stopped_by }
    }
}

/// The control loop as a [`Periodic`] task: each tick senses through [`Cycle::sense`], asks
/// `controller` for a setpoint, and sends it through [`Cycle::actuate`]; the shutdown latches
/// [`Safety::shut_down`](crate::safety::Safety::shut_down) and sends one last safe stop, so the
/// robot is left standing still with its arm held.
#[derive(Debug)]
pub struct ControlTask<R, F> {
    /// The robot.
    pub robot: R,
    /// Sense → safety → actuate.
    pub cycle: Cycle,
    /// Decides the setpoint of a tick (`None`: none this tick).
    pub controller: F,
    /// Ticks run.
    pub ticks: u64,
    /// Ticks whose output was a safe stop.
    pub stopped_ticks: u64,
}

impl<R, F> ControlTask<R, F>
where
    R: Poll + JointSensor + OdometrySensor + EStop + BaseDrive + ArmDrive + GripperDrive,
    F: FnMut(&TickInfo, &Sensed) -> ControlFlow<(), Option<Setpoint>>,
{
    /// A task driving `robot` through `cycle` with `controller`; the controller returns
    /// `Break` to end the loop.
    pub fn new(robot: R, cycle: Cycle, controller: F) -> Self {
        Self { robot, cycle, controller, ticks: 0, stopped_ticks: 0 }
    }
}

impl<R, F> Periodic for ControlTask<R, F>
where
    R: Poll + JointSensor + OdometrySensor + EStop + BaseDrive + ArmDrive + GripperDrive,
    F: FnMut(&TickInfo, &Sensed) -> ControlFlow<(), Option<Setpoint>>,
{
    fn tick(&mut self, info: &TickInfo) -> ControlFlow<()> {
        self.ticks += 1;
        let sensed = self.cycle.sense(info.now, &mut self.robot);
        let command = (self.controller)(info, &sensed)?;
        let v =
            self.cycle.actuate(info.now, &mut self.robot, command.as_ref(), sensed.joints.as_ref());
        self.stopped_ticks += u64::from(v.stop.is_some());
        ControlFlow::Continue(())
    }

    fn shutdown(&mut self, now: Instant) {
        self.cycle.safety_mut().shut_down();
        let sensed = self.cycle.sense(now, &mut self.robot);
        self.cycle.actuate(now, &mut self.robot, None, sensed.joints.as_ref());
    }
}
