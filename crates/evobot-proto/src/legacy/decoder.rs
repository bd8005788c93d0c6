//! The robot -> server stream decoder (sans-IO); its framing rule is
//! documented on [`UplinkDecoder`].

use std::collections::VecDeque;

use super::crc::crc16;
use super::error::LimitsError;
use super::frame::{FIRMWARE_BUFFER_SIZE, TAIL_LEN, TRAILER_LEN, Tail, check_tail};
use super::uplink::parse_body;
use crate::message::{Reply, Uplink};
use crate::reject::{RejectCounts, RejectReason};

/// Bounds of an [`UplinkDecoder`], checked once.
///
/// `max_payload` is the longest payload accepted, counting its `\n\r`. The
/// default is the firmware's 512-byte transmit buffer, the most its
/// `printBufferCRC` can send.
///
/// ```
/// use evobot_proto::legacy::UplinkLimits;
/// let limits = UplinkLimits::new(256)?;
/// assert_eq!(limits.max_payload(), 256);
/// assert_eq!(limits.max_buffered(), 262);
/// assert_eq!(UplinkLimits::default().max_payload(), 512);
/// # Ok::<(), evobot_proto::legacy::LimitsError>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct UplinkLimits {
    max_payload: usize,
}

impl UplinkLimits {
    /// The smallest bound: the shortest firmware payload, `&\n\r`.
    pub const MIN_PAYLOAD: usize = 3;
    /// The largest bound accepted (1 MiB).
    pub const MAX_PAYLOAD: usize = 1 << 20;

    /// Limits with the given payload bound, in
    /// [`MIN_PAYLOAD`](Self::MIN_PAYLOAD)..=[`MAX_PAYLOAD`](Self::MAX_PAYLOAD).
    pub fn new(max_payload: usize) -> Result<Self, LimitsError> {
        if (Self::MIN_PAYLOAD..=Self::MAX_PAYLOAD).contains(&max_payload) {
            Ok(Self { max_payload })
        } else {
            Err(LimitsError::MaxPayload {
                value: max_payload,
                min: Self::MIN_PAYLOAD,
                max: Self::MAX_PAYLOAD,
            })
        }
    }

    /// The longest accepted payload, including its `\n\r`.
    pub fn max_payload(&self) -> usize {
        self.max_payload
    }

    /// The most bytes the decoder ever holds: one frame of the longest
    /// payload with its trailer.
    pub fn max_buffered(&self) -> usize {
        self.max_payload + TRAILER_LEN
    }
}

impl Default for UplinkLimits {
    fn default() -> Self {
        Self {
            max_payload: FIRMWARE_BUFFER_SIZE,
        }
    }
}

/// Decodes the byte stream a robot sends into [`Uplink`] messages.
///
/// Sans-IO: give it bytes with [`feed`](Self::feed) in any pieces, take
/// messages with [`poll`](Self::poll). It never panics, never holds more than
/// [`UplinkLimits::max_buffered`] input bytes, counts every rejected frame
/// once in [`rejects`](Self::rejects), and accepts a frame only with a valid
/// trailer and a matching CRC. Decoded messages wait in a queue until polled,
/// so poll after each feed.
///
/// # Framing and resynchronisation rule
///
/// Firmware payloads never contain a line feed except in their closing
/// `\n\r` (every `sprintf` format in the machine interface has exactly one),
/// which is also how the MATLAB server reads them (`fscanf` up to the first
/// LF, then `fread` of the 7 bytes that follow, in `CRC_testing.m`). So:
///
/// 1. A *candidate* starts where the previous decision ended (or at the
///    start of the stream) and runs to the first `\n`. The 7 bytes after that
///    `\n` must be `\r`, four bytes `0x00..=0x0F` and `\r\n`. Those 7 bytes
///    are taken by count, never searched, so nibbles equal to `\n` or `\r`
///    are harmless.
/// 2. If one of the 7 bytes is wrong, the bytes before it are a
///    [`Framing`](RejectReason::Framing) reject (shell text such as
///    `BT shell initialized\r\n` ends here) and decoding resumes *at* the
///    wrong byte: trailer bytes are never printable and every firmware
///    payload starts with a printable byte, so the next frame is not lost
///    when a trailer was cut short.
/// 3. With a complete trailer, the CRC-16 of the candidate (through its
///    `\n\r`) is compared with the nibbles. A match is classified (a typed
///    message, a [`Reply::Text`](crate::message::Reply::Text), or a
///    [`Parse`](RejectReason::Parse) reject). Leading NUL bytes are not part
///    of the frame (a payload is a C string, and zeros in front of a message
///    do not change a CRC that starts from 0): with a match they are a
///    `Framing` reject of their own and the rest is classified.
/// 4. On a mismatch the start of the frame may be unknown (garbage without a
///    line feed before it, or the shell prompt `$ ` before the `&\n\r` that
///    answers entering machine mode). The decoder then tries, in order, each
///    later `&` of the candidate as the start, and accepts the first suffix
///    whose CRC matches and that is a complete 16-field sensor packet, or is
///    exactly `&` (machine mode) with the tinysh prompt `$ ` in the bytes
///    before it. The bytes before the accepted start are one `Framing`
///    reject. If no suffix qualifies, the whole frame is one
///    [`Crc`](RejectReason::Crc) reject.
/// 5. A line that grows past the bound without a `\n` cannot be a frame: its
///    bytes are dropped up to the next `&` (a possible sensor packet start)
///    so the buffer stays bounded, counted as one
///    [`Length`](RejectReason::Length) reject per overlong line. What is
///    kept is judged as a candidate when its `\n` comes.
///
/// Every decision depends only on the bytes, so any split of the input into
/// `feed` calls yields the same messages and counts.
///
/// # Classification
///
/// A CRC-good payload is judged by its body (the payload without `\n\r`): a
/// body that parses as one of the firmware's messages is that message; a
/// body that starts like one but does not parse is a `Parse` reject; any
/// other non-empty UTF-8 body without NUL is a [`Reply::Text`]; an empty or
/// non-UTF-8 body, or one holding a NUL, is a `Parse` reject. The reserved
/// starts are `&` (sensor packet, machine mode), `L=`, `M;`, `K;`, `k;`,
/// `i;`, `y;`, `O;`, `I` followed by a digit or `-` (current), a digit or
/// `-` (IR), and the exact lines
/// `EBOTDEMO` and `End Connection`. Float fields must have exactly the
/// decimals of their `printf` format; the C library's `nan`/`inf` spellings
/// are accepted, since a robot can print them.
///
/// # What is guaranteed
///
/// A frame is accepted only with a complete trailer and a matching CRC-16.
/// A single-bit error in a firmware frame is always rejected: in its own
/// alignment the CRC detects it, and a suffix found by rule 4 would need all
/// 17 of a sensor packet's `;` after its `&` (only the original start has
/// them) or a `$ ` that no firmware reply but text contains. A burst of up to
/// 16 bits in payload and CRC is always detected in the frame's own
/// alignment (CRC-16/UMTS detects every burst of length <= 16; the nibble
/// encoding only inserts zero bits between CRC bits, so a wire burst of
/// length <= 16 that stays in low nibbles is a codeword burst of length
/// <= 16, and one that reaches a high nibble breaks the trailer). The only
/// way such a burst could still be accepted is rule 4 finding a different
/// well-formed sensor packet inside the damaged one whose CRC happens to
/// match: probability 2^-16 per such suffix, and only for bursts that forge
/// `&;` in the first bytes of a packet. (An exhaustive run over all
/// 29.8 million bursts of 1 to 16 bits in a sensor packet, a motor echo and
/// the machine-mode frame accepted none.)
///
/// A sensor packet (or the machine-mode answer after a prompt) that follows
/// arbitrary garbage is decoded, with one exception inherent to a CRC that
/// starts from 0: if the garbage in front of it, since its last line feed,
/// ends in bytes whose own CRC is 0 (other than NULs), then the CRC of
/// garbage plus frame equals the frame's, and the line is classified as a
/// whole (usually a `Parse` reject). For random garbage that happens with
/// probability about 2^-16. Other replies are found after garbage that ends
/// in a line feed or a broken trailer.
///
/// # Example
///
/// ```
/// use evobot_proto::legacy::{encode_frame, UplinkDecoder};
/// use evobot_proto::message::{Reply, Uplink};
/// let mut wire = b"BT shell initialized\r\n$ ".to_vec();
/// encode_frame(b"&\n\r", &mut wire);
/// let mut dec = UplinkDecoder::default();
/// dec.feed(&wire);
/// assert_eq!(dec.poll(), Some(Uplink::Reply(Reply::MachineMode)));
/// assert_eq!(dec.poll(), None);
/// assert_eq!(dec.rejects().framing, 2); // the shell line and the prompt
/// ```
#[derive(Debug, Clone)]
pub struct UplinkDecoder {
    limits: UplinkLimits,
    /// Input not yet decided on is `buf[head..]`.
    buf: Vec<u8>,
    head: usize,
    /// `buf[head..head + scanned]` holds no `\n`.
    scanned: usize,
    /// The current line already overflowed (its Length reject is counted).
    overlong: bool,
    ready: VecDeque<Uplink>,
    rejects: RejectCounts,
}

impl Default for UplinkDecoder {
    fn default() -> Self {
        Self::new(UplinkLimits::default())
    }
}

impl UplinkDecoder {
    /// A decoder with the given bounds.
    ///
    /// ```
    /// use evobot_proto::legacy::{UplinkDecoder, UplinkLimits};
    /// let dec = UplinkDecoder::new(UplinkLimits::new(128)?);
    /// assert_eq!(dec.buffered(), 0);
    /// # Ok::<(), evobot_proto::legacy::LimitsError>(())
    /// ```
    pub fn new(limits: UplinkLimits) -> Self {
        Self {
            limits,
            buf: Vec::with_capacity(limits.max_buffered()),
            head: 0,
            scanned: 0,
            overlong: false,
            ready: VecDeque::new(),
            rejects: RejectCounts::default(),
        }
    }

    /// The bounds this decoder was built with.
    ///
    /// ```
    /// use evobot_proto::legacy::UplinkDecoder;
    /// assert_eq!(UplinkDecoder::default().limits().max_payload(), 512);
    /// ```
    pub fn limits(&self) -> UplinkLimits {
        self.limits
    }

    /// Take in bytes received from the robot, decoding every frame they
    /// complete.
    ///
    /// ```
    /// use evobot_proto::legacy::{encode_frame, UplinkDecoder};
    /// let mut wire = Vec::new();
    /// encode_frame(b"EBOTDEMO\n\r", &mut wire);
    /// let mut dec = UplinkDecoder::default();
    /// for b in &wire {
    ///     dec.feed(std::slice::from_ref(b)); // one byte at a time is fine
    /// }
    /// assert!(dec.poll().is_some());
    /// ```
    pub fn feed(&mut self, mut bytes: &[u8]) {
        while !bytes.is_empty() {
            if self.head > 0 {
                self.buf.drain(..self.head);
                self.head = 0;
            }
            // `process` always leaves fewer than `max_buffered` bytes, so
            // there is room for at least one more.
            let room = self.limits.max_buffered() - self.buf.len();
            let (now, later) = bytes.split_at(room.min(bytes.len()));
            self.buf.extend_from_slice(now);
            bytes = later;
            self.process();
        }
    }

    /// The next decoded message, oldest first.
    ///
    /// ```
    /// use evobot_proto::legacy::UplinkDecoder;
    /// assert_eq!(UplinkDecoder::default().poll(), None);
    /// ```
    pub fn poll(&mut self) -> Option<Uplink> {
        self.ready.pop_front()
    }

    /// Rejected frames so far, by reason.
    ///
    /// ```
    /// use evobot_proto::legacy::UplinkDecoder;
    /// let mut dec = UplinkDecoder::default();
    /// dec.feed(b"noise\r\n");
    /// assert_eq!(dec.rejects().framing, 0); // the 7 bytes after LF may be a CRC
    /// dec.feed(b"$ ");
    /// assert_eq!(dec.rejects().framing, 1);
    /// ```
    pub fn rejects(&self) -> &RejectCounts {
        &self.rejects
    }

    /// Input bytes held while waiting for the rest of a frame (at most
    /// [`UplinkLimits::max_buffered`]).
    ///
    /// ```
    /// use evobot_proto::legacy::UplinkDecoder;
    /// let mut dec = UplinkDecoder::default();
    /// dec.feed(b"&;12");
    /// assert_eq!(dec.buffered(), 4);
    /// ```
    pub fn buffered(&self) -> usize {
        self.buf.len() - self.head
    }

    /// Decide on as much of the buffered input as possible.
    fn process(&mut self) {
        // The `\n` of a payload of at most `max_payload` bytes (with its
        // `\r`) lies in the first `max_payload - 1` bytes.
        let window_max = self.limits.max_payload - 1;
        loop {
            let data = &self.buf[self.head..];
            let window = data.len().min(window_max);
            let from = self.scanned.min(window);
            let Some(offset) = data[from..window].iter().position(|&b| b == b'\n') else {
                self.scanned = window;
                if data.len() >= window_max {
                    self.overflow(window_max);
                    continue;
                }
                return;
            };
            let lf = from + offset;
            self.scanned = lf;
            match check_tail(&data[lf + 1..]) {
                Tail::Incomplete => return,
                Tail::Invalid(k) => self.reject(RejectReason::Framing, lf + 1 + k),
                Tail::Valid(crc) => self.frame(lf, crc),
            }
        }
    }

    /// A complete candidate: payload `data[..lf + 2]`, trailer after it.
    fn frame(&mut self, lf: usize, crc: u16) {
        let data = &self.buf[self.head..];
        let total = lf + 1 + TAIL_LEN;
        if crc16(&data[..lf + 2]) == crc {
            // Leading NUL bytes do not change a CRC that starts from 0, and a
            // C string payload cannot contain NUL: they are garbage before
            // the frame (rule 3).
            let nuls = data[..lf].iter().take_while(|&&b| b == 0).count();
            match parse_body(&data[nuls..lf]) {
                Some(msg) => {
                    if nuls > 0 {
                        self.rejects.record(RejectReason::Framing, nuls);
                    }
                    self.ready.push_back(msg);
                    self.consume(total);
                }
                None => self.reject(RejectReason::Parse, total),
            }
        } else if let Some((start, msg)) = resync(data, lf, crc) {
            self.rejects.record(RejectReason::Framing, start);
            self.ready.push_back(msg);
            self.consume(total);
        } else {
            self.reject(RejectReason::Crc, total);
        }
    }

    /// No `\n` in the first `window` bytes: drop bytes up to the next `&`.
    fn overflow(&mut self, window: usize) {
        let data = &self.buf[self.head..];
        let drop = data[1..window]
            .iter()
            .position(|&b| b == b'&')
            .map_or(window, |p| p + 1);
        if self.overlong {
            self.rejects.bytes_discarded += drop as u64;
        } else {
            self.rejects.record(RejectReason::Length, drop);
            self.overlong = true;
        }
        self.head += drop;
        self.scanned = window - drop;
    }

    fn reject(&mut self, reason: RejectReason, bytes: usize) {
        self.rejects.record(reason, bytes);
        self.consume(bytes);
    }

    fn consume(&mut self, bytes: usize) {
        self.head += bytes;
        self.scanned = 0;
        self.overlong = false;
    }
}

/// Rule 4: a later start inside a candidate whose CRC failed.
fn resync(data: &[u8], lf: usize, crc: u16) -> Option<(usize, Uplink)> {
    // Only `&;` (a sensor packet) or an `&` right before the `\n` (machine
    // mode) can start an accepted suffix; testing that first keeps a line
    // full of `&` from costing a CRC per byte.
    let mut starts = (1..lf).filter(|&q| data[q] == b'&' && (data[q + 1] == b';' || q + 1 == lf));
    starts.find_map(|q| {
        if crc16(&data[q..lf + 2]) != crc {
            return None;
        }
        let body = &data[q..lf];
        if body == b"&" {
            let after_prompt = data[..q].windows(2).any(|w| w == b"$ ");
            return after_prompt.then_some((q, Uplink::Reply(Reply::MachineMode)));
        }
        match parse_body(body) {
            Some(msg @ Uplink::Sensor(_)) => Some((q, msg)),
            _ => None,
        }
    })
}
