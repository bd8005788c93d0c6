//! Our framed binary protocol, version 2, used both ways between the server
//! and EvoBot robots (real or virtual).
//!
//! It closes the gaps of the firmware's legacy protocol (DESIGN.md section
//! 5): every frame, in both directions, carries a length, a type, the robot
//! id, a sequence number, the robot's clock and two CRCs, so commands are
//! checked and acknowledged, packets name their robot, and loss, duplicates
//! and corruption are counted instead of silent. The byte-level
//! specification is `docs/protocol.md`, section 2.
//!
//! - [`frame`]: the frame layout, [`Frame`], [`encode`], the CRCs.
//! - [`message`]: the payloads, [`Message`] and its bodies.
//! - [`decoder`]: [`Decoder`], the resynchronising stream decoder.
//! - [`seq`]: [`SeqTracker`], loss and duplicate accounting.
//! - [`handshake`]: [`detect`] (v2 or legacy link), [`answer_hello`].
//!
//! Like the rest of the crate it is sans-IO: bytes in, frames out.
//!
//! ```
//! use evobot_proto::message::Command;
//! use evobot_proto::v2::{encode, AckStatus, CommandAck, Decoder, Frame, Limits, Message, SeqStatus, SeqTracker};
//!
//! // Server: command robot 3 to drive, as frame 41 of this link.
//! let mut wire = Vec::new();
//! let cmd = Command::SetWheelSpeeds { left_mm_s: 120, right_mm_s: 120, stop_after_ms: 500 };
//! encode(&Frame { robot_id: 3, seq: 41, robot_time_ms: 0, message: Message::Command(cmd) }, &mut wire)?;
//!
//! // Robot: decode (noise on the line is skipped and counted) and track.
//! let mut line = vec![0x00, 0xFF];
//! line.extend_from_slice(&wire);
//! let mut decoder = Decoder::new(Limits::default());
//! decoder.feed(&line);
//! let frame = decoder.poll().expect("a frame");
//! assert_eq!(frame.message, Message::Command(cmd));
//! assert_eq!(decoder.rejects().framing, 1);
//! let mut from_server = SeqTracker::new();
//! assert_eq!(from_server.observe(frame.seq), SeqStatus::First);
//!
//! // Robot: acknowledge it.
//! let ack = CommandAck { acked_seq: frame.seq, status: AckStatus::Ok, reply: None };
//! let reply = Frame { robot_id: 3, seq: 7, robot_time_ms: 12_000, message: Message::CommandAck(ack) };
//! assert!(reply.to_bytes()?.len() < 32);
//! # Ok::<(), evobot_proto::v2::EncodeError>(())
//! ```

pub mod decoder;
pub mod frame;
pub mod handshake;
pub mod message;
pub mod seq;

pub use decoder::{Decoder, Limits};
pub use frame::{
    EncodeError, Frame, HEADER_LEN, MAX_FRAME_LEN, MAX_PAYLOAD_LEN, SYNC, TRAILER_LEN, crc16,
    crc32c, encode,
};
pub use handshake::{
    DEFAULT_HEARTBEAT_MS, DEFAULT_TIMEOUT_MS, Detected, HELLO_INTERVAL_MS, HELLO_WAIT_MS,
    SessionParams, answer_hello, detect, negotiate,
};
pub use message::{
    AckStatus, ByeReason, CommandAck, Hello, HelloAck, MAX_NAME_LEN, Message, MessageType,
    VersionSet,
};
pub use seq::{SeqStats, SeqStatus, SeqTracker};

/// The protocol version this module implements, as negotiated in
/// [`Hello`]/[`HelloAck`]. (The legacy protocol counts as version 1; it is
/// never negotiated, it is what a server falls back to.)
pub const PROTOCOL_VERSION: u8 = 2;
