//! TCP links: one connection per robot, as one serial port per robot on the
//! real star topology.

use std::io;
use std::net::SocketAddr;

use tokio::net::TcpStream;

/// Connect to `addr` with Nagle's algorithm off: packets are small and
/// latency matters more than the few bytes of header saved by batching.
///
/// ```no_run
/// # async fn f() -> std::io::Result<()> {
/// let stream = evobot_proto::link::connect_tcp("127.0.0.1:7070".parse().unwrap()).await?;
/// # drop(stream); Ok(()) }
/// ```
pub async fn connect_tcp(addr: SocketAddr) -> io::Result<TcpStream> {
    let stream = TcpStream::connect(addr).await?;
    stream.set_nodelay(true)?;
    Ok(stream)
}
