//! The v2 frame: a fixed 17-byte header protected by its own CRC-16, a
//! bincode payload, and a CRC-32C over both; plus the encoder.
//!
//! Layout (all integers little-endian), see `docs/protocol.md`, section 2.1:
//!
//! | offset | size | field                                   |
//! |-------:|-----:|-----------------------------------------|
//! | 0      | 2    | sync `EB B2`                            |
//! | 2      | 2    | payload length `n` (u16, <= 1024)       |
//! | 4      | 1    | message type (= payload variant index)  |
//! | 5      | 2    | robot id (u16)                          |
//! | 7      | 4    | sequence number (u32, wraps)            |
//! | 11     | 4    | robot time, ms (u32, wraps)             |
//! | 15     | 2    | CRC-16/IBM-SDLC of bytes 0..15          |
//! | 17     | n    | payload: bincode of [`Message`]         |
//! | 17+n   | 4    | CRC-32C of bytes 0..17+n                |

use crc::{CRC_16_IBM_SDLC, CRC_32_ISCSI, Crc, Table};

use super::message::{Message, MessageType};

/// The two sync bytes that start every v2 frame.
///
/// Neither byte can occur in the legacy protocol, whose robots send only
/// ASCII (below 0x80) and CRC nibbles (0x00..=0x0F), so a v2 frame start is
/// never mistaken for legacy text and vice versa.
pub const SYNC: [u8; 2] = [0xEB, 0xB2];

/// Bytes in the header, including its CRC-16.
pub const HEADER_LEN: usize = 17;

/// Bytes in the trailer: the CRC-32C.
pub const TRAILER_LEN: usize = 4;

/// The protocol's bound on the payload length. A length field above it is
/// rejected as soon as the header has been read, before any payload byte is
/// awaited or stored.
pub const MAX_PAYLOAD_LEN: usize = 1024;

/// The longest frame on the wire: header, maximal payload, trailer.
pub const MAX_FRAME_LEN: usize = HEADER_LEN + MAX_PAYLOAD_LEN + TRAILER_LEN;

/// Offset of the header CRC-16 (the bytes it covers are `0..HEADER_CRC_AT`).
const HEADER_CRC_AT: usize = 15;

// Both CRCs are reflected (least significant bit first), as a UART sends
// bits: a burst of consecutive wrong bits on the line is then a burst of
// consecutive polynomial coefficients, which is what the burst-detection
// guarantees of a CRC are about.
static CRC16: Crc<u16> = Crc::<u16>::new(&CRC_16_IBM_SDLC);
// Slice-by-16 tables (16 KiB, built at compile time) for decode throughput.
static CRC32C: Crc<u32, Table<16>> = Crc::<u32, Table<16>>::new(&CRC_32_ISCSI);

/// CRC-16/IBM-SDLC (also X-25, HDLC FCS): poly 0x1021 reflected, init and
/// xorout 0xFFFF; the header check, over header bytes 0..15.
///
/// ```
/// assert_eq!(evobot_proto::v2::crc16(b"123456789"), 0x906E);
/// ```
pub fn crc16(data: &[u8]) -> u16 {
    CRC16.checksum(data)
}

/// CRC-32C (Castagnoli, iSCSI): poly 0x1EDC6F41 reflected, init and xorout
/// 0xFFFFFFFF; the frame check, over the header and the payload.
///
/// ```
/// assert_eq!(evobot_proto::v2::crc32c(b"123456789"), 0xE306_9283);
/// ```
pub fn crc32c(data: &[u8]) -> u32 {
    CRC32C.checksum(data)
}

/// bincode's decode limit: it caps the bytes a decode may claim, counting
/// each value at its in-memory size (a one-byte varint `u64` claims 8, a
/// string its length). No payload of [`MAX_PAYLOAD_LEN`] bytes claims more
/// than 8 bytes per wire byte, so every valid payload fits, while a hostile
/// length prefix inside one cannot make the decoder allocate more than this.
const DECODE_LIMIT: usize = 8 * MAX_PAYLOAD_LEN;

/// The bincode configuration of every payload: little-endian, variable-length
/// integers (bincode's `standard()`), plus the decode limit above, which does
/// not change the encoding.
pub(crate) const BINCODE_CONFIG: bincode::config::Configuration<
    bincode::config::LittleEndian,
    bincode::config::Varint,
    bincode::config::Limit<DECODE_LIMIT>,
> = bincode::config::standard().with_limit::<DECODE_LIMIT>();

/// One v2 frame: the header fields a receiver needs for routing and loss
/// accounting, and the message.
///
/// ```
/// use evobot_proto::v2::{Frame, Message};
/// let frame = Frame { robot_id: 7, seq: 1, robot_time_ms: 500, message: Message::Heartbeat };
/// assert_eq!(frame.to_bytes().unwrap().len(), 22);
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    /// The robot the frame is from (uplink) or for (downlink). A link may
    /// carry several robots (a TCP concentrator), so every frame says which.
    pub robot_id: u16,
    /// The sender's frame counter on this link: +1 for every frame it sends,
    /// of any type, wrapping from `u32::MAX` to 0. A retransmitted command
    /// keeps its original number so the robot can recognise it.
    pub seq: u32,
    /// Uplink: the robot's clock when the frame was sent, ms since boot,
    /// wrapping. Downlink: the latest `robot_time_ms` the server has received
    /// from that robot (0 before any), echoed so the robot can measure the
    /// round-trip time; the server's own clock never goes on the wire.
    pub robot_time_ms: u32,
    /// The message.
    pub message: Message,
}

impl Frame {
    /// Encode into a new buffer; see [`encode`].
    ///
    /// ```
    /// use evobot_proto::v2::{Frame, Message, SYNC};
    /// let bytes = Frame { robot_id: 1, seq: 0, robot_time_ms: 0, message: Message::Heartbeat }
    ///     .to_bytes()
    ///     .unwrap();
    /// assert_eq!(bytes[..2], SYNC);
    /// ```
    pub fn to_bytes(&self) -> Result<Vec<u8>, EncodeError> {
        let mut out = Vec::with_capacity(HEADER_LEN + 64 + TRAILER_LEN);
        encode(self, &mut out)?;
        Ok(out)
    }
}

/// Why a frame could not be encoded. Nothing is appended to the output when
/// encoding fails.
#[derive(Debug, thiserror::Error)]
pub enum EncodeError {
    /// The encoded message is longer than [`MAX_PAYLOAD_LEN`].
    #[error("payload of {len} bytes exceeds the maximum of {max}")]
    PayloadTooLong {
        /// Encoded payload length.
        len: usize,
        /// The bound.
        max: usize,
    },
    /// A bounded field of the message (a name in [`Hello`](super::Hello),
    /// for example) is too long.
    #[error("{field} is {len} bytes long, more than the limit of {max}")]
    FieldTooLong {
        /// The field.
        field: &'static str,
        /// Its length in bytes.
        len: usize,
        /// Its bound.
        max: usize,
    },
    /// bincode failed (it does not when writing to memory; kept so that no
    /// error is swallowed).
    #[error("bincode: {0}")]
    Bincode(#[from] bincode::error::EncodeError),
}

/// Append the encoding of `frame` to `out`.
///
/// ```
/// use evobot_proto::message::Command;
/// use evobot_proto::v2::{encode, Frame, Message};
/// let mut out = Vec::new();
/// let cmd = Command::SetWheelSpeeds { left_mm_s: 100, right_mm_s: -100, stop_after_ms: 0 };
/// encode(&Frame { robot_id: 3, seq: 42, robot_time_ms: 0, message: Message::Command(cmd) }, &mut out)
///     .unwrap();
/// // Payload: Command (5), SetWheelSpeeds (4), zigzag varints 200, 199, 0.
/// assert_eq!(out[17..22], [5, 4, 200, 199, 0]);
/// assert_eq!(out.len(), 17 + 5 + 4);
/// ```
pub fn encode(frame: &Frame, out: &mut Vec<u8>) -> Result<(), EncodeError> {
    frame.message.validate()?;
    let start = out.len();
    out.resize(start + HEADER_LEN, 0);
    if let Err(e) = bincode::serde::encode_into_std_write(&frame.message, out, BINCODE_CONFIG) {
        out.truncate(start);
        return Err(e.into());
    }
    let len = out.len() - start - HEADER_LEN;
    if len > MAX_PAYLOAD_LEN {
        out.truncate(start);
        return Err(EncodeError::PayloadTooLong {
            len,
            max: MAX_PAYLOAD_LEN,
        });
    }
    let header = Header {
        payload_len: len as u16,
        msg_type: frame.message.message_type() as u8,
        robot_id: frame.robot_id,
        seq: frame.seq,
        robot_time_ms: frame.robot_time_ms,
    };
    header.write(
        (&mut out[start..start + HEADER_LEN])
            .try_into()
            .expect("header slice has HEADER_LEN bytes"),
    );
    let crc = crc32c(&out[start..]);
    out.extend_from_slice(&crc.to_le_bytes());
    Ok(())
}

/// The decoded fixed header (without the sync and its CRC).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Header {
    pub payload_len: u16,
    pub msg_type: u8,
    pub robot_id: u16,
    pub seq: u32,
    pub robot_time_ms: u32,
}

impl Header {
    /// Write sync, fields and header CRC.
    fn write(&self, out: &mut [u8; HEADER_LEN]) {
        out[0..2].copy_from_slice(&SYNC);
        out[2..4].copy_from_slice(&self.payload_len.to_le_bytes());
        out[4] = self.msg_type;
        out[5..7].copy_from_slice(&self.robot_id.to_le_bytes());
        out[7..11].copy_from_slice(&self.seq.to_le_bytes());
        out[11..15].copy_from_slice(&self.robot_time_ms.to_le_bytes());
        let crc = crc16(&out[..HEADER_CRC_AT]);
        out[HEADER_CRC_AT..].copy_from_slice(&crc.to_le_bytes());
    }

    /// Parse a header whose sync has already been matched; `None` when its
    /// CRC-16 does not match.
    pub(crate) fn parse(bytes: &[u8; HEADER_LEN]) -> Option<Header> {
        let stored = u16::from_le_bytes([bytes[15], bytes[16]]);
        if crc16(&bytes[..HEADER_CRC_AT]) != stored {
            return None;
        }
        let u32_at =
            |i: usize| u32::from_le_bytes([bytes[i], bytes[i + 1], bytes[i + 2], bytes[i + 3]]);
        Some(Header {
            payload_len: u16::from_le_bytes([bytes[2], bytes[3]]),
            msg_type: bytes[4],
            robot_id: u16::from_le_bytes([bytes[5], bytes[6]]),
            seq: u32_at(7),
            robot_time_ms: u32_at(11),
        })
    }
}

/// Decode and check a payload whose frame CRC has matched: it must be one
/// bincode [`Message`] using every byte, of the type the header names, and
/// within the message's field bounds.
pub(crate) fn decode_payload(msg_type: u8, payload: &[u8]) -> Option<Message> {
    let expected = MessageType::from_u8(msg_type)?;
    let (message, used): (Message, usize) =
        bincode::serde::decode_from_slice(payload, BINCODE_CONFIG).ok()?;
    (used == payload.len() && message.message_type() == expected && message.validate().is_ok())
        .then_some(message)
}
