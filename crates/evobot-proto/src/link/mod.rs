//! Thin transports that carry a codec's bytes: TCP for simulated fleets on
//! one machine, serial ports for real robots (a Bluetooth SPP tty such as
//! `/dev/rfcomm0`, or a USB UART such as `/dev/ttyUSB0`, at 115200 baud, as
//! in thesis appendix A.2.2).
//!
//! Both end up as a tokio byte stream (`AsyncRead + AsyncWrite`), so the
//! server's per-link task does not care which it has. The codecs never see a
//! transport: they get bytes (see [`crate::session`]).

pub mod serial;
pub mod tcp;

pub use serial::{SerialError, SerialLink, open_serial, pty_pair};
pub use tcp::connect_tcp;

/// A byte stream a link task can read from and write to.
pub trait ByteStream:
    tokio::io::AsyncRead + tokio::io::AsyncWrite + Unpin + Send + 'static
{
}

impl<T: tokio::io::AsyncRead + tokio::io::AsyncWrite + Unpin + Send + 'static> ByteStream for T {}
