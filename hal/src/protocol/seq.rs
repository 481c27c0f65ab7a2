//! Rolling 8-bit sequence counters: one per message identifier and sender.
//!
//! A receiver accepts a frame when its counter is *ahead* of the last accepted one by 1…127
//! (serial-number arithmetic modulo 256; a jump of more than 1 counts the frames in between as
//! lost). A counter equal to the last one (a repeat, a stuck sender) or behind it (a delayed or
//! reordered frame) is **stale** and rejected. After [`RESYNC_AFTER`] stale frames in a row
//! that are strictly behind — the pattern of a sender that restarted its counter — the
//! receiver follows the new sequence; a repeating counter is never accepted.

/// Consecutive strictly-behind counters after which a receiver follows a restarted sender.
pub const RESYNC_AFTER: u8 = 3;

/// The sending side: the next counter to put in byte 0.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SeqCounter(u8);

impl SeqCounter {
    /// Starts at 0.
    pub const fn new() -> Self {
        Self(0)
    }
    /// The counter to send now; advances by one (wrapping).
    pub fn advance(&mut self) -> u8 {
        let s = self.0;
        self.0 = self.0.wrapping_add(1);
        s
    }
    /// The counter the next [`SeqCounter::advance`] returns.
    pub const fn peek(&self) -> u8 {
        self.0
    }
}

/// Why a counter was rejected.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Stale {
    /// The last accepted counter.
    pub last: u8,
}

/// What an accepted counter means.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Accept {
    /// The first counter seen (or the first after [`SeqTracker::reset`]).
    First,
    /// Ahead of the last one; `lost` frames were skipped.
    Next {
        /// Frames missing in between.
        lost: u8,
    },
    /// Followed a restarted sender.
    Resync,
}

/// The receiving side for one identifier.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SeqTracker {
    last: Option<u8>,
    behind: u8,
}

impl SeqTracker {
    /// Nothing seen yet.
    pub const fn new() -> Self {
        Self { last: None, behind: 0 }
    }

    /// Forgets the history (the next counter is accepted as [`Accept::First`]).
    pub fn reset(&mut self) {
        *self = Self::new();
    }

    /// The last accepted counter.
    pub const fn last(&self) -> Option<u8> {
        self.last
    }

    /// Checks `seq` and, when accepted, makes it the last one.
    ///
    /// # Errors
    /// [`Stale`] for a repeated counter, and for a counter behind the last one unless it is the
    /// [`RESYNC_AFTER`]-th such in a row.
    pub fn check(&mut self, seq: u8) -> Result<Accept, Stale> {
        let Some(last) = self.last else {
            self.last = Some(seq);
            return Ok(Accept::First);
        };
        let ahead = seq.wrapping_sub(last);
        if (1..=127).contains(&ahead) {
            self.last = Some(seq);
            self.behind = 0;
            return Ok(Accept::Next { lost: ahead - 1 });
        }
        if ahead != 0 {
            self.behind = self.behind.saturating_add(1);
            if self.behind >= RESYNC_AFTER {
                self.last = Some(seq);
                self.behind = 0;
                return Ok(Accept::Resync);
            }
        }
        Err(Stale { last })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn accepts_increasing_counters_across_the_wrap() {
        let mut t = SeqTracker::new();
        assert_eq!(t.check(254), Ok(Accept::First));
        assert_eq!(t.check(255), Ok(Accept::Next { lost: 0 }));
        assert_eq!(t.check(0), Ok(Accept::Next { lost: 0 }));
        assert_eq!(t.check(3), Ok(Accept::Next { lost: 2 }));
    }

    #[test]
    fn rejects_repeats_forever_and_resyncs_after_a_restart() {
        let mut t = SeqTracker::new();
        t.check(10).unwrap();
        for _ in 0..10 {
            assert_eq!(t.check(10), Err(Stale { last: 10 }), "a stuck counter never passes");
        }
        // A delayed frame is stale, then the sender goes on.
        assert_eq!(t.check(9), Err(Stale { last: 10 }));
        assert_eq!(t.check(11), Ok(Accept::Next { lost: 0 }));
        // The sender restarted at 0.
        assert!(t.check(0).is_err());
        assert!(t.check(1).is_err());
        assert_eq!(t.check(2), Ok(Accept::Resync));
        assert_eq!(t.check(3), Ok(Accept::Next { lost: 0 }));
    }
}
