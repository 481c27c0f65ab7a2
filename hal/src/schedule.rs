//! The periodic schedule of the control loop (the core's [`Schedule`], with its overrun rule:
//! `ramm_core::time`), and a manual clock for tests. Pure and no_std.

use crate::device::Clock;
use crate::units::{Duration, Instant};
use core::cell::Cell;

pub use ramm_core::time::{Due, Schedule};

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
