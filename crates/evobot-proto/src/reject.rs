//! Why a stream decoder discarded input, and how often.
//!
//! Every byte a decoder drops is accounted for: a rejected frame is counted
//! under exactly one [`RejectReason`], so loss is never silent.

use serde::{Deserialize, Serialize};

/// The reason a stream decoder rejected a frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum RejectReason {
    /// The frame was delimited correctly but its checksum did not match.
    Crc,
    /// Bytes that do not form a frame: garbage before a sync marker, a missing
    /// or misplaced delimiter.
    Framing,
    /// A length field or a line exceeded the decoder's bound, or a frame was
    /// shorter than its header demands.
    Length,
    /// The checksum matched but the content did not parse as a known message.
    Parse,
}

/// Counts of rejected frames by reason, plus the bytes discarded with them.
///
/// ```
/// use evobot_proto::reject::{RejectCounts, RejectReason};
/// let mut counts = RejectCounts::default();
/// counts.record(RejectReason::Crc, 12);
/// assert_eq!(counts.crc, 1);
/// assert_eq!(counts.total(), 1);
/// assert_eq!(counts.bytes_discarded, 12);
/// ```
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct RejectCounts {
    /// Frames whose checksum did not match.
    pub crc: u64,
    /// Runs of bytes that did not form a frame.
    pub framing: u64,
    /// Frames or lines over the length bound, or short frames.
    pub length: u64,
    /// Frames with a good checksum and unparsable content.
    pub parse: u64,
    /// Bytes thrown away with the rejected frames.
    pub bytes_discarded: u64,
}

impl RejectCounts {
    /// Count one rejected frame of `bytes` bytes under `reason`.
    pub fn record(&mut self, reason: RejectReason, bytes: usize) {
        match reason {
            RejectReason::Crc => self.crc += 1,
            RejectReason::Framing => self.framing += 1,
            RejectReason::Length => self.length += 1,
            RejectReason::Parse => self.parse += 1,
        }
        self.bytes_discarded += bytes as u64;
    }

    /// The number of rejected frames over all reasons.
    pub fn total(&self) -> u64 {
        self.crc + self.framing + self.length + self.parse
    }

    /// Add another set of counts to this one (for fleet-wide totals).
    pub fn merge(&mut self, other: &RejectCounts) {
        self.crc += other.crc;
        self.framing += other.framing;
        self.length += other.length;
        self.parse += other.parse;
        self.bytes_discarded += other.bytes_discarded;
    }
}
