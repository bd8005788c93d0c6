//! Serial links through the `serialport` crate, bridged into tokio.
//!
//! `serialport` offers blocking reads with a timeout, so each open port gets
//! two small threads: one copies port -> stream, one stream -> port. A real
//! fleet has a handful of serial robots (the thesis's swarm demo had 6), so
//! two threads per port cost nothing, and the server's link task sees the
//! same `AsyncRead + AsyncWrite` stream as for TCP.

use std::io::{self, Read, Write};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use serialport::{SerialPort, TTYPort};
use tokio::io::{AsyncReadExt, AsyncWriteExt, DuplexStream};

/// The EvoBot's UART rate (HC-05/06 Bluetooth module, firmware `BT_BAUD_RATE`).
pub const EVOBOT_BAUD: u32 = 115_200;

/// How long a blocking port read waits before checking whether the stream
/// side has gone away.
const READ_TIMEOUT: Duration = Duration::from_millis(50);

/// Bytes the in-memory pipe between the port threads and the link task holds.
const PIPE_BYTES: usize = 16 * 1024;

/// Errors opening or bridging a serial port.
#[derive(Debug, thiserror::Error)]
pub enum SerialError {
    /// The port could not be opened or configured.
    #[error("serial port {path}: {source}")]
    Open {
        /// Device path.
        path: String,
        /// Cause.
        #[source]
        source: serialport::Error,
    },
    /// A pseudo-terminal pair could not be created.
    #[error("pseudo-terminal pair: {0}")]
    Pty(#[source] serialport::Error),
    /// Bridging threads could not be started.
    #[error("serial bridge: {0}")]
    Io(#[from] io::Error),
    /// No tokio runtime is running on this thread.
    #[error("a serial link must be opened inside a tokio runtime")]
    NoRuntime,
}

/// A serial port seen as a tokio byte stream.
///
/// Dropping it (or the port failing) ends both bridge threads.
#[derive(Debug)]
pub struct SerialLink {
    stream: DuplexStream,
    name: String,
}

impl SerialLink {
    /// Bridge an already open port, e.g. one end of a [`pty_pair`].
    ///
    /// Must be called inside a tokio runtime.
    pub fn from_port(
        port: Box<dyn SerialPort>,
        name: impl Into<String>,
    ) -> Result<Self, SerialError> {
        let handle = tokio::runtime::Handle::try_current().map_err(|_| SerialError::NoRuntime)?;
        let name = name.into();
        let (user, bridge) = tokio::io::duplex(PIPE_BYTES);
        let (mut from_stream, mut to_stream) = tokio::io::split(bridge);
        let closed = Arc::new(AtomicBool::new(false));

        let mut reader = port.try_clone().map_err(|source| SerialError::Open {
            path: name.clone(),
            source,
        })?;
        let mut writer = port;
        reader
            .set_timeout(READ_TIMEOUT)
            .map_err(|source| SerialError::Open {
                path: name.clone(),
                source,
            })?;

        let h = handle.clone();
        let c = Arc::clone(&closed);
        std::thread::Builder::new()
            .name(format!("serial-rx {name}"))
            .spawn(move || {
                let mut buf = [0u8; 512];
                while !c.load(Ordering::Relaxed) {
                    match reader.read(&mut buf) {
                        Ok(0) => break,
                        Ok(n) => {
                            if h.block_on(to_stream.write_all(&buf[..n])).is_err() {
                                break;
                            }
                        }
                        Err(e) if e.kind() == io::ErrorKind::TimedOut => continue,
                        Err(e) if e.kind() == io::ErrorKind::Interrupted => continue,
                        // The device went away (a Bluetooth link dropped):
                        // end the stream so the server sees a disconnection.
                        Err(_) => break,
                    }
                }
                c.store(true, Ordering::Relaxed);
                let _ = h.block_on(to_stream.shutdown());
            })?;

        let c = closed;
        std::thread::Builder::new()
            .name(format!("serial-tx {name}"))
            .spawn(move || {
                let mut buf = [0u8; 512];
                loop {
                    match handle.block_on(from_stream.read(&mut buf)) {
                        Ok(0) | Err(_) => break,
                        Ok(n) => {
                            if writer
                                .write_all(&buf[..n])
                                .and_then(|()| writer.flush())
                                .is_err()
                            {
                                break;
                            }
                        }
                    }
                    if c.load(Ordering::Relaxed) {
                        break;
                    }
                }
                c.store(true, Ordering::Relaxed);
            })?;

        Ok(Self { stream: user, name })
    }

    /// The port's name (its device path where it has one).
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The byte stream, for a link task.
    pub fn into_stream(self) -> DuplexStream {
        self.stream
    }
}

/// Open the tty at `path` at `baud`, 8N1, no flow control, exclusively, and
/// bridge it.
///
/// ```no_run
/// # async fn f() -> Result<(), evobot_proto::link::SerialError> {
/// let link = evobot_proto::link::open_serial("/dev/rfcomm0", evobot_proto::link::serial::EVOBOT_BAUD)?;
/// # drop(link); Ok(()) }
/// ```
pub fn open_serial(path: &str, baud: u32) -> Result<SerialLink, SerialError> {
    let port = serialport::new(path, baud)
        .data_bits(serialport::DataBits::Eight)
        .parity(serialport::Parity::None)
        .stop_bits(serialport::StopBits::One)
        .flow_control(serialport::FlowControl::None)
        .timeout(READ_TIMEOUT)
        .open()
        .map_err(|source| SerialError::Open {
            path: path.to_string(),
            source,
        })?;
    SerialLink::from_port(port, path)
}

/// A pseudo-terminal pair, a real tty for tests and for a virtual robot that
/// a server opens by path: returns the master end and the slave end with its
/// device path (e.g. `/dev/pts/3`).
///
/// Keep the slave end alive while the master is used: once every slave
/// descriptor is closed, reads on the master fail.
///
/// ```
/// let (master, slave, path) = evobot_proto::link::pty_pair().unwrap();
/// assert!(path.starts_with("/dev/"));
/// # drop((master, slave));
/// ```
pub fn pty_pair() -> Result<(TTYPort, TTYPort, String), SerialError> {
    let (master, slave) = TTYPort::pair().map_err(SerialError::Pty)?;
    let path = slave.name().unwrap_or_default();
    Ok((master, slave, path))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn bytes_cross_a_pty_pair_both_ways() {
        let (master, slave, path) = pty_pair().unwrap();
        let a = SerialLink::from_port(Box::new(master), "master").unwrap();
        let b = SerialLink::from_port(Box::new(slave), path).unwrap();
        let mut a = a.into_stream();
        let mut b = b.into_stream();
        // Every byte value, CR and LF included: the tty is raw.
        let msg: Vec<u8> = (0..=255u8).collect();
        a.write_all(&msg).await.unwrap();
        let mut got = vec![0u8; msg.len()];
        tokio::time::timeout(Duration::from_secs(5), b.read_exact(&mut got))
            .await
            .unwrap()
            .unwrap();
        assert_eq!(got, msg);
        b.write_all(b"&\n\r").await.unwrap();
        let mut back = [0u8; 3];
        tokio::time::timeout(Duration::from_secs(5), a.read_exact(&mut back))
            .await
            .unwrap()
            .unwrap();
        assert_eq!(&back, b"&\n\r");
    }
}
