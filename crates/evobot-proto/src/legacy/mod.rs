//! The real EvoBot firmware's machine-mode protocol ("legacy").
//!
//! This is what the robots of thesis appendix A.2.2 speak over their
//! HC-05/06 Bluetooth serial link (115200 baud, 8N1), read from the public
//! firmware (`bt_shell_run`, `ros_shell_connection`, `ros_get_cmd`,
//! `print_all`, `HC05::printBufferCRC`, `CRC16::calculateCRC16`). The full
//! byte-level description is `docs/protocol.md`, section 1.
//!
//! - Robot -> server: frames of an ASCII payload ending in `\n\r`, its
//!   CRC-16/UMTS as four raw nibble bytes (most significant first, values
//!   0x00..=0x0F, so possibly equal to `\n` or `\r`) and `\r\n`. Written by
//!   [`encode_uplink`] / [`encode_frame`], read by [`UplinkDecoder`].
//! - Server -> robot: ASCII commands without CRC, one key character and
//!   `;`-terminated decimal arguments. Written by [`encode_command`], read
//!   the firmware's way by [`CommandDecoder`] (for a virtual robot).
//!
//! Everything is sans-IO: bytes in, messages out, no sockets, threads or
//! clocks (the firmware's one-second argument timeout is an explicit call,
//! [`CommandDecoder::timeout`]).
//!
//! ```
//! use evobot_proto::legacy::{encode_command, encode_uplink, CommandDecoder, UplinkDecoder};
//! use evobot_proto::message::{Command, Reply, SensorPacket, Uplink};
//!
//! // Server side: ask for one packet.
//! let mut to_robot = Vec::new();
//! encode_command(&Command::EnterMachineMode, &mut to_robot)?;
//! encode_command(&Command::RequestSensors, &mut to_robot)?;
//!
//! // Robot side: read the commands as the firmware does, and answer.
//! let mut robot = CommandDecoder::new();
//! robot.feed(&to_robot);
//! let mut to_server = Vec::new();
//! while let Some(cmd) = robot.poll() {
//!     let answer = match cmd {
//!         Command::EnterMachineMode => Uplink::Reply(Reply::MachineMode),
//!         _ => Uplink::Sensor(SensorPacket { time_ms: 96, ir_mm: [-1, 300, -1], ..Default::default() }),
//!     };
//!     encode_uplink(&answer, &mut to_server)?;
//! }
//!
//! // Server side again: decode the frames, in whatever pieces they arrive.
//! let mut server = UplinkDecoder::default();
//! for chunk in to_server.chunks(7) {
//!     server.feed(chunk);
//! }
//! assert_eq!(server.poll(), Some(Uplink::Reply(Reply::MachineMode)));
//! assert!(matches!(server.poll(), Some(Uplink::Sensor(p)) if p.ir_mm[1] == 300));
//! assert_eq!(server.rejects().total(), 0);
//! # Ok::<(), evobot_proto::legacy::EncodeError>(())
//! ```

mod command;
mod crc;
mod decoder;
mod error;
mod frame;
mod text;
mod uplink;

pub use command::{CommandDecoder, MAX_ARG_BYTES, Mode, encode_command};
pub use crc::crc16;
pub use decoder::{UplinkDecoder, UplinkLimits};
pub use error::{EncodeError, LimitsError};
pub use frame::{
    FIRMWARE_BUFFER_SIZE, FRAME_END, MAX_FIRMWARE_PAYLOAD, PAYLOAD_END, TRAILER_LEN, encode_frame,
};
pub use uplink::encode_uplink;
