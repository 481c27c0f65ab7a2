//! The real-time runner on a manual clock: the grid, the overrun rule, stopping and shutdown;
//! one short run on the machine's clock.

use ramm_core::action::{Gripper, Setpoint};
use ramm_hal::cycle::Cycle;
use ramm_hal::mock::MockRobot;
use ramm_hal::rt::{Outcome, RtRequest};
use ramm_hal::runner::{
    ControlTask, ManualTime, Periodic, Runner, RunnerConfig, StdTime, StopCause, TickInfo,
};
use ramm_hal::safety::SafetyConfig;
use ramm_hal::schedule::ManualClock;
use ramm_hal::types::{ArmPose, JointState, Odometry, Stamped, Twist};
use ramm_hal::units::{Duration, Instant, PERIOD};
use std::ops::ControlFlow;

fn cfg(ticks: u64) -> RunnerConfig {
    RunnerConfig { period: PERIOD, max_ticks: Some(ticks), realtime: RtRequest::default() }
}

/// Records every tick; optionally takes `work` of (manual) time on chosen ticks.
struct Recorder<'c> {
    clock: &'c ManualClock,
    ticks: Vec<TickInfo>,
    work: Vec<(u64, Duration)>,
    stop_after: Option<u64>,
    shutdowns: Vec<Instant>,
}

impl<'c> Recorder<'c> {
    fn new(clock: &'c ManualClock) -> Self {
        Self { clock, ticks: vec![], work: vec![], stop_after: None, shutdowns: vec![] }
    }
}

impl Periodic for Recorder<'_> {
    fn tick(&mut self, info: &TickInfo) -> ControlFlow<()> {
        self.ticks.push(*info);
        if let Some(&(_, d)) = self.work.iter().find(|(i, _)| *i == info.index) {
            self.clock.advance(d);
        } else {
            self.clock.advance(Duration::from_micros(2_000));
        }
        if self.stop_after.is_some_and(|n| info.index + 1 >= n) {
            return ControlFlow::Break(());
        }
        ControlFlow::Continue(())
    }
    fn shutdown(&mut self, now: Instant) {
        self.shutdowns.push(now);
    }
}

#[test]
fn deadlines_sit_on_the_grid_whatever_the_lateness() {
    let clock = ManualClock::new(Instant::from_micros(5_000_000));
    let time = ManualTime { clock: &clock, lateness: Duration::from_micros(700) };
    let mut task = Recorder::new(&clock);
    let report = Runner::new(time, cfg(900)).run(&mut task);
    assert_eq!((report.ticks, report.skipped, report.stopped_by), (900, 0, StopCause::MaxTicks));
    for (k, t) in task.ticks.iter().enumerate() {
        assert_eq!(t.deadline.as_micros(), 5_000_000 + k as u64 * 33_333, "tick {k}");
        assert_eq!(t.lateness.as_micros(), 700);
    }
    // 900 ticks span 899 periods exactly: no drift from lateness or work.
    assert_eq!(
        task.ticks[899].deadline.saturating_since(task.ticks[0].deadline).as_micros(),
        899 * 33_333
    );
    assert_eq!(report.lateness.quantile(0.5), 700);
    assert_eq!(task.shutdowns.len(), 1);
}

#[test]
fn an_overrun_skips_the_missed_ticks_and_counts_them() {
    let clock = ManualClock::new(Instant::ZERO);
    let time = ManualTime { clock: &clock, lateness: Duration::ZERO };
    let mut task = Recorder::new(&clock);
    // Tick 5 takes 2.5 periods, tick 9 exactly one period.
    task.work = vec![(5, Duration::from_micros(83_333)), (9, PERIOD)];
    let report = Runner::new(time, cfg(12)).run(&mut task);
    let deadlines: Vec<u64> = task.ticks.iter().map(|t| t.deadline.as_micros() / 33_333).collect();
    // Tick 9 (deadline 11) ends exactly on deadline 12, which is therefore missed.
    assert_eq!(deadlines, [0, 1, 2, 3, 4, 5, 8, 9, 10, 11, 13, 14], "skipped 6, 7 and 12");
    assert_eq!(report.skipped, 3);
    assert_eq!(task.ticks[6].skipped, 2);
    assert!(task.ticks.iter().all(|t| t.lateness == Duration::ZERO), "never run late back to back");
}

#[test]
fn the_task_or_a_stop_handle_ends_the_loop_and_shutdown_runs_once() {
    let clock = ManualClock::new(Instant::ZERO);
    let mut task = Recorder::new(&clock);
    task.stop_after = Some(4);
    let time = ManualTime { clock: &clock, lateness: Duration::ZERO };
    let report = Runner::new(time, cfg(100)).run(&mut task);
    assert_eq!((report.ticks, report.stopped_by), (4, StopCause::Task));
    assert_eq!(task.shutdowns.len(), 1);

    let clock = ManualClock::new(Instant::ZERO);
    let time = ManualTime { clock: &clock, lateness: Duration::ZERO };
    let mut runner = Runner::new(time, cfg(100));
    runner.stop_handle().stop();
    let mut task = Recorder::new(&clock);
    let report = runner.run(&mut task);
    assert_eq!((report.ticks, report.stopped_by), (0, StopCause::Requested));
    assert_eq!(task.shutdowns.len(), 1);
}

/// The control task leaves the robot standing still with its arm held when the loop ends,
/// whatever the controller was doing.
#[test]
fn shutdown_sends_a_safe_stop() {
    let clock = ManualClock::new(Instant::ZERO);
    let time = ManualTime { clock: &clock, lateness: Duration::ZERO };
    let q = [0.3, -1.57, 0.0, 0.0, 0.0];
    let mut robot = MockRobot::new();
    robot.joints = Some(Stamped::new(
        Instant::ZERO,
        JointState { position: ArmPose::from_array(q), ..Default::default() },
    ));
    robot.odom = Some(Stamped::new(Instant::ZERO, Odometry::default()));
    let forward = Setpoint { base_twist: [0.05, 0.0, 0.0], arm_targets: q, gripper: Gripper::Open };
    let mut task =
        ControlTask::new(robot, Cycle::new(SafetyConfig::HSR), |info: &TickInfo, _: &_| {
            if info.index == 20 {
                ControlFlow::Break(())
            } else {
                ControlFlow::Continue(Some(forward))
            }
        });
    // The mock's samples are re-stamped before every tick, like a live robot's.
    struct Fresh<'a, T>(&'a ManualClock, T);
    impl<T: Periodic> Periodic for Fresh<'_, &mut T>
    where
        T: HasMock,
    {
        fn tick(&mut self, info: &TickInfo) -> ControlFlow<()> {
            self.1.refresh(self.0.get());
            self.1.tick(info)
        }
        fn shutdown(&mut self, now: Instant) {
            self.1.refresh(now);
            self.1.shutdown(now)
        }
    }
    trait HasMock {
        fn refresh(&mut self, now: Instant);
    }
    impl<F> HasMock for ControlTask<MockRobot, F> {
        fn refresh(&mut self, now: Instant) {
            if let Some(j) = self.robot.joints.as_mut() {
                j.stamp = now;
            }
            if let Some(o) = self.robot.odom.as_mut() {
                o.stamp = now;
            }
        }
    }
    let report = Runner::new(time, cfg(100)).run(&mut Fresh(&clock, &mut task));
    assert_eq!(report.stopped_by, StopCause::Task);
    let twists = task.robot.twists();
    assert_eq!(twists.len(), 21, "20 ticks + the shutdown");
    assert!(twists[5].vx.get() > 0.0, "it was moving");
    assert_eq!(*twists.last().unwrap(), Twist::ZERO);
    assert_eq!(task.robot.arm_targets().last().unwrap().to_array(), q);
    assert_eq!(task.cycle.safety().latched(), Some(ramm_hal::safety::StopReason::Shutdown));
}

/// On the machine's clock: the deadlines still sit on the grid, and real-time scheduling is
/// requested and reported (applied, or refused without failing).
#[test]
fn a_short_real_time_run() {
    let cfg = RunnerConfig {
        period: PERIOD,
        max_ticks: Some(15),
        realtime: RtRequest { fifo_priority: Some(10), lock_memory: false },
    };
    struct Noop(Vec<TickInfo>);
    impl Periodic for Noop {
        fn tick(&mut self, info: &TickInfo) -> ControlFlow<()> {
            self.0.push(*info);
            ControlFlow::Continue(())
        }
        fn shutdown(&mut self, _: Instant) {}
    }
    let t0 = std::time::Instant::now();
    let mut task = Noop(vec![]);
    let report = std::thread::spawn(move || {
        let r = Runner::new(StdTime::new(), cfg).run(&mut task);
        (r, task)
    })
    .join()
    .unwrap();
    let (report, task) = report;
    let elapsed = t0.elapsed();
    assert_eq!(report.ticks, 15);
    assert!(elapsed >= std::time::Duration::from_micros(14 * 33_333), "{elapsed:?}");
    let first = task.0[0].deadline;
    for (k, t) in task.0.iter().enumerate() {
        assert_eq!(t.deadline.saturating_since(first).as_micros() % 33_333, 0, "tick {k}");
    }
    assert!(matches!(report.rt.fifo, Outcome::Applied | Outcome::Refused(_)), "{}", report.rt);
    eprintln!(
        "real-time run: {}; lateness p50 {} µs, max {} µs",
        report.rt,
        report.lateness.quantile(0.5),
        report.lateness.max()
    );
}

/// On the machine's clock: a watchdog thread stays quiet while the loop ticks, trips once when a
/// tick stalls for longer than its limit — from its own thread, while the loop is still stuck —
/// and re-arms when the ticks resume.
#[test]
fn the_watchdog_trips_once_while_the_loop_is_stuck() {
    use ramm_hal::device::Clock;
    use ramm_hal::watchdog;
    use std::sync::{Arc, Mutex};
    let time = StdTime::new();
    let trips: Arc<Mutex<Vec<Instant>>> = Arc::default();
    let seen = trips.clone();
    let dog =
        watchdog::spawn(time, Duration::from_millis(300), Duration::from_millis(5), move |t| {
            seen.lock().unwrap().push(t)
        })
        .unwrap();
    struct Stalls(Vec<Instant>, StdTime);
    impl Periodic for Stalls {
        fn tick(&mut self, info: &TickInfo) -> ControlFlow<()> {
            if info.index == 10 {
                std::thread::sleep(std::time::Duration::from_millis(1500));
            }
            self.0.push(self.1.now());
            ControlFlow::Continue(())
        }
        fn shutdown(&mut self, _: Instant) {}
    }
    let cfg = RunnerConfig {
        period: PERIOD,
        max_ticks: Some(20),
        realtime: RtRequest { fifo_priority: None, lock_memory: false },
    };
    let mut task = Stalls(vec![], time);
    let kicker = dog.kicker();
    std::thread::spawn(move || {
        Runner::new(time, cfg).with_watchdog(kicker).run(&mut task);
        task
    })
    .join()
    .map(|task| {
        let trips = trips.lock().unwrap().clone();
        assert_eq!(trips.len(), 1, "one trip for one stall: {trips:?}");
        // It came while tick 10 was stuck: after the limit from tick 9's end, before tick 10 ended.
        let (before, after) = (task.0[9], task.0[10]);
        let t = trips[0];
        assert!(t.saturating_since(before) >= Duration::from_millis(300), "{t:?} vs {before:?}");
        assert!(
            t < after,
            "the trip at {t:?} came from its own thread, before the tick ended at {after:?}"
        );
    })
    .unwrap();
    assert_eq!(dog.trips(), 1);
    dog.stop();
}
