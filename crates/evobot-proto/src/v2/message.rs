//! The v2 message bodies: what a frame's payload carries.
//!
//! A payload is the bincode encoding of one [`Message`]: its variant index
//! (a varint, one byte for every current variant) followed by the variant's
//! fields in declaration order. The header repeats the variant index as the
//! message type byte so that a receiver can route a frame without decoding
//! it; the two must agree. **Variants and fields are wire format: append new
//! ones at the end, never reorder.**

use serde::{Deserialize, Serialize};

use super::frame::EncodeError;
use crate::message::{Command, Reply, SensorPacket};

/// The longest robot name or firmware string in a [`Hello`], in bytes.
pub const MAX_NAME_LEN: usize = 32;

/// The set of protocol versions a peer speaks, as a bit set: bit `v` set
/// means version `v` is supported (versions 0..=31).
///
/// ```
/// use evobot_proto::v2::VersionSet;
/// let robot = VersionSet::EMPTY.with(2).with(3);
/// assert!(robot.contains(2) && !robot.contains(1));
/// assert_eq!(robot.highest_common(VersionSet::V2), Some(2));
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
pub struct VersionSet(pub u32);

impl VersionSet {
    /// No version.
    pub const EMPTY: VersionSet = VersionSet(0);
    /// Just version 2, the one this crate implements.
    pub const V2: VersionSet = VersionSet(1 << 2);

    /// This set plus version `v` (ignored when `v > 31`).
    ///
    /// ```
    /// use evobot_proto::v2::VersionSet;
    /// assert_eq!(VersionSet::EMPTY.with(2), VersionSet::V2);
    /// assert_eq!(VersionSet::EMPTY.with(40), VersionSet::EMPTY);
    /// ```
    pub const fn with(self, v: u8) -> VersionSet {
        if v < 32 {
            VersionSet(self.0 | (1 << v))
        } else {
            self
        }
    }

    /// Whether version `v` is in the set.
    ///
    /// ```
    /// assert!(evobot_proto::v2::VersionSet::V2.contains(2));
    /// ```
    pub const fn contains(self, v: u8) -> bool {
        v < 32 && self.0 & (1 << v) != 0
    }

    /// The highest version in both sets, the one a server chooses.
    ///
    /// ```
    /// use evobot_proto::v2::VersionSet;
    /// let server = VersionSet::V2.with(3);
    /// assert_eq!(VersionSet(u32::MAX).highest_common(server), Some(3));
    /// assert_eq!(VersionSet::EMPTY.highest_common(server), None);
    /// ```
    pub const fn highest_common(self, other: VersionSet) -> Option<u8> {
        let common = self.0 & other.0;
        if common == 0 {
            None
        } else {
            Some(31 - common.leading_zeros() as u8)
        }
    }
}

/// A robot's introduction, sent first on a link and repeated until a
/// [`HelloAck`] arrives.
///
/// ```
/// use evobot_proto::v2::{Hello, VersionSet};
/// let hello = Hello { versions: VersionSet::V2, name: "evobot-3".into(), ..Hello::default() };
/// assert!(hello.name.len() <= evobot_proto::v2::MAX_NAME_LEN);
/// ```
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Hello {
    /// The protocol versions the robot speaks.
    pub versions: VersionSet,
    /// Human-readable robot name, at most [`MAX_NAME_LEN`] bytes of UTF-8.
    pub name: String,
    /// Firmware identification, at most [`MAX_NAME_LEN`] bytes of UTF-8.
    pub firmware: String,
    /// The period at which the robot streams sensor packets, ms (0: it only
    /// sends them on request).
    pub packet_period_ms: u32,
    /// The longest payload the robot can receive, bytes (at most
    /// [`MAX_PAYLOAD_LEN`](super::MAX_PAYLOAD_LEN); servers must not send
    /// longer ones).
    pub max_payload: u16,
}

/// The server's answer to a [`Hello`]: the session's parameters.
///
/// ```
/// use evobot_proto::v2::HelloAck;
/// let ack = HelloAck { version: 2, robot_id: 3, heartbeat_ms: 500, timeout_ms: 2_000 };
/// assert!(ack.timeout_ms > ack.heartbeat_ms);
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct HelloAck {
    /// The chosen protocol version: the highest both sides support.
    pub version: u8,
    /// The robot id the robot uses in every later frame: normally the one
    /// its Hello carried; the server may reassign it to resolve a clash.
    pub robot_id: u16,
    /// Each side sends a [`Message::Heartbeat`] when it has sent nothing
    /// else for this many ms.
    pub heartbeat_ms: u32,
    /// A side that has received no valid frame for this many ms considers
    /// the link lost (the robot then stops its motors and says Hello again).
    pub timeout_ms: u32,
}

/// How a robot disposed of a command.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum AckStatus {
    /// Executed.
    Ok,
    /// Already executed (the frame is a retransmission with a sequence
    /// number seen before): not executed again.
    Duplicate,
    /// Arguments out of range (a motor scale outside 1..=100, for example):
    /// not executed.
    InvalidArgument,
    /// The robot does not implement this command.
    Unsupported,
    /// The robot cannot execute it now (calibration running, for example).
    Busy,
}

/// A robot's acknowledgement of one [`Message::Command`] frame.
///
/// ```
/// use evobot_proto::message::Reply;
/// use evobot_proto::v2::{AckStatus, CommandAck};
/// let ack = CommandAck { acked_seq: 42, status: AckStatus::Ok, reply: Some(Reply::Yaw(12.5)) };
/// assert_eq!(ack.acked_seq, 42);
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CommandAck {
    /// The sequence number of the command frame acknowledged.
    pub acked_seq: u32,
    /// What the robot did with it.
    pub status: AckStatus,
    /// The command's answer, for commands that have one (a reading, an
    /// echo of new settings).
    pub reply: Option<Reply>,
}

/// Why a side closes the session.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum ByeReason {
    /// Orderly shutdown.
    Shutdown,
    /// No protocol version in common (server to robot, answering a Hello).
    NoCommonVersion,
    /// The peer was silent for longer than the timeout.
    Timeout,
    /// Anything else.
    Other,
}

/// The type byte of a frame header: the index of the [`Message`] variant.
///
/// ```
/// use evobot_proto::v2::{Message, MessageType};
/// assert_eq!(Message::Heartbeat.message_type(), MessageType::Heartbeat);
/// assert_eq!(MessageType::from_u8(2), Some(MessageType::Heartbeat));
/// assert_eq!(MessageType::from_u8(200), None);
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum MessageType {
    /// [`Message::Hello`], robot to server.
    Hello = 0,
    /// [`Message::HelloAck`], server to robot.
    HelloAck = 1,
    /// [`Message::Heartbeat`], both ways.
    Heartbeat = 2,
    /// [`Message::Sensor`], robot to server.
    Sensor = 3,
    /// [`Message::Reply`], robot to server.
    Reply = 4,
    /// [`Message::Command`], server to robot.
    Command = 5,
    /// [`Message::CommandAck`], robot to server.
    CommandAck = 6,
    /// [`Message::Bye`], both ways.
    Bye = 7,
}

impl MessageType {
    /// Every type, in type-byte order.
    pub const ALL: [MessageType; 8] = [
        MessageType::Hello,
        MessageType::HelloAck,
        MessageType::Heartbeat,
        MessageType::Sensor,
        MessageType::Reply,
        MessageType::Command,
        MessageType::CommandAck,
        MessageType::Bye,
    ];

    /// The type with this type byte, if any.
    ///
    /// ```
    /// use evobot_proto::v2::MessageType;
    /// assert_eq!(MessageType::from_u8(5), Some(MessageType::Command));
    /// assert_eq!(MessageType::from_u8(8), None);
    /// ```
    pub fn from_u8(byte: u8) -> Option<MessageType> {
        MessageType::ALL.get(usize::from(byte)).copied()
    }

    /// Whether a robot may send this type.
    ///
    /// ```
    /// use evobot_proto::v2::MessageType;
    /// assert!(MessageType::Sensor.sent_by_robot() && !MessageType::Command.sent_by_robot());
    /// ```
    pub fn sent_by_robot(self) -> bool {
        !matches!(self, MessageType::HelloAck | MessageType::Command)
    }

    /// Whether a server may send this type.
    ///
    /// ```
    /// use evobot_proto::v2::MessageType;
    /// assert!(MessageType::Command.sent_by_server() && !MessageType::Sensor.sent_by_server());
    /// ```
    pub fn sent_by_server(self) -> bool {
        matches!(
            self,
            MessageType::HelloAck
                | MessageType::Command
                | MessageType::Heartbeat
                | MessageType::Bye
        )
    }
}

/// A v2 message body.
///
/// ```
/// use evobot_proto::message::Command;
/// use evobot_proto::v2::{Message, MessageType};
/// let m = Message::Command(Command::Stop);
/// assert_eq!(m.message_type(), MessageType::Command);
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Message {
    /// Robot to server: introduction and supported versions.
    Hello(Hello),
    /// Server to robot: chosen version and session parameters.
    HelloAck(HelloAck),
    /// Both ways: "still here" when there has been nothing else to send.
    Heartbeat,
    /// Robot to server: one sensor packet, unquantised.
    Sensor(SensorPacket),
    /// Robot to server: an answer not tied to a command (a boot-shell or log
    /// line, for example); answers to commands travel in [`CommandAck`].
    Reply(Reply),
    /// Server to robot: a command; the frame's sequence number identifies it.
    Command(Command),
    /// Robot to server: acknowledgement of a command frame.
    CommandAck(CommandAck),
    /// Both ways: the session ends.
    Bye(ByeReason),
}

impl Message {
    /// The header type byte of this message.
    ///
    /// ```
    /// use evobot_proto::v2::{ByeReason, Message, MessageType};
    /// assert_eq!(Message::Bye(ByeReason::Shutdown).message_type() as u8, 7);
    /// assert_eq!(Message::Heartbeat.message_type(), MessageType::Heartbeat);
    /// ```
    pub fn message_type(&self) -> MessageType {
        match self {
            Message::Hello(_) => MessageType::Hello,
            Message::HelloAck(_) => MessageType::HelloAck,
            Message::Heartbeat => MessageType::Heartbeat,
            Message::Sensor(_) => MessageType::Sensor,
            Message::Reply(_) => MessageType::Reply,
            Message::Command(_) => MessageType::Command,
            Message::CommandAck(_) => MessageType::CommandAck,
            Message::Bye(_) => MessageType::Bye,
        }
    }

    /// Check the field bounds that the encoding alone does not enforce.
    /// The encoder refuses, and the decoder rejects (as Parse), a message
    /// that fails this.
    ///
    /// ```
    /// use evobot_proto::v2::{Hello, Message};
    /// let long = Message::Hello(Hello { name: "x".repeat(40), ..Hello::default() });
    /// assert!(long.validate().is_err());
    /// assert!(Message::Heartbeat.validate().is_ok());
    /// ```
    pub fn validate(&self) -> Result<(), EncodeError> {
        if let Message::Hello(hello) = self {
            for (field, value) in [
                ("Hello.name", &hello.name),
                ("Hello.firmware", &hello.firmware),
            ] {
                if value.len() > MAX_NAME_LEN {
                    return Err(EncodeError::FieldTooLong {
                        field,
                        len: value.len(),
                        max: MAX_NAME_LEN,
                    });
                }
            }
        }
        Ok(())
    }
}
