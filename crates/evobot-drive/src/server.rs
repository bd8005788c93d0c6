//! The server backend: robots held by a running `evobot-server` (virtual
//! robots over TCP, real ones over serial), driven through its control port.
//!
//! Every [`Controller::period_ms`] of wall-clock time the backend asks the
//! server for each robot's latest packet (`latest`), hands the controller
//! the newest [`Reading`] per robot (the packet's own robot-clock
//! timestamp and, on v2 links, its sequence number, so the estimators see
//! exactly what the robot sent), and queues the commands it returns
//! (`send`, as the firmware's `w<L>;<R>;<ms>;`). Every exchange is bounded
//! by the client's timeout; a tick that overruns its period is counted,
//! and the next one starts at once (ticks are not made up).
//!
//! One control connection makes two batched requests per tick whatever
//! the fleet's size (`latest_many`, then `send_many` for the commands the
//! controller returned; each split by the client into batches of
//! `evobot_proto::control::MAX_BATCH` robots), so a tick costs two loopback
//! round trips for up to 256 robots instead of two per robot. A command
//! the server refuses (no link, a full queue) is counted in
//! [`ServerRun::refused_commands`], not an error: one robot's trouble does
//! not stop the others.

use std::collections::BTreeSet;
use std::net::SocketAddr;
use std::time::Duration;

use evobot_control::{Controller, Reading, WheelCommand};
use evobot_proto::control_client::ControlClient;
use evobot_proto::fleet::{Latest, RobotId};
use evobot_proto::message::Command;
use serde::Serialize;
use tokio::time::{Instant, MissedTickBehavior};

use crate::error::DriveError;

/// The reading a controller sees from the server's latest packet.
pub fn reading(latest: &Latest) -> Reading {
    Reading {
        seq: latest.seq,
        ..Reading::from(&latest.packet)
    }
}

/// What a run through the server did.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct ServerRun {
    /// Controller ticks.
    pub ticks: u64,
    /// Ticks that took longer than the controller's period.
    pub overruns: u64,
    /// Commands queued by the server.
    pub commands: u64,
    /// Commands the server refused (the robot had no link or a full
    /// queue); the robot keeps its previous command until the next tick.
    pub refused_commands: u64,
    /// Robot-ticks without any packet yet.
    pub missing_readings: u64,
    /// Robot-ticks whose packet was the same as at the previous tick.
    pub stale_readings: u64,
    /// Wall time of the run, ms.
    pub elapsed_ms: u64,
}

/// A control connection and the robots it drives.
pub struct ServerBackend {
    client: ControlClient,
    robots: Vec<RobotId>,
}

impl ServerBackend {
    /// Connects to the control port at `addr` (each exchange bounded by
    /// `timeout`) to drive `robots`, in controller slot order.
    pub async fn connect(
        addr: SocketAddr,
        timeout: Duration,
        robots: Vec<RobotId>,
    ) -> Result<Self, DriveError> {
        let client = ControlClient::connect(addr, timeout).await?;
        Self::with_client(client, robots)
    }

    /// The same on an open client (one with a token, say).
    pub fn with_client(client: ControlClient, robots: Vec<RobotId>) -> Result<Self, DriveError> {
        let mut seen = BTreeSet::new();
        if let Some(&dup) = robots.iter().find(|&&r| !seen.insert(r)) {
            return Err(DriveError::DuplicateRobot(dup));
        }
        Ok(ServerBackend { client, robots })
    }

    /// The robots, in controller slot order.
    pub fn robots(&self) -> &[RobotId] {
        &self.robots
    }

    /// The control client (for requests of one's own between runs).
    pub fn client(&mut self) -> &mut ControlClient {
        &mut self.client
    }

    /// The ids of the connected robots, ascending, once at least `wanted`
    /// are connected, polling every 50 ms for at most `within`.
    pub async fn wait_for_robots(
        client: &mut ControlClient,
        wanted: usize,
        within: Duration,
    ) -> Result<Vec<RobotId>, DriveError> {
        let start = Instant::now();
        loop {
            let rows = client.all_robots().await?;
            let ids: Vec<RobotId> = rows.iter().filter(|r| r.connected).map(|r| r.id).collect();
            if ids.len() >= wanted {
                return Ok(ids);
            }
            if start.elapsed() >= within {
                return Err(DriveError::TooFewRobots {
                    connected: ids.len(),
                    wanted,
                    waited_ms: start.elapsed().as_millis() as u64,
                });
            }
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
    }

    /// Runs `controller` for `duration` of wall time, calling `observe`
    /// with the backend's clock (ms since the run started) after every
    /// tick. At the end every robot gets a stop (`w0;0;0;`).
    pub async fn run<C: Controller>(
        &mut self,
        controller: &mut C,
        duration: Duration,
        mut observe: impl FnMut(u64, &C),
    ) -> Result<ServerRun, DriveError> {
        let n = self.robots.len();
        if controller.robots() != n {
            return Err(DriveError::RobotCount {
                controller: controller.robots(),
                backend: n,
            });
        }
        let period = controller.period_ms();
        if period == 0 {
            return Err(DriveError::Timing("a controller period of 0 ms"));
        }
        let mut tick = tokio::time::interval(Duration::from_millis(period));
        tick.set_missed_tick_behavior(MissedTickBehavior::Delay);
        let mut latest: Vec<Option<Reading>> = vec![None; n];
        let mut counts: Vec<Option<u64>> = vec![None; n];
        let mut out: Vec<Option<WheelCommand>> = vec![None; n];
        let mut commands: Vec<(RobotId, Command)> = Vec::with_capacity(n);
        let mut run = ServerRun::default();
        let start = Instant::now();
        let result = async {
            while start.elapsed() < duration {
                tick.tick().await;
                let t0 = Instant::now();
                let rows = self.client.latest_many(&self.robots).await?;
                for (i, row) in rows.into_iter().enumerate() {
                    match row.latest {
                        Some(l) => {
                            if counts[i] == Some(l.count) {
                                run.stale_readings += 1;
                            }
                            counts[i] = Some(l.count);
                            latest[i] = Some(reading(&l));
                        }
                        None => run.missing_readings += 1,
                    }
                }
                let now_ms = start.elapsed().as_millis() as u64;
                controller.step(now_ms, &latest, &mut out);
                commands.clear();
                commands.extend(
                    out.iter_mut()
                        .zip(&self.robots)
                        .filter_map(|(o, &id)| o.take().map(|c| (id, wheel(c)))),
                );
                if !commands.is_empty() {
                    let refused = self.client.send_many(&commands).await?.len();
                    run.refused_commands += refused as u64;
                    run.commands += (commands.len() - refused) as u64;
                }
                run.ticks += 1;
                if t0.elapsed() > Duration::from_millis(period) {
                    run.overruns += 1;
                }
                observe(now_ms, controller);
            }
            Ok::<(), DriveError>(())
        }
        .await;
        // Stop the robots whatever happened (best effort: the link may be
        // what failed).
        let stops: Vec<(RobotId, Command)> = self
            .robots
            .iter()
            .map(|&id| (id, wheel(WheelCommand::STOP)))
            .collect();
        let _ = self.client.send_many(&stops).await;
        result?;
        run.elapsed_ms = start.elapsed().as_millis() as u64;
        Ok(run)
    }
}

/// The firmware command for a wheel command.
pub fn wheel(c: WheelCommand) -> Command {
    Command::SetWheelSpeeds {
        left_mm_s: c.left_mm_s,
        right_mm_s: c.right_mm_s,
        stop_after_ms: c.stop_after_ms,
    }
}
