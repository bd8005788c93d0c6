//! Helpers shared by the server's integration tests: a loopback server
//! configuration, virtual robots on TCP, polling with a deadline and one-shot
//! control requests. Every wait is bounded.

#![allow(dead_code)] // not every test file uses every helper

use std::net::SocketAddr;
use std::time::Duration;

use evobot_proto::control::{Request, Response};
use evobot_proto::control_client::{ClientError, ControlClient};
use evobot_proto::fleet::Protocol;
use evobot_proto::robot::{RobotError, RobotReport, VirtualRobotConfig, run_tcp_robot};
use evobot_proto::server::{ServerConfig, ServerHandle};
use tokio::sync::watch;
use tokio::task::JoinHandle;

/// Generous bound for anything that should take well under a second; it
/// only matters when the behaviour is broken (then the test fails instead
/// of hanging).
pub const LONG: Duration = Duration::from_secs(10);

/// An ephemeral port on 127.0.0.1.
pub fn loopback() -> SocketAddr {
    SocketAddr::from(([127, 0, 0, 1], 0))
}

/// The default server on loopback ports (robots and control).
pub fn config() -> ServerConfig {
    ServerConfig {
        robots_tcp: Some(loopback()),
        control_tcp: Some(loopback()),
        ..ServerConfig::default()
    }
}

/// A virtual robot `id` (named `bot<id>`, seeded by its id).
pub fn robot(id: u16, protocol: Protocol) -> VirtualRobotConfig {
    VirtualRobotConfig {
        robot_id: id,
        name: format!("bot{id}"),
        protocol,
        seed: u64::from(id),
        ..VirtualRobotConfig::default()
    }
}

/// A virtual robot running on a TCP link.
pub struct Running {
    stop: watch::Sender<bool>,
    task: JoinHandle<Result<RobotReport, RobotError>>,
}

/// Starts robot `cfg` against the server's robot port `addr`.
pub fn spawn_tcp(addr: SocketAddr, cfg: VirtualRobotConfig) -> Running {
    let (stop, rx) = watch::channel(false);
    Running {
        stop,
        task: tokio::spawn(run_tcp_robot(addr, cfg, rx)),
    }
}

impl Running {
    /// Stops the robot and waits for it, at most [`LONG`]; `None` if it did
    /// not end in time or its task failed.
    pub async fn stop(self) -> Option<Result<RobotReport, RobotError>> {
        let _ = self.stop.send(true);
        tokio::time::timeout(LONG, self.task)
            .await
            .ok()
            .and_then(|joined| joined.ok())
    }

    /// Waits, at most [`LONG`], for the robot to end by itself (its link
    /// closed) and returns its report; panics if it failed or did not end.
    pub async fn ended(self) -> RobotReport {
        tokio::time::timeout(LONG, self.task)
            .await
            .expect("the robot did not end in time")
            .expect("the robot's task panicked")
            .expect("the robot failed")
    }

    /// Stops the robot and returns its report; panics if it failed or did
    /// not end within [`LONG`].
    pub async fn kill(self) -> RobotReport {
        self.stop()
            .await
            .expect("the robot did not end in time")
            .expect("the robot failed")
    }
}

/// Waits until `cond` holds, polling; fails after `secs` seconds.
pub async fn wait_for(
    h: &ServerHandle,
    secs: f64,
    what: &str,
    cond: impl Fn(&ServerHandle) -> bool,
) {
    let deadline = tokio::time::Instant::now() + Duration::from_secs_f64(secs);
    while !cond(h) {
        assert!(
            tokio::time::Instant::now() < deadline,
            "timed out waiting for {what}: {:#?}",
            h.status()
        );
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
}

/// `req` as one JSON line, with `token` added if given.
pub fn line_of(req: &Request, token: Option<&str>) -> String {
    let mut v = serde_json::to_value(req).unwrap();
    if let Some(t) = token {
        v["token"] = serde_json::Value::from(t);
    }
    let mut line = v.to_string();
    line.push('\n');
    line
}

/// One request on a new control connection (through the crate's
/// [`ControlClient`]); `None` if the server closed it without an answer.
/// Panics after [`LONG`] or on any other failure.
pub async fn control_with(
    addr: SocketAddr,
    req: &Request,
    token: Option<&str>,
) -> Option<Response> {
    let mut c = ControlClient::connect(addr, LONG)
        .await
        .expect("control connect");
    if let Some(t) = token {
        c = c.with_token(t);
    }
    match c.request(req).await {
        Ok(r) => Some(r),
        Err(ClientError::Closed | ClientError::Io(_)) => None,
        Err(e) => panic!("control request failed: {e}"),
    }
}

/// One request on a new control connection; panics without an answer.
pub async fn control(addr: SocketAddr, req: &Request) -> Response {
    control_with(addr, req, None)
        .await
        .expect("control connection closed without an answer")
}

/// Waits, at most [`LONG`] each, until every robot of `ids` has sent a
/// first packet to the server behind `client`; panics otherwise.
pub async fn wait_streaming(client: &mut ControlClient, ids: impl IntoIterator<Item = u16>) {
    for id in ids {
        client
            .wait_for(
                id,
                LONG,
                Duration::from_millis(20),
                "a first packet",
                |_| true,
            )
            .await
            .expect("every robot streams");
    }
}
