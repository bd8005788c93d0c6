//! Classifying received sequence numbers: in order, gap, duplicate, late,
//! stale.
//!
//! Sequence numbers are u32 counters that wrap, so they are compared with
//! serial-number arithmetic (RFC 1982): `b` is newer than `a` when
//! `b.wrapping_sub(a)` is in `1..2^31`. A 64-entry window of the newest
//! numbers seen (a bit map, as in IPsec and DTLS replay protection) tells a
//! duplicate from a frame that arrives late after a gap was counted.

/// How one received sequence number relates to those before it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum SeqStatus {
    /// The first number seen (after [`new`](SeqTracker::new) or
    /// [`reset`](SeqTracker::reset)).
    First,
    /// Exactly one more than the newest so far.
    InOrder,
    /// Newer than the newest by more than one: this many numbers (those in
    /// between) were skipped.
    Gap(u32),
    /// Seen before, within the window: a duplicate or retransmission.
    Duplicate,
    /// Older than the newest, within the window, not seen before: one of the
    /// numbers counted lost in a gap has arrived after all (reordering or a
    /// retransmission).
    Late,
    /// Older than the window (64 numbers back, or older than the first
    /// number observed, or half the number space away): it cannot be told
    /// whether it was seen.
    Stale,
}

/// Totals over everything observed.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SeqStats {
    /// Numbers observed, of any kind.
    pub received: u64,
    /// Numbers skipped by gaps and not (yet) arrived late.
    pub lost: u64,
    /// Duplicates.
    pub duplicates: u64,
    /// Late arrivals.
    pub late: u64,
    /// Stale arrivals.
    pub stale: u64,
}

/// Tracks the sequence numbers of one sender on one link.
///
/// ```
/// use evobot_proto::v2::{SeqStatus, SeqTracker};
/// let mut t = SeqTracker::new();
/// assert_eq!(t.observe(u32::MAX), SeqStatus::First);
/// assert_eq!(t.observe(0), SeqStatus::InOrder); // wraps
/// assert_eq!(t.observe(3), SeqStatus::Gap(2));
/// assert_eq!(t.observe(1), SeqStatus::Late);
/// assert_eq!(t.observe(1), SeqStatus::Duplicate);
/// assert_eq!(t.stats().lost, 1);
/// ```
#[derive(Debug, Clone, Default)]
pub struct SeqTracker {
    /// The newest number seen, if any.
    newest: Option<u32>,
    /// Bit `i` set: number `newest - i` has been seen.
    window: u64,
    /// How many numbers back from the newest the window knows about: those
    /// before the first one observed are unknown, hence stale, which keeps
    /// every late arrival matched to a number a gap counted lost.
    known: u32,
    stats: SeqStats,
}

impl SeqTracker {
    /// Numbers this far behind the newest or further are [`SeqStatus::Stale`].
    pub const WINDOW: u32 = 64;

    /// A tracker that has seen nothing.
    ///
    /// ```
    /// assert_eq!(evobot_proto::v2::SeqTracker::new().newest(), None);
    /// ```
    pub fn new() -> SeqTracker {
        SeqTracker::default()
    }

    /// Forget the history but keep the totals: call it when the sender
    /// starts a new session (a new Hello), since it may restart its counter.
    ///
    /// ```
    /// use evobot_proto::v2::{SeqStatus, SeqTracker};
    /// let mut t = SeqTracker::new();
    /// t.observe(500);
    /// t.reset();
    /// assert_eq!(t.observe(0), SeqStatus::First);
    /// assert_eq!(t.stats().received, 2);
    /// ```
    pub fn reset(&mut self) {
        self.newest = None;
        self.window = 0;
        self.known = 0;
    }

    /// Classify `seq` and record it.
    ///
    /// ```
    /// use evobot_proto::v2::{SeqStatus, SeqTracker};
    /// let mut t = SeqTracker::new();
    /// t.observe(10);
    /// assert_eq!(t.observe(10), SeqStatus::Duplicate);
    /// ```
    pub fn observe(&mut self, seq: u32) -> SeqStatus {
        self.stats.received += 1;
        let Some(newest) = self.newest else {
            self.newest = Some(seq);
            self.window = 1;
            self.known = 1;
            return SeqStatus::First;
        };
        let ahead = seq.wrapping_sub(newest);
        if ahead != 0 && ahead < 1 << 31 {
            self.newest = Some(seq);
            self.window = if ahead >= Self::WINDOW {
                1
            } else {
                (self.window << ahead) | 1
            };
            self.known = self.known.saturating_add(ahead).min(Self::WINDOW);
            if ahead == 1 {
                return SeqStatus::InOrder;
            }
            let lost = ahead - 1;
            self.stats.lost += u64::from(lost);
            return SeqStatus::Gap(lost);
        }
        let behind = newest.wrapping_sub(seq);
        if behind >= self.known {
            self.stats.stale += 1;
            return SeqStatus::Stale;
        }
        let bit = 1u64 << behind;
        if self.window & bit != 0 {
            self.stats.duplicates += 1;
            SeqStatus::Duplicate
        } else {
            self.window |= bit;
            self.stats.late += 1;
            // The window only knows numbers from the first one on, so this
            // number was counted in a gap.
            self.stats.lost -= 1;
            SeqStatus::Late
        }
    }

    /// The newest number seen since the last reset.
    ///
    /// ```
    /// let mut t = evobot_proto::v2::SeqTracker::new();
    /// t.observe(7);
    /// assert_eq!(t.newest(), Some(7));
    /// ```
    pub fn newest(&self) -> Option<u32> {
        self.newest
    }

    /// Totals so far.
    ///
    /// ```
    /// let mut t = evobot_proto::v2::SeqTracker::new();
    /// t.observe(0);
    /// t.observe(5);
    /// assert_eq!(t.stats().lost, 4);
    /// ```
    pub fn stats(&self) -> SeqStats {
        self.stats
    }
}
