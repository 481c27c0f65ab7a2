//! The controller's time base and its periodic schedule. Pure and no_std.
//!
//! Time is microseconds on the controller's monotonic clock: [`Instant`] (since an arbitrary
//! origin) and [`Duration`]. The control loop's inputs are stamped with it, the HAL's devices
//! and runner use it, and the firmware's monotonic timer counts in it.
//!
//! **The schedule.** Deadlines sit on a fixed grid: `start + k·period`. The next deadline always
//! advances by whole periods from the previous one (never from "now"), so wake-up lateness never
//! accumulates into drift.
//!
//! **Overrun rule: skip missed ticks, count them.** When a tick finishes at or after the next
//! deadline, every deadline that has already passed is skipped — not run late, back to back —
//! and counted in [`Schedule::skipped`]; the loop resumes at the first grid point still in the
//! future. A late wake-up by less than a period is not an overrun: that tick runs late (its
//! lateness is reported) and the grid is unchanged. Skipping keeps the commands evenly spaced
//! and the sensor data fresh; catching up would send a burst of commands computed from the
//! same stale state.
//!
//! A [`Schedule`] is driven in one of two ways, with the same rule:
//! - **as the scheduler** ([`Schedule::wake`], [`Schedule::finish`]): it decides when a tick
//!   runs (the HAL's std runner);
//! - **as an observer** ([`Schedule::observe`]): something else decides (RTIC's monotonic, the
//!   simulator, a replay), and the schedule only sees when each tick starts. A tick that starts
//!   a whole period or more after its deadline means the deadlines in between were skipped;
//!   they are counted the same way. The control loop observes its ticks so.

use core::ops::{Add, AddAssign};

/// One 30 Hz control period in microseconds (33 333 µs).
pub const PERIOD_30HZ_US: u64 = 33_333;

/// One 30 Hz control period.
pub const PERIOD_30HZ: Duration = Duration::from_micros(PERIOD_30HZ_US);

/// A point on the controller's monotonic clock, in microseconds since an arbitrary origin.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct Instant(u64);

/// A span of time in microseconds.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct Duration(u64);

impl Instant {
    /// The clock's origin.
    pub const ZERO: Self = Self(0);

    /// `us` microseconds after the origin.
    pub const fn from_micros(us: u64) -> Self {
        Self(us)
    }
    /// Microseconds since the origin (what the control loop's stamps count).
    pub const fn as_micros(self) -> u64 {
        self.0
    }
    /// `self − earlier`, or zero when `earlier` is later.
    pub const fn saturating_since(self, earlier: Instant) -> Duration {
        Duration(self.0.saturating_sub(earlier.0))
    }
    /// `self − earlier`, or `None` when `earlier` is later.
    pub const fn checked_since(self, earlier: Instant) -> Option<Duration> {
        match self.0.checked_sub(earlier.0) {
            Some(d) => Some(Duration(d)),
            None => None,
        }
    }
    /// `self + d`, saturating at the end of time.
    pub const fn saturating_add(self, d: Duration) -> Instant {
        Instant(self.0.saturating_add(d.0))
    }
    /// `self − d`, saturating at the origin.
    pub const fn saturating_sub(self, d: Duration) -> Instant {
        Instant(self.0.saturating_sub(d.0))
    }
}

impl Duration {
    /// No time.
    pub const ZERO: Self = Self(0);
    /// `us` microseconds.
    pub const fn from_micros(us: u64) -> Self {
        Self(us)
    }
    /// `ms` milliseconds.
    pub const fn from_millis(ms: u64) -> Self {
        Self(ms * 1_000)
    }
    /// `s` seconds.
    pub const fn from_secs(s: u64) -> Self {
        Self(s * 1_000_000)
    }
    /// Microseconds.
    pub const fn as_micros(self) -> u64 {
        self.0
    }
    /// Seconds as `f32`.
    pub fn as_secs_f32(self) -> f32 {
        self.0 as f32 * 1e-6
    }
    /// `self · k`, saturating.
    pub const fn saturating_mul(self, k: u64) -> Duration {
        Duration(self.0.saturating_mul(k))
    }
}

impl Add<Duration> for Instant {
    type Output = Instant;
    fn add(self, rhs: Duration) -> Instant {
        self.saturating_add(rhs)
    }
}

impl AddAssign<Duration> for Instant {
    fn add_assign(&mut self, rhs: Duration) {
        *self = *self + rhs;
    }
}

impl Add for Duration {
    type Output = Duration;
    fn add(self, rhs: Duration) -> Duration {
        Duration(self.0.saturating_add(rhs.0))
    }
}

/// The tick to run now.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Due {
    /// Ticks run before this one.
    pub index: u64,
    /// The deadline this tick belongs to.
    pub deadline: Instant,
    /// How late the wake-up was.
    pub lateness: Duration,
}

/// A drift-free periodic schedule with the skip-and-count overrun rule.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Schedule {
    period: Duration,
    next: Option<Instant>,
    ticks: u64,
    skipped: u64,
}

impl Schedule {
    /// A schedule of `period` (at least 1 µs), not started.
    pub const fn new(period: Duration) -> Self {
        let p = if period.as_micros() == 0 { Duration::from_micros(1) } else { period };
        Self { period: p, next: None, ticks: 0, skipped: 0 }
    }

    /// The first deadline is `at`.
    pub fn start(&mut self, at: Instant) {
        self.next = Some(at);
    }

    /// The period.
    pub const fn period(&self) -> Duration {
        self.period
    }
    /// The next deadline (`None` before [`Schedule::start`]).
    pub const fn deadline(&self) -> Option<Instant> {
        self.next
    }
    /// Ticks run.
    pub const fn ticks(&self) -> u64 {
        self.ticks
    }
    /// Deadlines skipped by the overrun rule.
    pub const fn skipped(&self) -> u64 {
        self.skipped
    }

    /// Called on waking at `now`: the tick to run, or `None` when the next deadline has not
    /// come yet (an early wake-up) or the schedule is not started.
    pub fn wake(&mut self, now: Instant) -> Option<Due> {
        let deadline = self.next?;
        if now < deadline {
            return None;
        }
        let due = Due { index: self.ticks, deadline, lateness: now.saturating_since(deadline) };
        self.ticks += 1;
        self.next = Some(deadline + self.period);
        Some(due)
    }

    /// Called when the tick finished at `now`: applies the overrun rule and returns how many
    /// deadlines were skipped.
    pub fn finish(&mut self, now: Instant) -> u64 {
        let Some(next) = self.next else { return 0 };
        if now < next {
            return 0;
        }
        // `period` is at least 1 µs (`new`); dividing by a `NonZeroU64` keeps the division's
        // panic out of the control tick (`scripts/panic-reach.sh`).
        let period = core::num::NonZeroU64::new(self.period.as_micros())
            .unwrap_or(core::num::NonZeroU64::MIN);
        let k = now.saturating_since(next).as_micros() / period + 1;
        self.next = Some(next + self.period.saturating_mul(k));
        self.skipped += k;
        k
    }

    /// Called by an observer when a tick starts at `now` under someone else's schedule: the
    /// first call anchors the grid at `now` (the observer cannot know how late that tick was).
    /// A tick starting a whole period or more after its deadline means the tick before it
    /// finished at or after this one's deadline: [`Schedule::finish`] a period before `now`
    /// skips (and counts) the deadlines it missed. An early or late-by-less-than-a-period tick
    /// keeps the grid. Returns the deadlines skipped.
    pub fn observe(&mut self, now: Instant) -> u64 {
        let missed = match self.next {
            None => {
                self.next = Some(now);
                0
            }
            Some(_) => self.finish(now.saturating_sub(self.period)),
        };
        self.ticks += 1;
        self.next = self.next.map(|d| d + self.period);
        missed
    }

    /// Forgets the grid (the next [`Schedule::observe`] or [`Schedule::start`] starts a new
    /// one); the counts stay.
    pub fn restart(&mut self) {
        self.next = None;
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::panic)]
mod tests {
    use super::*;

    const P: Duration = Duration::from_micros(33_333);

    #[test]
    fn late_wakeups_do_not_drift() {
        let mut s = Schedule::new(P);
        s.start(Instant::ZERO);
        for k in 0..300u64 {
            let d = s.deadline().unwrap();
            assert_eq!(d.as_micros(), k * 33_333, "on the grid");
            let due = s.wake(d + Duration::from_micros(900)).unwrap();
            assert_eq!(due.lateness.as_micros(), 900);
            assert_eq!(s.finish(d + Duration::from_micros(2_000)), 0);
        }
        assert_eq!(s.skipped(), 0);
    }

    #[test]
    fn overruns_skip_whole_periods_and_count_them() {
        let mut s = Schedule::new(P);
        s.start(Instant::ZERO);
        s.wake(Instant::ZERO).unwrap();
        // The tick took 2.5 periods: deadlines 1 and 2 are gone.
        assert_eq!(s.finish(Instant::from_micros(83_000)), 2);
        assert_eq!(s.deadline(), Some(Instant::from_micros(3 * 33_333)));
        assert_eq!(s.wake(Instant::from_micros(90_000)), None, "early wake-ups run nothing");
        let due = s.wake(Instant::from_micros(3 * 33_333)).unwrap();
        assert_eq!((due.index, s.skipped()), (1, 2));
        // Finishing exactly on the next deadline misses it.
        assert_eq!(s.finish(Instant::from_micros(4 * 33_333)), 1);
    }

    /// The observer counts, from the ticks' start times alone, the deadlines the scheduler
    /// skipped: the same overrun rule from either side.
    #[test]
    fn observing_tick_starts_counts_what_the_scheduler_skips() {
        let mut run = Schedule::new(P);
        run.start(Instant::from_micros(1_000));
        let mut seen = Schedule::new(P);
        for k in 0..60u64 {
            let now = run.deadline().unwrap() + Duration::from_micros(100 + k % 5);
            run.wake(now).unwrap();
            let want = run.skipped() - seen.skipped();
            assert_eq!(seen.observe(now), want, "tick {k}");
            // Every seventh tick overruns by one to three periods.
            let took = if k % 7 == 3 { P.saturating_mul(1 + k % 3) } else { Duration::ZERO };
            run.finish(now + took + Duration::from_micros(2_000));
        }
        // The last tick's overrun shows at the next start (as late as the first: the observer's
        // grid is anchored at the first start it saw).
        let now = run.deadline().unwrap() + Duration::from_micros(100);
        run.wake(now).unwrap();
        seen.observe(now);
        assert!(run.skipped() > 10);
        assert_eq!((seen.skipped(), seen.ticks()), (run.skipped(), run.ticks()));
    }

    /// The first observed tick starts the grid; an early or slightly late tick keeps it; a
    /// restart forgets it.
    #[test]
    fn the_observer_keeps_its_grid() {
        let mut s = Schedule::new(P);
        assert_eq!(s.observe(Instant::from_micros(500)), 0);
        assert_eq!(s.deadline(), Some(Instant::from_micros(500 + 33_333)));
        assert_eq!(s.observe(Instant::from_micros(20_000)), 0, "early");
        assert_eq!(s.deadline(), Some(Instant::from_micros(500 + 2 * 33_333)));
        assert_eq!(s.observe(Instant::from_micros(500 + 2 * 33_333 + 33_000)), 0, "late < P");
        assert_eq!(s.observe(Instant::from_micros(500 + 5 * 33_333)), 2, "3P and 4P missed");
        s.restart();
        assert_eq!(s.observe(Instant::from_micros(7)), 0);
        assert_eq!((s.deadline(), s.skipped()), (Some(Instant::from_micros(7 + 33_333)), 2));
    }
}
