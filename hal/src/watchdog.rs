//! Watchdogs: the control loop proves it is alive by kicking, and a missed deadline by more than
//! `limit` makes the robot stop through a path that does not depend on the loop.
//!
//! - [`Watchdog`] is the rule alone (`no_std`): [`Watchdog::kick`] at every finished tick,
//!   [`Watchdog::check`] from elsewhere; it trips once when `limit` passes without a kick, stays
//!   tripped while the loop is silent, and re-arms at the next kick.
//! - [`Feed`] is the hook of a hardware watchdog (an MCU's independent watchdog timer resets the
//!   board when it is not fed): the firmware feeds it where the std runner kicks.
//! - [`spawn`] (feature `std`) runs the rule on a thread of its own that polls the clock and, on
//!   a trip, calls `on_trip` — which owns its own way to the base (its own CAN socket or bus
//!   port) and sends a zero twist. A stalled or crashed control thread cannot stop it.
//!   [`Runner::with_watchdog`](crate::runner::Runner::with_watchdog) kicks after every tick.

use crate::units::{Duration, Instant};

/// What [`Watchdog::check`] found.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Check {
    /// Kicked within the limit (or never kicked yet: a loop that has not started is not late).
    Alive,
    /// The limit passed without a kick: act now (reported once per silence).
    Tripped,
    /// Still silent after a trip.
    StillTripped,
}

/// The watchdog rule (module docs).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Watchdog {
    limit: Duration,
    last_kick: Option<Instant>,
    tripped: bool,
    trips: u64,
}

impl Watchdog {
    /// Trips when more than `limit` passes between kicks (e.g. three periods).
    pub const fn new(limit: Duration) -> Self {
        Self { limit, last_kick: None, tripped: false, trips: 0 }
    }
    /// The loop is alive at `now`; re-arms a tripped watchdog.
    pub fn kick(&mut self, now: Instant) {
        self.last_kick = Some(now);
        self.tripped = false;
    }
    /// Whether the loop has been silent for more than the limit at `now`.
    pub fn check(&mut self, now: Instant) -> Check {
        let Some(last) = self.last_kick else { return Check::Alive };
        if now.saturating_since(last).as_micros() <= self.limit.as_micros() {
            return Check::Alive;
        }
        if self.tripped {
            return Check::StillTripped;
        }
        self.tripped = true;
        self.trips += 1;
        Check::Tripped
    }
    /// Trips so far.
    pub fn trips(&self) -> u64 {
        self.trips
    }
}

/// A hardware watchdog timer: fed every tick, it resets the board when it is not.
pub trait Feed {
    /// Restarts the timer's count-down.
    fn feed(&mut self);
}

#[cfg(feature = "std")]
pub use thread::{Kicker, WatchdogThread, spawn};

#[cfg(feature = "std")]
mod thread {
    use super::{Check, Watchdog};
    use crate::device::Clock;
    use crate::units::{Duration, Instant};
    use std::sync::Arc;
    use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

    const NEVER: u64 = u64::MAX;

    /// Kicks a [`spawn`]ed watchdog from the control thread (cheap: one atomic store).
    #[derive(Clone, Debug)]
    pub struct Kicker(Arc<AtomicU64>);

    impl Kicker {
        /// The loop is alive at `now` (the watchdog thread's clock must be the same clock).
        pub fn kick(&self, now: Instant) {
            self.0.store(now.as_micros(), Ordering::Release);
        }
    }

    /// The running watchdog thread; dropping it (or [`WatchdogThread::stop`]) ends the thread.
    #[derive(Debug)]
    pub struct WatchdogThread {
        kicker: Kicker,
        stop: Arc<AtomicBool>,
        trips: Arc<AtomicU64>,
        join: Option<std::thread::JoinHandle<()>>,
    }

    impl WatchdogThread {
        /// A handle for the control thread.
        pub fn kicker(&self) -> Kicker {
            self.kicker.clone()
        }
        /// Trips so far.
        pub fn trips(&self) -> u64 {
            self.trips.load(Ordering::Acquire)
        }
        /// Ends the thread and waits for it.
        pub fn stop(mut self) {
            self.shut();
        }
        fn shut(&mut self) {
            self.stop.store(true, Ordering::Release);
            if let Some(j) = self.join.take() {
                let _ = j.join();
            }
        }
    }

    impl Drop for WatchdogThread {
        fn drop(&mut self) {
            self.shut();
        }
    }

    /// Starts a thread that checks, every `poll`, whether the loop kicked within `limit` on
    /// `clock`, and calls `on_trip` once per silence (module docs). Spawn it before the runner
    /// switches to `SCHED_FIFO`, or give it a real-time priority of its own above the loop's.
    ///
    /// # Errors
    /// The thread could not be spawned.
    pub fn spawn<C, F>(
        mut clock: C,
        limit: Duration,
        poll: Duration,
        mut on_trip: F,
    ) -> std::io::Result<WatchdogThread>
    where
        C: Clock + Send + 'static,
        F: FnMut(Instant) + Send + 'static,
    {
        let last = Arc::new(AtomicU64::new(NEVER));
        let stop = Arc::new(AtomicBool::new(false));
        let trips = Arc::new(AtomicU64::new(0));
        let (l, s, t) = (last.clone(), stop.clone(), trips.clone());
        let join = std::thread::Builder::new().name("ramm-watchdog".into()).spawn(move || {
            let mut w = Watchdog::new(limit);
            let mut seen = NEVER;
            while !s.load(Ordering::Acquire) {
                let kicked = l.load(Ordering::Acquire);
                if kicked != seen && kicked != NEVER {
                    seen = kicked;
                    w.kick(Instant::from_micros(kicked));
                }
                let now = clock.now();
                if w.check(now) == Check::Tripped {
                    t.fetch_add(1, Ordering::AcqRel);
                    on_trip(now);
                }
                std::thread::sleep(std::time::Duration::from_micros(poll.as_micros()));
            }
        })?;
        Ok(WatchdogThread { kicker: Kicker(last), stop, trips, join: Some(join) })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn trips_once_per_silence_and_re_arms_at_the_next_kick() {
        let t = |ms: u64| Instant::from_micros(ms * 1000);
        let mut w = Watchdog::new(Duration::from_millis(100));
        assert_eq!(w.check(t(10_000)), Check::Alive, "not started: not late");
        w.kick(t(0));
        assert_eq!(w.check(t(100)), Check::Alive, "exactly the limit is fine");
        assert_eq!(w.check(t(101)), Check::Tripped);
        assert_eq!(w.check(t(500)), Check::StillTripped);
        w.kick(t(600));
        assert_eq!(w.check(t(650)), Check::Alive);
        assert_eq!(w.check(t(701)), Check::Tripped);
        assert_eq!(w.trips(), 2);
    }
}
