//! Typed errors of the legacy codec.
//!
//! Decoding never fails (bad input is counted in
//! [`RejectCounts`](crate::reject::RejectCounts)); only encoding a message the
//! firmware could not have sent, or the robot could not read, is an error,
//! and so is building a decoder with an unusable bound.

use thiserror::Error;

/// Why a message cannot be written in the legacy encoding.
///
/// An encoder that returns an error leaves its output buffer as it was.
///
/// ```
/// use evobot_proto::legacy::{encode_uplink, EncodeError};
/// use evobot_proto::message::{Reply, Uplink};
/// let mut out = Vec::new();
/// let err = encode_uplink(&Uplink::Reply(Reply::Yaw(f64::NAN)), &mut out).unwrap_err();
/// assert!(matches!(err, EncodeError::NonFinite { field: "yaw", .. }));
/// assert!(out.is_empty());
/// ```
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum EncodeError {
    /// A float field is NaN or infinite. C's `printf` would print `nan` or
    /// `inf`, which no reader of the protocol expects, so the encoder refuses.
    #[error("field `{field}` is not finite: {value}")]
    NonFinite {
        /// The field's name.
        field: &'static str,
        /// The offending value.
        value: f64,
    },
    /// The payload text would not fit the firmware's transmit buffer
    /// (`HC05::buffer`, 512 bytes including the C string terminator).
    #[error("payload of {len} bytes exceeds the firmware's limit of {max} bytes")]
    TooLong {
        /// The payload length in bytes, including its `\n\r`.
        len: usize,
        /// The largest payload the firmware can send.
        max: usize,
    },
    /// A [`Reply::Text`](crate::message::Reply::Text) that the decoder would
    /// not give back as the same text: it is empty, contains a line feed
    /// (the payload delimiter) or a NUL, or reads as one of the firmware's typed
    /// replies (for example `"EBOTDEMO"` or anything starting with `"&"`).
    #[error("text reply {text:?} cannot be framed: {reason}")]
    AmbiguousText {
        /// The text.
        text: String,
        /// Why it cannot be sent as text.
        reason: &'static str,
    },
    /// A command argument the firmware would misread or ignore: its
    /// `ros_get_cmd` reads at most 8 characters per number (its `q_pow10`
    /// table stops at 10^7), and `M`, `K` and `k` ignore non-positive values
    /// (and `M` values above 100).
    #[error("argument `{field}` = {value} is outside {min}..={max}")]
    OutOfRange {
        /// The argument's name.
        field: &'static str,
        /// The offending value.
        value: i64,
        /// The smallest accepted value.
        min: i64,
        /// The largest accepted value.
        max: i64,
    },
}

/// A decoder bound that cannot work.
///
/// ```
/// use evobot_proto::legacy::{LimitsError, UplinkLimits};
/// assert!(matches!(UplinkLimits::new(1), Err(LimitsError::MaxPayload { .. })));
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq, Error)]
#[non_exhaustive]
pub enum LimitsError {
    /// The payload bound is outside the accepted range.
    #[error("max_payload {value} is outside {min}..={max}")]
    MaxPayload {
        /// The value asked for.
        value: usize,
        /// The smallest accepted bound (the shortest firmware payload, `&\n\r`).
        min: usize,
        /// The largest accepted bound.
        max: usize,
    },
}
