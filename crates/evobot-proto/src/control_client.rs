//! A client of the server's control port (feature `net`): the one way this
//! workspace's tools, examples and tests talk to a running `evobot-server`.
//!
//! One connection carries any number of exchanges: a [`Request`] as one
//! JSON line out, one [`Response`] line back. Every exchange is bounded by
//! the client's timeout, and an answer line by [`MAX_RESPONSE_LINE`]
//! bytes, so a stalled or hostile server costs a typed [`ClientError`],
//! never a hang or an unbounded allocation.
//!
//! ```no_run
//! # async fn demo() -> Result<(), evobot_proto::control_client::ClientError> {
//! use evobot_proto::control_client::ControlClient;
//! use evobot_proto::message::Command;
//! use std::time::Duration;
//!
//! let addr = "127.0.0.1:7070".parse().unwrap();
//! let mut c = ControlClient::connect(addr, Duration::from_secs(2)).await?;
//! let status = c.status().await?;
//! println!("{} robots", status.robots_total);
//! c.send(3, Command::SetWheelSpeeds { left_mm_s: 100, right_mm_s: 100, stop_after_ms: 0 })
//!     .await?;
//! # Ok(()) }
//! ```

use std::net::SocketAddr;
use std::time::Duration;

use thiserror::Error;
use tokio::io::{AsyncBufReadExt, AsyncReadExt, AsyncWriteExt, BufReader};
use tokio::net::TcpStream;
use tokio::net::tcp::{OwnedReadHalf, OwnedWriteHalf};
use tokio::time::{Instant, timeout};

use crate::control::{
    Addressed, FleetStatus, LatestRow, MAX_BATCH, MAX_STATUS_ROWS, Refusal, Request, Response,
    RobotStatus,
};
use crate::fleet::{Latest, RobotId};
use crate::message::{Command, Reply};

/// Longest answer line accepted: a full page of [`MAX_STATUS_ROWS`] status
/// rows is well below it.
pub const MAX_RESPONSE_LINE: usize = 8 * 1024 * 1024;

/// Most pages [`ControlClient::all_robots`] reads before it gives up (a
/// server whose `next` never ends would otherwise loop forever).
pub const MAX_PAGES: usize = 1 << 16;

/// Why a control exchange failed.
#[derive(Debug, Error)]
pub enum ClientError {
    /// The TCP connection could not be opened.
    #[error("cannot connect to the control port {addr}: {source}")]
    Connect {
        /// The address tried.
        addr: SocketAddr,
        /// The cause.
        source: std::io::Error,
    },
    /// Reading or writing the connection failed.
    #[error("control connection: {0}")]
    Io(#[from] std::io::Error),
    /// An exchange took longer than the client's timeout.
    #[error("no answer to {op} within {timeout:?}")]
    Timeout {
        /// The request's operation.
        op: &'static str,
        /// The bound.
        timeout: Duration,
    },
    /// The server closed the connection instead of answering.
    #[error("the server closed the control connection")]
    Closed,
    /// An answer line longer than [`MAX_RESPONSE_LINE`].
    #[error("answer longer than {MAX_RESPONSE_LINE} bytes")]
    TooLong,
    /// An answer that is not a [`Response`].
    #[error("answer {line:?} is not a control response: {source}")]
    Json {
        /// The line (truncated to 200 characters).
        line: String,
        /// The cause.
        source: serde_json::Error,
    },
    /// The server answered with an error.
    #[error("the server refused {op}: {message}")]
    Refused {
        /// The request's operation.
        op: &'static str,
        /// The server's message.
        message: String,
    },
    /// A response of the wrong kind for the request.
    #[error("unexpected answer to {op}: {got}")]
    Unexpected {
        /// The request's operation.
        op: &'static str,
        /// The answer, debug-printed.
        got: String,
    },
    /// A command reached fewer robots than asked.
    #[error("{command} queued for {robots} robots, expected {expected}")]
    NotQueued {
        /// The command, debug-printed.
        command: String,
        /// Robots reached.
        robots: usize,
        /// Robots asked for.
        expected: usize,
    },
    /// [`ControlClient::wait_for`] gave up.
    #[error("timed out after {after:?} waiting for {what}")]
    WaitTimedOut {
        /// What was waited for.
        what: String,
        /// How long.
        after: Duration,
    },
    /// [`ControlClient::all_robots`] read [`MAX_PAGES`] pages without an end.
    #[error("the robot list did not end after {MAX_PAGES} pages")]
    EndlessPages,
}

/// A connection to a server's control port.
pub struct ControlClient {
    reader: BufReader<OwnedReadHalf>,
    writer: OwnedWriteHalf,
    timeout: Duration,
    token: Option<String>,
    line: Vec<u8>,
}

fn op_of(req: &Request) -> &'static str {
    match req {
        Request::Status => "status",
        Request::Latest { .. } => "latest",
        Request::Send { .. } => "send",
        Request::Robots { .. } => "robots",
        Request::LatestMany { .. } => "latest_many",
        Request::SendMany { .. } => "send_many",
        Request::Shutdown => "shutdown",
    }
}

impl ControlClient {
    /// Connects to `addr`; every later exchange (and the connection
    /// itself) is bounded by `timeout`.
    pub async fn connect(addr: SocketAddr, timeout_each: Duration) -> Result<Self, ClientError> {
        let stream = match timeout(timeout_each, TcpStream::connect(addr)).await {
            Ok(Ok(s)) => s,
            Ok(Err(source)) => return Err(ClientError::Connect { addr, source }),
            Err(_) => {
                return Err(ClientError::Timeout {
                    op: "connect",
                    timeout: timeout_each,
                });
            }
        };
        stream.set_nodelay(true)?;
        let (r, writer) = stream.into_split();
        Ok(ControlClient {
            reader: BufReader::new(r),
            writer,
            timeout: timeout_each,
            token: None,
            line: Vec::new(),
        })
    }

    /// Sends `token` with every request (a server started with a control
    /// token refuses requests without it).
    pub fn with_token(mut self, token: impl Into<String>) -> Self {
        self.token = Some(token.into());
        self
    }

    /// One exchange: `req` out, its answer back, as sent by the server
    /// (a [`Response::Error`] is returned, not turned into an error).
    pub async fn request(&mut self, req: &Request) -> Result<Response, ClientError> {
        let op = op_of(req);
        let mut value = serde_json::to_value(req).map_err(|source| ClientError::Json {
            line: format!("{req:?}"),
            source,
        })?;
        if let Some(t) = &self.token {
            value["token"] = serde_json::Value::from(t.as_str());
        }
        let mut text = value.to_string();
        text.push('\n');
        let bound = self.timeout;
        let exchange = async {
            self.writer.write_all(text.as_bytes()).await?;
            self.line.clear();
            let mut limited = (&mut self.reader).take(MAX_RESPONSE_LINE as u64 + 1);
            let n = limited.read_until(b'\n', &mut self.line).await?;
            Ok::<usize, std::io::Error>(n)
        };
        let n = match timeout(bound, exchange).await {
            Ok(r) => r?,
            Err(_) => {
                return Err(ClientError::Timeout { op, timeout: bound });
            }
        };
        if n == 0 {
            return Err(ClientError::Closed);
        }
        if !self.line.ends_with(b"\n") {
            return Err(if self.line.len() > MAX_RESPONSE_LINE {
                ClientError::TooLong
            } else {
                ClientError::Closed
            });
        }
        serde_json::from_slice(&self.line).map_err(|source| ClientError::Json {
            line: String::from_utf8_lossy(&self.line)
                .chars()
                .take(200)
                .collect(),
            source,
        })
    }

    /// [`ControlClient::request`], with [`Response::Error`] as
    /// [`ClientError::Refused`].
    async fn ask(&mut self, req: &Request) -> Result<Response, ClientError> {
        match self.request(req).await? {
            Response::Error { message } => Err(ClientError::Refused {
                op: op_of(req),
                message,
            }),
            other => Ok(other),
        }
    }

    /// The fleet's status (robot rows summarised above
    /// [`MAX_STATUS_ROWS`]).
    pub async fn status(&mut self) -> Result<FleetStatus, ClientError> {
        match self.ask(&Request::Status).await? {
            Response::Status(s) => Ok(s),
            other => Err(unexpected("status", other)),
        }
    }

    /// Every robot's status row, read page by page.
    pub async fn all_robots(&mut self) -> Result<Vec<RobotStatus>, ClientError> {
        let (mut rows, mut after) = (Vec::new(), None);
        for _ in 0..MAX_PAGES {
            let req = Request::Robots {
                after,
                limit: MAX_STATUS_ROWS,
            };
            match self.ask(&req).await? {
                Response::Robots { robots, next } => {
                    rows.extend(robots);
                    match next {
                        Some(n) if Some(n) != after => after = Some(n),
                        Some(_) => return Err(ClientError::EndlessPages),
                        None => return Ok(rows),
                    }
                }
                other => return Err(unexpected("robots", other)),
            }
        }
        Err(ClientError::EndlessPages)
    }

    /// A robot's latest sensor packet (`None` before its first) and its
    /// latest other answer.
    pub async fn latest(
        &mut self,
        robot: RobotId,
    ) -> Result<(Option<Latest>, Option<Reply>), ClientError> {
        match self.ask(&Request::Latest { robot }).await? {
            Response::Latest {
                latest, last_reply, ..
            } => Ok((latest, last_reply)),
            other => Err(unexpected("latest", other)),
        }
    }

    /// The latest packet of each robot in `robots`, in that order, in one
    /// round trip per [`MAX_BATCH`] robots (a controller of a large fleet
    /// reads every robot once per tick this way, not one request each).
    ///
    /// An answer whose rows do not match the robots asked is a protocol
    /// error ([`ClientError::Unexpected`]).
    pub async fn latest_many(&mut self, robots: &[RobotId]) -> Result<Vec<LatestRow>, ClientError> {
        let mut out = Vec::with_capacity(robots.len());
        for chunk in robots.chunks(MAX_BATCH) {
            let req = Request::LatestMany {
                robots: chunk.to_vec(),
            };
            match self.ask(&req).await? {
                Response::LatestMany { rows }
                    if rows.len() == chunk.len()
                        && rows.iter().zip(chunk).all(|(r, id)| r.robot == *id) =>
                {
                    out.extend(rows)
                }
                other => return Err(unexpected("latest_many", other)),
            }
        }
        Ok(out)
    }

    /// Queues each command for its robot, in one round trip per
    /// [`MAX_BATCH`] commands; the commands that were not queued (no link,
    /// a full queue), with the server's reason. Unlike [`Self::send`] a
    /// refusal is not an error: one robot's full queue must not stop the
    /// others' commands, and the caller counts what was refused.
    pub async fn send_many(
        &mut self,
        commands: &[(RobotId, Command)],
    ) -> Result<Vec<Refusal>, ClientError> {
        let mut refused = Vec::new();
        for chunk in commands.chunks(MAX_BATCH) {
            let req = Request::SendMany {
                commands: chunk
                    .iter()
                    .map(|&(robot, command)| Addressed { robot, command })
                    .collect(),
            };
            match self.ask(&req).await? {
                Response::SentMany { queued, refused: r } if queued + r.len() == chunk.len() => {
                    refused.extend(r)
                }
                other => return Err(unexpected("send_many", other)),
            }
        }
        Ok(refused)
    }

    /// Queues `command` for `robot`; an error unless it was queued.
    pub async fn send(&mut self, robot: RobotId, command: Command) -> Result<(), ClientError> {
        let robots = self.send_to(Some(robot), command).await?;
        if robots == 1 {
            Ok(())
        } else {
            Err(ClientError::NotQueued {
                command: format!("{command:?}"),
                robots,
                expected: 1,
            })
        }
    }

    /// Queues `command` for `robot`, or for every connected robot when
    /// `None`; how many robots it was queued for.
    pub async fn send_to(
        &mut self,
        robot: Option<RobotId>,
        command: Command,
    ) -> Result<usize, ClientError> {
        match self.ask(&Request::Send { robot, command }).await? {
            Response::Sent { robots } => Ok(robots),
            other => Err(unexpected("send", other)),
        }
    }

    /// Asks the server to stop.
    pub async fn shutdown(&mut self) -> Result<(), ClientError> {
        match self.ask(&Request::Shutdown).await? {
            Response::ShuttingDown => Ok(()),
            other => Err(unexpected("shutdown", other)),
        }
    }

    /// Polls `robot`'s latest packet every `every` until `done` holds, for
    /// at most `within`.
    pub async fn wait_for(
        &mut self,
        robot: RobotId,
        within: Duration,
        every: Duration,
        what: &str,
        done: impl Fn(&Latest) -> bool,
    ) -> Result<(Latest, Option<Reply>), ClientError> {
        let deadline = Instant::now() + within;
        loop {
            if let (Some(l), reply) = self.latest(robot).await?
                && done(&l)
            {
                return Ok((l, reply));
            }
            if Instant::now() >= deadline {
                return Err(ClientError::WaitTimedOut {
                    what: what.to_string(),
                    after: within,
                });
            }
            tokio::time::sleep(every).await;
        }
    }
}

fn unexpected(op: &'static str, got: Response) -> ClientError {
    ClientError::Unexpected {
        op,
        got: format!("{got:?}").chars().take(200).collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tokio::net::TcpListener;

    /// A one-connection fake server that answers every line with `answer`.
    async fn fake(answer: &'static [u8]) -> SocketAddr {
        let l = TcpListener::bind("127.0.0.1:0").await.unwrap();
        let addr = l.local_addr().unwrap();
        tokio::spawn(async move {
            let (s, _) = l.accept().await.unwrap();
            let (r, mut w) = s.into_split();
            let mut lines = BufReader::new(r).lines();
            while let Ok(Some(_)) = lines.next_line().await {
                if w.write_all(answer).await.is_err() {
                    break;
                }
            }
        });
        addr
    }

    const T: Duration = Duration::from_secs(2);

    #[tokio::test]
    async fn a_server_error_is_refused_not_a_value() {
        let addr = fake(b"{\"reply\":\"error\",\"message\":\"unauthorized\"}\n").await;
        let mut c = ControlClient::connect(addr, T).await.unwrap();
        let e = c.status().await.unwrap_err();
        assert!(
            matches!(e, ClientError::Refused { op: "status", .. }),
            "{e}"
        );
    }

    #[tokio::test]
    async fn a_wrong_kind_of_answer_is_unexpected() {
        let addr = fake(b"{\"reply\":\"sent\",\"robots\":0}\n").await;
        let mut c = ControlClient::connect(addr, T).await.unwrap();
        assert!(matches!(
            c.status().await.unwrap_err(),
            ClientError::Unexpected { op: "status", .. }
        ));
        assert!(matches!(
            c.send(1, Command::Stop).await.unwrap_err(),
            ClientError::NotQueued { robots: 0, .. }
        ));
    }

    #[tokio::test]
    async fn garbage_is_a_json_error() {
        let addr = fake(b"hello\n").await;
        let mut c = ControlClient::connect(addr, T).await.unwrap();
        assert!(matches!(
            c.request(&Request::Status).await.unwrap_err(),
            ClientError::Json { .. }
        ));
    }

    #[tokio::test]
    async fn a_silent_server_times_out() {
        let l = TcpListener::bind("127.0.0.1:0").await.unwrap();
        let addr = l.local_addr().unwrap();
        let _hold = tokio::spawn(async move {
            let (s, _) = l.accept().await.unwrap();
            tokio::time::sleep(Duration::from_secs(60)).await;
            drop(s);
        });
        let mut c = ControlClient::connect(addr, Duration::from_millis(100))
            .await
            .unwrap();
        assert!(matches!(
            c.request(&Request::Status).await.unwrap_err(),
            ClientError::Timeout { op: "status", .. }
        ));
    }

    #[tokio::test]
    async fn an_endless_answer_line_is_cut_at_the_bound() {
        let l = TcpListener::bind("127.0.0.1:0").await.unwrap();
        let addr = l.local_addr().unwrap();
        tokio::spawn(async move {
            let (mut s, _) = l.accept().await.unwrap();
            let chunk = vec![b'x'; 64 * 1024];
            while s.write_all(&chunk).await.is_ok() {}
        });
        let mut c = ControlClient::connect(addr, Duration::from_secs(20))
            .await
            .unwrap();
        assert!(matches!(
            c.request(&Request::Status).await.unwrap_err(),
            ClientError::TooLong
        ));
    }

    #[tokio::test]
    async fn a_closed_connection_is_closed() {
        let l = TcpListener::bind("127.0.0.1:0").await.unwrap();
        let addr = l.local_addr().unwrap();
        tokio::spawn(async move {
            let (s, _) = l.accept().await.unwrap();
            drop(s);
        });
        let mut c = ControlClient::connect(addr, T).await.unwrap();
        let e = c.request(&Request::Status).await.unwrap_err();
        assert!(matches!(e, ClientError::Closed | ClientError::Io(_)), "{e}");
    }

    #[tokio::test]
    async fn a_page_list_that_never_advances_is_refused() {
        let addr = fake(b"{\"reply\":\"robots\",\"robots\":[],\"next\":5}\n").await;
        let mut c = ControlClient::connect(addr, T).await.unwrap();
        assert!(matches!(
            c.all_robots().await.unwrap_err(),
            ClientError::EndlessPages
        ));
    }
}
