//! The robot -> server frame: payload, CRC nibbles, end of frame.
//!
//! The firmware's `HC05::printBufferCRC` writes the C string in its buffer
//! byte by byte (the payload, which by convention ends in `\n\r`), then the
//! CRC-16 of those bytes as four raw bytes holding one nibble each, most
//! significant first (`putc((checksum >> (4 * (3 - j))) & 0x0F)`), then
//! `\r\n`. The nibble bytes are binary, so they may equal `\n` (0x0A) or
//! `\r` (0x0D): a reader must not treat them as line ends.

use super::crc::crc16;

/// The last two bytes of every firmware payload, covered by the CRC.
pub const PAYLOAD_END: [u8; 2] = *b"\n\r";

/// The two bytes that close a frame, after the CRC nibbles.
pub const FRAME_END: [u8; 2] = *b"\r\n";

/// Bytes that follow a payload: four CRC nibbles and [`FRAME_END`].
pub const TRAILER_LEN: usize = 6;

/// Size of the firmware's transmit buffer (`BUFFER_SIZE` in HC05.h).
/// `printBufferCRC` sends at most this many payload bytes.
pub const FIRMWARE_BUFFER_SIZE: usize = 512;

/// The longest payload, including its `\n\r`, that the firmware's `sprintf`
/// can leave in its buffer as a terminated C string, and so the longest one
/// the encoders write.
pub const MAX_FIRMWARE_PAYLOAD: usize = FIRMWARE_BUFFER_SIZE - 1;

/// Append `payload` as one frame: the payload bytes verbatim, the four CRC
/// nibble bytes and `\r\n`, exactly as the firmware's `printBufferCRC` does.
///
/// The payload is not checked: a frame that a decoder reads back must end in
/// `\n\r`, contain no other `\n`, and be at most the decoder's bound. Use it
/// for raw payloads such as test vectors; [`encode_uplink`](super::encode_uplink)
/// writes typed messages.
///
/// ```
/// use evobot_proto::legacy::encode_frame;
/// let mut out = Vec::new();
/// encode_frame(b"EBOTDEMO\n\r", &mut out);
/// // CRC 0x730B as nibbles 7, 3, 0, B, then CR LF.
/// assert_eq!(&out[10..], &[0x07, 0x03, 0x00, 0x0B, b'\r', b'\n']);
/// ```
pub fn encode_frame(payload: &[u8], out: &mut Vec<u8>) {
    out.reserve(payload.len() + TRAILER_LEN);
    out.extend_from_slice(payload);
    push_trailer(crc16(payload), out);
}

/// Append the four nibble bytes of `crc`, most significant first, and `\r\n`.
pub(crate) fn push_trailer(crc: u16, out: &mut Vec<u8>) {
    out.extend_from_slice(&[
        (crc >> 12) as u8 & 0x0F,
        (crc >> 8) as u8 & 0x0F,
        (crc >> 4) as u8 & 0x0F,
        crc as u8 & 0x0F,
        FRAME_END[0],
        FRAME_END[1],
    ]);
}

/// What the bytes after a payload's `\n` say.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Tail {
    /// Fewer than 7 bytes so far, all plausible.
    Incomplete,
    /// The byte at this offset (0 = the one right after the `\n`) cannot be
    /// part of a trailer.
    Invalid(usize),
    /// `\r`, four nibbles and `\r\n`: the CRC they carry.
    Valid(u16),
}

/// Bytes a frame needs after the `\n` of its payload: the payload's final
/// `\r`, the nibbles and `\r\n`.
pub(crate) const TAIL_LEN: usize = 1 + TRAILER_LEN;

/// Judge the bytes that follow a payload's `\n`.
pub(crate) fn check_tail(after_lf: &[u8]) -> Tail {
    for (k, &b) in after_lf.iter().take(TAIL_LEN).enumerate() {
        let ok = match k {
            0 => b == PAYLOAD_END[1],
            1..=4 => b <= 0x0F,
            5 => b == FRAME_END[0],
            _ => b == FRAME_END[1],
        };
        if !ok {
            return Tail::Invalid(k);
        }
    }
    if after_lf.len() < TAIL_LEN {
        return Tail::Incomplete;
    }
    let n = |i: usize| u16::from(after_lf[i]);
    Tail::Valid(n(1) << 12 | n(2) << 8 | n(3) << 4 | n(4))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tail_states() {
        assert_eq!(check_tail(b""), Tail::Incomplete);
        assert_eq!(check_tail(b"\r\x07\x03"), Tail::Incomplete);
        assert_eq!(check_tail(b"\r\x07\x03\x00\x0B\r\n&"), Tail::Valid(0x730B));
        assert_eq!(check_tail(b"&"), Tail::Invalid(0));
        assert_eq!(check_tail(b"\r\x07\x13"), Tail::Invalid(2));
        assert_eq!(check_tail(b"\r\x0A\x0D\x0A\x0D\r\r"), Tail::Invalid(6));
    }

    #[test]
    fn nibbles_may_be_line_ends() {
        let mut out = Vec::new();
        encode_frame(b"L=100;R=-100;t=500\n\r", &mut out);
        assert_eq!(&out[20..], &[0x03, 0x0A, 0x05, 0x0A, b'\r', b'\n']);
    }
}
