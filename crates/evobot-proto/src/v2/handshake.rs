//! Telling a v2 robot from a legacy one, and choosing the version.
//!
//! The server's rule on a new link (`docs/protocol.md`, section 2.7.3):
//! a v2 robot says [`Hello`] at once and every [`HELLO_INTERVAL_MS`] until
//! answered, while a legacy robot never sends a byte of 0x80 or above. So the
//! server listens for at most [`HELLO_WAIT_MS`], feeding what it receives to
//! [`detect`]; on [`Detected::V2`] it answers the Hello with
//! [`answer_hello`], on [`Detected::Legacy`] or when the time is up with
//! nothing decided it speaks the legacy protocol (starting with `&`).

use super::frame::{HEADER_LEN, Header, SYNC};
use super::message::{ByeReason, Hello, HelloAck, Message, VersionSet};

/// How often an unanswered v2 robot repeats its Hello, ms.
pub const HELLO_INTERVAL_MS: u32 = 500;

/// How long a server waits for a v2 Hello on a new link before it speaks
/// legacy, ms: three Hello intervals, so one or two lost Hellos do not
/// demote a v2 robot.
pub const HELLO_WAIT_MS: u32 = 3 * HELLO_INTERVAL_MS;

/// Default [`HelloAck::heartbeat_ms`].
pub const DEFAULT_HEARTBEAT_MS: u32 = 500;

/// Default [`HelloAck::timeout_ms`]: four heartbeats.
pub const DEFAULT_TIMEOUT_MS: u32 = 4 * DEFAULT_HEARTBEAT_MS;

/// What the first bytes of a link say about the peer.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Detected {
    /// A v2 frame header (sync and a matching header CRC) was seen.
    V2,
    /// A legacy line was seen: printable ASCII ended by CR LF or LF CR.
    Legacy,
    /// Not enough bytes yet (or only noise).
    Undecided,
}

/// Classify a link from the bytes received on it so far (pass them all,
/// oldest first; the answer only firms up as more arrive).
///
/// - [`Detected::V2`] as soon as a complete, CRC-checked v2 header appears
///   anywhere: the check makes it safe to join a stream mid-frame, and
///   legacy robots cannot produce one since they never send the sync byte
///   0xEB.
/// - [`Detected::Legacy`] when, after the last byte of 0x80 or above (which
///   a legacy robot never sends, so it is noise or v2), there is a line of
///   printable ASCII ended by CR LF or LF CR: a boot-shell line, `&` and its
///   answer, or a sensor packet, whose text ends in LF CR before its CRC
///   nibbles.
/// - [`Detected::Undecided`] otherwise, including when a possible v2
///   header has begun but is not complete.
///
/// ```
/// use evobot_proto::v2::{detect, Frame, Detected, Message};
/// assert_eq!(detect(b""), Detected::Undecided);
/// assert_eq!(detect(b"&;1000;12.000;"), Detected::Undecided);
/// assert_eq!(detect(b"&;1000;12.000;\n\r"), Detected::Legacy);
/// let hb = Frame { robot_id: 1, seq: 0, robot_time_ms: 0, message: Message::Heartbeat };
/// let bytes = hb.to_bytes().unwrap();
/// assert_eq!(detect(&bytes[..10]), Detected::Undecided);
/// assert_eq!(detect(&bytes), Detected::V2);
/// ```
pub fn detect(bytes: &[u8]) -> Detected {
    let mut pending_v2 = false;
    for (i, window) in bytes.windows(SYNC.len()).enumerate() {
        if window != SYNC {
            continue;
        }
        match bytes[i..].first_chunk::<HEADER_LEN>() {
            Some(header) if Header::parse(header).is_some() => return Detected::V2,
            Some(_) => {}
            None => pending_v2 = true,
        }
    }
    if pending_v2 || bytes.last() == Some(&SYNC[0]) {
        return Detected::Undecided;
    }
    let tail = match bytes.iter().rposition(|&b| b >= 0x80) {
        Some(i) => &bytes[i + 1..],
        None => bytes,
    };
    let line_end = tail.windows(2).enumerate().any(|(i, w)| {
        (w == b"\r\n" || w == b"\n\r") && i > 0 && (0x20..0x7F).contains(&tail[i - 1])
    });
    if line_end {
        Detected::Legacy
    } else {
        Detected::Undecided
    }
}

/// Session parameters a server offers in its [`HelloAck`].
///
/// ```
/// let p = evobot_proto::v2::SessionParams::default();
/// assert_eq!((p.heartbeat_ms, p.timeout_ms), (500, 2_000));
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SessionParams {
    /// The versions the server speaks.
    pub versions: VersionSet,
    /// [`HelloAck::heartbeat_ms`].
    pub heartbeat_ms: u32,
    /// [`HelloAck::timeout_ms`].
    pub timeout_ms: u32,
}

impl Default for SessionParams {
    fn default() -> Self {
        SessionParams {
            versions: VersionSet::V2,
            heartbeat_ms: DEFAULT_HEARTBEAT_MS,
            timeout_ms: DEFAULT_TIMEOUT_MS,
        }
    }
}

/// The highest protocol version both sides speak, if any.
///
/// ```
/// use evobot_proto::v2::{negotiate, VersionSet};
/// let robot = VersionSet::EMPTY.with(2).with(3);
/// assert_eq!(negotiate(robot, VersionSet::V2), Some(2));
/// assert_eq!(negotiate(VersionSet::EMPTY.with(3), VersionSet::V2), None);
/// ```
pub fn negotiate(robot: VersionSet, server: VersionSet) -> Option<u8> {
    robot.highest_common(server)
}

/// The server's answer to a Hello from robot `robot_id`: a [`HelloAck`]
/// with the chosen version and `robot_id` confirmed, or
/// `Bye(NoCommonVersion)`.
///
/// ```
/// use evobot_proto::v2::{answer_hello, Hello, Message, SessionParams, VersionSet};
/// let hello = Hello { versions: VersionSet::V2, ..Hello::default() };
/// match answer_hello(&hello, 5, &SessionParams::default()) {
///     Message::HelloAck(ack) => assert_eq!((ack.version, ack.robot_id), (2, 5)),
///     other => panic!("{other:?}"),
/// }
/// ```
pub fn answer_hello(hello: &Hello, robot_id: u16, params: &SessionParams) -> Message {
    match negotiate(hello.versions, params.versions) {
        Some(version) => Message::HelloAck(HelloAck {
            version,
            robot_id,
            heartbeat_ms: params.heartbeat_ms,
            timeout_ms: params.timeout_ms,
        }),
        None => Message::Bye(ByeReason::NoCommonVersion),
    }
}
