//! The periodic schedule of the control loop, and a manual clock for tests. Pure and no_std.
//!
//! Deadlines sit on a fixed grid: `start + k·period`. The next deadline always advances by whole
//! periods from the previous one (never from "now"), so wake-up lateness never accumulates
//! into drift.
//!
//! **Overrun rule: skip missed ticks, count them.** When a tick finishes at or after the next
//! deadline, every deadline that has already passed is skipped — not run late, back to back —
//! and counted in [`Schedule::skipped`]; the loop resumes at the first grid point still in the
//! future. A late wake-up by less than a period is not an overrun: that tick runs late (its
//! lateness is reported) and the grid is unchanged. Skipping keeps the commands evenly spaced
//! and the sensor data fresh; catching up would send a burst of commands computed from the
//! same stale state.

use crate::device::Clock;
use crate::units::{Duration, Instant};
use core::cell::Cell;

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
        let k = now.saturating_since(next).as_micros() / self.period.as_micros() + 1;
        self.next = Some(next + self.period.saturating_mul(k));
        self.skipped += k;
        k
    }
}

/// A clock that moves only when told to.
#[derive(Debug, Default)]
pub struct ManualClock {
    now: Cell<Instant>,
}

impl ManualClock {
    /// At `t`.
    pub const fn new(t: Instant) -> Self {
        Self { now: Cell::new(t) }
    }
    /// Now.
    pub fn get(&self) -> Instant {
        self.now.get()
    }
    /// Jumps to `t` (never backwards).
    pub fn set(&self, t: Instant) {
        if t > self.now.get() {
            self.now.set(t);
        }
    }
    /// Moves on by `d`.
    pub fn advance(&self, d: Duration) {
        self.now.set(self.now.get() + d);
    }
}

impl Clock for &ManualClock {
    fn now(&mut self) -> Instant {
        self.get()
    }
}

impl Clock for ManualClock {
    fn now(&mut self) -> Instant {
        self.get()
    }
}

#[cfg(test)]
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
}
