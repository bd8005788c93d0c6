//! The v2 stream decoder: bytes in any chunks in, checked frames out.
//!
//! The decoder is a scanner over a bounded buffer. At each position it looks
//! for the sync; a candidate frame is then checked in the order in which
//! its bytes arrive, so that a bad one is rejected as early as possible:
//!
//! 1. header CRC-16 (fail: `Crc`), decided once 17 bytes are in;
//! 2. payload length against the limit (fail: `Length`), also at 17 bytes,
//!    so a corrupted or hostile length never makes the decoder wait for, or
//!    store, bytes that belong to later frames;
//! 3. frame CRC-32C (fail: `Crc`), once the whole frame is in;
//! 4. the payload parses as the message the type byte names (fail: `Parse`).
//!
//! A candidate failing 1-3 may be a false sync or a frame whose header lies,
//! so its extent is not trusted: only its two sync bytes are dropped and the
//! scan resumes right after them; the frames that follow it are found even
//! when the bad frame was truncated. A frame failing only 4 was delimited
//! correctly (both CRCs match) and is skipped whole.
//!
//! Every decision depends only on bytes already received, never on where a
//! chunk ended, so the output is the same for any split of the same bytes.

use std::collections::VecDeque;

use super::frame::{
    Frame, HEADER_LEN, Header, MAX_PAYLOAD_LEN, SYNC, TRAILER_LEN, crc32c, decode_payload,
};
use crate::reject::{RejectCounts, RejectReason};

/// Decoder bounds.
///
/// ```
/// use evobot_proto::v2::{Decoder, Limits};
/// let small = Decoder::new(Limits { max_payload: 256 });
/// assert_eq!(small.max_buffered(), 17 + 256 + 4);
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Limits {
    /// The longest payload accepted, bytes; longer length fields are
    /// `Length` rejects. Clamped to [`MAX_PAYLOAD_LEN`], the protocol's
    /// bound (a robot with little RAM may announce less in its Hello).
    pub max_payload: usize,
}

impl Default for Limits {
    fn default() -> Self {
        Limits {
            max_payload: MAX_PAYLOAD_LEN,
        }
    }
}

/// A sans-IO v2 stream decoder.
///
/// Bytes go in with [`feed`](Decoder::feed) in chunks of any size; checked
/// frames come out of [`poll`](Decoder::poll); everything thrown away is
/// counted in [`rejects`](Decoder::rejects). The byte buffer never holds more
/// than one maximal frame ([`max_buffered`](Decoder::max_buffered)) and is
/// allocated once, in [`new`](Decoder::new); frames decoded by `feed` wait in
/// a queue until polled.
///
/// ```
/// use evobot_proto::v2::{Decoder, Frame, Limits, Message};
/// let frame = Frame { robot_id: 1, seq: 9, robot_time_ms: 1_234, message: Message::Heartbeat };
/// let mut bytes = b"line noise".to_vec();
/// bytes.extend(frame.to_bytes().unwrap());
///
/// let mut decoder = Decoder::new(Limits::default());
/// for chunk in bytes.chunks(5) {
///     decoder.feed(chunk);
/// }
/// assert_eq!(decoder.poll(), Some(frame));
/// assert_eq!(decoder.poll(), None);
/// assert_eq!(decoder.rejects().framing, 1);
/// ```
#[derive(Debug, Clone)]
pub struct Decoder {
    max_payload: usize,
    /// Received, not yet decided bytes are `buf[start..]`.
    buf: Vec<u8>,
    start: usize,
    frames: VecDeque<Frame>,
    rejects: RejectCounts,
    /// Bytes skipped now continue the rejection just counted (a garbage run,
    /// or the remains of a rejected candidate) instead of opening a new
    /// Framing reject, so each bad stretch between good frames counts once.
    in_bad_run: bool,
    frames_accepted: u64,
    bytes_accepted: u64,
}

impl Default for Decoder {
    /// A decoder with the default [`Limits`].
    fn default() -> Self {
        Decoder::new(Limits::default())
    }
}

impl Decoder {
    /// A decoder with the given limits.
    ///
    /// ```
    /// let d = evobot_proto::v2::Decoder::new(Default::default());
    /// assert_eq!(d.buffered(), 0);
    /// ```
    pub fn new(limits: Limits) -> Decoder {
        let max_payload = limits.max_payload.min(MAX_PAYLOAD_LEN);
        Decoder {
            max_payload,
            buf: Vec::with_capacity(HEADER_LEN + max_payload + TRAILER_LEN),
            start: 0,
            frames: VecDeque::new(),
            rejects: RejectCounts::default(),
            in_bad_run: false,
            frames_accepted: 0,
            bytes_accepted: 0,
        }
    }

    /// Take in received bytes and decode every frame they complete.
    ///
    /// ```
    /// use evobot_proto::v2::{Decoder, Frame, Message};
    /// let bytes = Frame { robot_id: 1, seq: 0, robot_time_ms: 0, message: Message::Heartbeat }
    ///     .to_bytes()
    ///     .unwrap();
    /// let mut d = Decoder::new(Default::default());
    /// d.feed(&bytes[..10]);
    /// assert!(d.poll().is_none());
    /// d.feed(&bytes[10..]);
    /// assert!(d.poll().is_some());
    /// ```
    pub fn feed(&mut self, mut bytes: &[u8]) {
        let cap = self.max_buffered();
        while !bytes.is_empty() {
            self.compact();
            // After `process` less than one frame is left, so there is room.
            let n = (cap - self.buf.len()).min(bytes.len());
            self.buf.extend_from_slice(&bytes[..n]);
            bytes = &bytes[n..];
            self.process();
        }
    }

    /// The next decoded frame, oldest first.
    ///
    /// ```
    /// let mut d = evobot_proto::v2::Decoder::new(Default::default());
    /// d.feed(b"\x00\x01");
    /// assert_eq!(d.poll(), None);
    /// ```
    pub fn poll(&mut self) -> Option<Frame> {
        self.frames.pop_front()
    }

    /// Counts of everything rejected so far.
    ///
    /// ```
    /// let mut d = evobot_proto::v2::Decoder::new(Default::default());
    /// d.feed(b"garbage");
    /// assert_eq!((d.rejects().framing, d.rejects().bytes_discarded), (1, 7));
    /// ```
    pub fn rejects(&self) -> &RejectCounts {
        &self.rejects
    }

    /// Give up on a frame that has started but not finished: call it when
    /// the link has been quiet for longer than a frame takes to send (about
    /// 0.1 s at 115200 baud), since the rest may never come. The held bytes
    /// are scanned for any complete frame after the stuck one; what remains
    /// is counted as `Length` rejects (frames shorter than their header
    /// demands) or garbage, and the buffer is left empty.
    ///
    /// ```
    /// use evobot_proto::v2::{Decoder, Frame, Message};
    /// let bytes = Frame { robot_id: 1, seq: 0, robot_time_ms: 0, message: Message::Heartbeat }
    ///     .to_bytes()
    ///     .unwrap();
    /// let mut d = Decoder::new(Default::default());
    /// d.feed(&bytes[..20]);
    /// d.expire_partial();
    /// assert_eq!((d.buffered(), d.rejects().length), (0, 1));
    /// ```
    pub fn expire_partial(&mut self) {
        while self.buffered() > 0 {
            if self.buffered() >= SYNC.len() {
                // `process` waits only on a candidate at `start`.
                self.reject_candidate(RejectReason::Length);
            } else {
                self.skip_garbage(self.buffered());
            }
            self.process();
        }
        self.compact();
    }

    /// Bytes received but not yet decided (an incomplete frame).
    ///
    /// ```
    /// let mut d = evobot_proto::v2::Decoder::new(Default::default());
    /// d.feed(&[0xEB]);
    /// assert_eq!(d.buffered(), 1);
    /// ```
    pub fn buffered(&self) -> usize {
        self.buf.len() - self.start
    }

    /// The most bytes [`buffered`](Decoder::buffered) can ever be: one
    /// maximal frame under this decoder's limits.
    ///
    /// ```
    /// let d = evobot_proto::v2::Decoder::new(Default::default());
    /// assert_eq!(d.max_buffered(), evobot_proto::v2::MAX_FRAME_LEN);
    /// ```
    pub fn max_buffered(&self) -> usize {
        HEADER_LEN + self.max_payload + TRAILER_LEN
    }

    /// The allocated size of the byte buffer; it never changes after
    /// [`new`](Decoder::new), whatever the input.
    ///
    /// ```
    /// let mut d = evobot_proto::v2::Decoder::new(Default::default());
    /// let before = d.buffer_capacity();
    /// d.feed(&vec![0xEB; 100_000]);
    /// assert_eq!(d.buffer_capacity(), before);
    /// ```
    pub fn buffer_capacity(&self) -> usize {
        self.buf.capacity()
    }

    /// Frames decoded and waiting for [`poll`](Decoder::poll).
    ///
    /// ```
    /// let d = evobot_proto::v2::Decoder::new(Default::default());
    /// assert_eq!(d.queued(), 0);
    /// ```
    pub fn queued(&self) -> usize {
        self.frames.len()
    }

    /// Frames accepted so far.
    ///
    /// ```
    /// let d = evobot_proto::v2::Decoder::new(Default::default());
    /// assert_eq!(d.frames_accepted(), 0);
    /// ```
    pub fn frames_accepted(&self) -> u64 {
        self.frames_accepted
    }

    /// Bytes of accepted frames so far. Every byte fed is either in an
    /// accepted frame, discarded (`rejects().bytes_discarded`) or still
    /// [`buffered`](Decoder::buffered).
    ///
    /// ```
    /// let mut d = evobot_proto::v2::Decoder::new(Default::default());
    /// d.feed(b"xy");
    /// assert_eq!(d.bytes_accepted() + d.rejects().bytes_discarded + d.buffered() as u64, 2);
    /// ```
    pub fn bytes_accepted(&self) -> u64 {
        self.bytes_accepted
    }

    /// Drop decided bytes from the front of the buffer (at most one partial
    /// frame is moved).
    fn compact(&mut self) {
        if self.start > 0 {
            self.buf.drain(..self.start);
            self.start = 0;
        }
    }

    /// Discard `n` bytes that are not part of any frame.
    fn skip_garbage(&mut self, n: usize) {
        if self.in_bad_run {
            self.rejects.bytes_discarded += n as u64;
        } else {
            self.rejects.record(RejectReason::Framing, n);
            self.in_bad_run = true;
        }
        self.start += n;
    }

    /// Reject the candidate at `start` without trusting its extent: drop its
    /// sync and rescan from the byte after it. (The second sync byte differs
    /// from the first, so no frame can start there.)
    fn reject_candidate(&mut self, reason: RejectReason) {
        self.rejects.record(reason, SYNC.len());
        self.in_bad_run = true;
        self.start += SYNC.len();
    }

    /// Decide as much of the buffer as can be decided.
    fn process(&mut self) {
        loop {
            let avail = &self.buf[self.start..];
            let Some(&first) = avail.first() else { return };
            if first != SYNC[0] {
                let skip = avail
                    .iter()
                    .position(|&b| b == SYNC[0])
                    .unwrap_or(avail.len());
                self.skip_garbage(skip);
                continue;
            }
            let Some(&second) = avail.get(1) else { return };
            if second != SYNC[1] {
                self.skip_garbage(1);
                continue;
            }
            let Some(header_bytes) = avail.first_chunk::<HEADER_LEN>() else {
                return;
            };
            let Some(header) = Header::parse(header_bytes) else {
                self.reject_candidate(RejectReason::Crc);
                continue;
            };
            let len = usize::from(header.payload_len);
            if len > self.max_payload {
                self.reject_candidate(RejectReason::Length);
                continue;
            }
            let total = HEADER_LEN + len + TRAILER_LEN;
            let Some(frame) = avail.get(..total) else {
                return;
            };
            let (checked, trailer) = frame.split_at(HEADER_LEN + len);
            let stored = u32::from_le_bytes(trailer.try_into().expect("4-byte trailer"));
            if crc32c(checked) != stored {
                self.reject_candidate(RejectReason::Crc);
                continue;
            }
            match decode_payload(header.msg_type, &checked[HEADER_LEN..]) {
                Some(message) => {
                    self.frames.push_back(Frame {
                        robot_id: header.robot_id,
                        seq: header.seq,
                        robot_time_ms: header.robot_time_ms,
                        message,
                    });
                    self.frames_accepted += 1;
                    self.bytes_accepted += total as u64;
                }
                None => self.rejects.record(RejectReason::Parse, total),
            }
            self.in_bad_run = false;
            self.start += total;
        }
    }
}
