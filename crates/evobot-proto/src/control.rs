//! The controller API of the central server, as data.
//!
//! An agent (an RL learner, the A.3 tracking and consensus controllers, a
//! test) talks to a running server over its control port: one JSON object per
//! line in, one per line out. In-process agents use
//! [`ServerHandle`](crate::server::ServerHandle) directly and get the same
//! types.
//!
//! ```
//! use evobot_proto::control::Request;
//! use evobot_proto::message::Command;
//! let line = r#"{"op":"send","robot":3,"command":{"SetWheelSpeeds":{"left_mm_s":100,"right_mm_s":100,"stop_after_ms":0}}}"#;
//! let req: Request = serde_json::from_str(line).unwrap();
//! assert_eq!(req, Request::Send { robot: Some(3), command: Command::SetWheelSpeeds { left_mm_s: 100, right_mm_s: 100, stop_after_ms: 0 } });
//! ```

use std::collections::BTreeMap;
use std::time::Duration;

use serde::{Deserialize, Serialize};

use crate::fleet::{Counters, Fleet, Latest, Protocol, RobotId};
use crate::message::{Command, Reply};

/// A request on the control port.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "op", rename_all = "snake_case")]
pub enum Request {
    /// The fleet's status: one row per robot and the totals.
    Status,
    /// The latest sensor packet of one robot.
    Latest {
        /// The robot.
        robot: RobotId,
    },
    /// Send a command to one robot, or to every connected robot when
    /// `robot` is null or absent.
    Send {
        /// The robot, or none for all.
        #[serde(default)]
        robot: Option<RobotId>,
        /// The command.
        command: Command,
    },
    /// One page of the status rows: robots with an id above `after` (all
    /// when absent), at most `limit` of them (at most
    /// [`MAX_STATUS_ROWS`]).
    Robots {
        /// Last id of the previous page.
        #[serde(default)]
        after: Option<RobotId>,
        /// Rows wanted.
        #[serde(default = "default_page")]
        limit: usize,
    },
    /// The latest sensor packet of each of several robots, in one round
    /// trip (at most [`MAX_BATCH`] robots; a longer list is refused).
    LatestMany {
        /// The robots, answered in this order.
        robots: Vec<RobotId>,
    },
    /// Queue one command per robot, in one round trip (at most
    /// [`MAX_BATCH`] commands; a longer list is refused whole). Each command
    /// is queued or refused on its own, as [`Request::Send`] would be.
    SendMany {
        /// The commands, queued in this order.
        commands: Vec<Addressed>,
    },
    /// Stop the server cleanly.
    Shutdown,
}

/// Most robots in one [`Request::LatestMany`] or commands in one
/// [`Request::SendMany`]. With the server's 64 KiB request-line limit this
/// leaves room for about 250 bytes of JSON per command; the client
/// ([`crate::control_client::ControlClient`]) splits longer lists into
/// batches of this size.
pub const MAX_BATCH: usize = 256;

/// One command of a [`Request::SendMany`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Addressed {
    /// The robot.
    pub robot: RobotId,
    /// The command.
    pub command: Command,
}

/// One robot's row of a [`Response::LatestMany`]: the same fields as
/// [`Response::Latest`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LatestRow {
    /// The robot asked about.
    pub robot: RobotId,
    /// Its latest packet; null before the first (or for a robot the server
    /// has never seen).
    pub latest: Option<Latest>,
    /// Its latest answer other than a sensor packet.
    #[serde(default)]
    pub last_reply: Option<Reply>,
}

/// A command of a [`Request::SendMany`] that was not queued.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Refusal {
    /// The robot.
    pub robot: RobotId,
    /// Why (no link, queue full).
    pub message: String,
}

/// Most robot rows in one `status` or `robots` response: a larger fleet is
/// summarised (`robots_total` says how many there are) and read page by
/// page with [`Request::Robots`].
pub const MAX_STATUS_ROWS: usize = 1024;

fn default_page() -> usize {
    MAX_STATUS_ROWS
}

/// The answer to a [`Request`].
// A reply is built once per request line and serialised at once: the size of
// its largest variant (the status view with its counters) costs nothing
// worth a box, which would change the type every client matches on.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "reply", rename_all = "snake_case")]
pub enum Response {
    /// Answer to [`Request::Status`].
    Status(FleetStatus),
    /// Answer to [`Request::Latest`]; `latest` is null before the first
    /// packet.
    Latest {
        /// The robot asked about.
        robot: RobotId,
        /// Its latest packet.
        latest: Option<Latest>,
        /// Its latest answer other than a sensor packet (the reading a
        /// `ReadIr`, `ReadYaw`... brought back), null before any.
        #[serde(default)]
        last_reply: Option<Reply>,
    },
    /// Answer to [`Request::Send`]: how many robots the command was queued
    /// for.
    Sent {
        /// Robots reached.
        robots: usize,
    },
    /// Answer to [`Request::Robots`].
    Robots {
        /// The rows, by increasing id.
        robots: Vec<RobotStatus>,
        /// The `after` of the next page, or null after the last.
        next: Option<RobotId>,
    },
    /// Answer to [`Request::LatestMany`]: one row per robot asked, in the
    /// order asked.
    LatestMany {
        /// The rows.
        rows: Vec<LatestRow>,
    },
    /// Answer to [`Request::SendMany`].
    SentMany {
        /// Commands queued.
        queued: usize,
        /// Commands not queued, with the reason, in request order.
        refused: Vec<Refusal>,
    },
    /// Answer to [`Request::Shutdown`].
    ShuttingDown,
    /// The request failed.
    Error {
        /// Why.
        message: String,
    },
}

/// One robot's row of the status view.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RobotStatus {
    /// Robot id.
    pub id: RobotId,
    /// Announced or configured name.
    pub name: String,
    /// Protocol of the current or last link.
    pub protocol: Option<Protocol>,
    /// Whether a link is up.
    pub connected: bool,
    /// Counters.
    pub counters: Counters,
    /// Median command round trip, us.
    pub rtt_p50_us: Option<u64>,
    /// 99th-percentile command round trip, us.
    pub rtt_p99_us: Option<u64>,
    /// Mean robot-clock sampling interval, ms.
    pub mean_interval_ms: Option<f64>,
    /// Age of the latest packet, ms.
    pub latest_age_ms: Option<u64>,
}

/// The status view of the whole fleet.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FleetStatus {
    /// Server uptime, ms.
    pub uptime_ms: u64,
    /// Robots with a link up.
    pub connected: usize,
    /// Totals over all robots.
    pub totals: Counters,
    /// Fleet-wide median round trip, us.
    pub rtt_p50_us: Option<u64>,
    /// Fleet-wide 99th-percentile round trip, us.
    pub rtt_p99_us: Option<u64>,
    /// One row per robot ever seen, by id.
    pub robots: Vec<RobotStatus>,
    /// Serial ports that could not be opened, with the last error; they
    /// are retried.
    #[serde(default)]
    pub link_errors: BTreeMap<String, String>,
    /// Robots known; `robots` holds the first [`MAX_STATUS_ROWS`] of them.
    #[serde(default)]
    pub robots_total: usize,
    /// The server's own counters: connections and requests it refused.
    #[serde(default)]
    pub server: ServerCounters,
}

/// What the server refused or gave up on, over its whole run (none of it
/// belongs to a robot).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default)]
pub struct ServerCounters {
    /// `accept` calls that failed (out of file descriptors, ...); each is
    /// followed by a back-off pause.
    pub accept_errors: u64,
    /// Robot connections closed at once because `max_robot_links` links
    /// were open.
    pub robot_links_refused: u64,
    /// Controller connections closed at once because `max_controllers`
    /// were open.
    pub controllers_refused: u64,
    /// Robot connections closed at once because no legacy id was free.
    pub legacy_ids_exhausted: u64,
    /// Links refused because their `Hello` named a robot whose link is alive.
    pub id_conflicts: u64,
    /// Links closed because nothing valid arrived within the idle timeout.
    pub idle_links_closed: u64,
    /// Links closed because a write made no progress within the write
    /// timeout (a peer that stopped reading).
    pub write_timeouts: u64,
    /// Records of departed robots forgotten to keep within
    /// `max_departed_records`.
    pub records_expired: u64,
    /// Control requests refused for a missing or wrong token.
    pub control_unauthorized: u64,
}

impl FleetStatus {
    /// Summarise `fleet` at server time `now` (the first
    /// [`MAX_STATUS_ROWS`] robots get a row).
    pub fn of(fleet: &Fleet, now: Duration) -> Self {
        let robots = Self::rows(fleet, now, None, MAX_STATUS_ROWS);
        let q = fleet.latency_quantiles_us(&[0.5, 0.99]);
        Self {
            uptime_ms: now.as_millis() as u64,
            connected: fleet.robots().filter(|(_, r)| r.connected).count(),
            totals: fleet.totals(),
            rtt_p50_us: q[0],
            rtt_p99_us: q[1],
            robots,
            link_errors: BTreeMap::new(),
            robots_total: fleet.len(),
            server: ServerCounters::default(),
        }
    }

    /// Rows of the robots with an id above `after`, at most `limit`
    /// (capped at [`MAX_STATUS_ROWS`]).
    pub fn rows(
        fleet: &Fleet,
        now: Duration,
        after: Option<RobotId>,
        limit: usize,
    ) -> Vec<RobotStatus> {
        fleet
            .robots()
            .filter(|(id, _)| after.is_none_or(|a| *id > a))
            .take(limit.min(MAX_STATUS_ROWS))
            .map(|(id, r)| RobotStatus {
                id,
                name: r.name.clone(),
                protocol: r.protocol,
                connected: r.connected,
                counters: r.counters,
                rtt_p50_us: r.latency.quantile_us(0.5),
                rtt_p99_us: r.latency.quantile_us(0.99),
                mean_interval_ms: (r.intervals.count > 0).then_some(r.intervals.mean_ms),
                latest_age_ms: r
                    .latest
                    .map(|l| now.saturating_sub(l.received_at).as_millis() as u64),
            })
            .collect()
    }

    /// A fixed-width terminal table, one line per robot, totals last.
    ///
    /// ```
    /// use std::time::Duration;
    /// use evobot_proto::control::FleetStatus;
    /// use evobot_proto::fleet::Fleet;
    /// let table = FleetStatus::of(&Fleet::default(), Duration::ZERO).table();
    /// assert!(table.starts_with("  id"));
    /// ```
    pub fn table(&self) -> String {
        fn opt<T: std::fmt::Display>(v: Option<T>) -> String {
            v.map_or_else(|| "-".to_string(), |v| v.to_string())
        }
        let mut s = format!(
            "{:>4} {:<12} {:<6} {:>4} {:>9} {:>7} {:>6} {:>5} {:>8} {:>8} {:>8} {:>7}\n",
            "id",
            "name",
            "proto",
            "up",
            "packets",
            "reject",
            "lost",
            "dup",
            "acked",
            "p50 us",
            "p99 us",
            "dt ms"
        );
        for r in &self.robots {
            s.push_str(&format!(
                "{:>4} {:<12} {:<6} {:>4} {:>9} {:>7} {:>6} {:>5} {:>8} {:>8} {:>8} {:>7}\n",
                r.id,
                r.name.chars().take(12).collect::<String>(),
                r.protocol.map_or("-", |p| match p {
                    Protocol::Legacy => "legacy",
                    Protocol::V2 => "v2",
                }),
                if r.connected { "yes" } else { "no" },
                r.counters.sensor_packets,
                r.counters.rejected.total(),
                r.counters.lost,
                r.counters.duplicates,
                r.counters.commands_acked,
                opt(r.rtt_p50_us),
                opt(r.rtt_p99_us),
                opt(r.mean_interval_ms.map(|m| format!("{m:.1}"))),
            ));
        }
        let t = &self.totals;
        s.push_str(&format!(
            "{:>4} {:<12} {:<6} {:>4} {:>9} {:>7} {:>6} {:>5} {:>8} {:>8} {:>8} {:>7}\n",
            "all",
            format!("{} robots", self.robots.len()),
            "",
            self.connected,
            t.sensor_packets,
            t.rejected.total(),
            t.lost,
            t.duplicates,
            t.commands_acked,
            opt(self.rtt_p50_us),
            opt(self.rtt_p99_us),
            "",
        ));
        for (path, err) in &self.link_errors {
            s.push_str(&format!("link down: {path}: {err}\n"));
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fleet::FleetEvent;

    #[test]
    fn requests_and_responses_round_trip_through_json() {
        let reqs = [
            Request::Status,
            Request::Latest { robot: 2 },
            Request::Send {
                robot: None,
                command: Command::Stop,
            },
            Request::Shutdown,
        ];
        for r in reqs {
            let line = serde_json::to_string(&r).unwrap();
            assert!(!line.contains('\n'));
            assert_eq!(serde_json::from_str::<Request>(&line).unwrap(), r);
        }
        // `robot` may be omitted to mean every robot.
        let all: Request = serde_json::from_str(r#"{"op":"send","command":"Stop"}"#).unwrap();
        assert_eq!(
            all,
            Request::Send {
                robot: None,
                command: Command::Stop
            }
        );
        assert!(serde_json::from_str::<Request>(r#"{"op":"fly"}"#).is_err());
    }

    #[test]
    fn status_counts_connected_robots_and_ages() {
        let mut f = Fleet::default();
        let t0 = Duration::from_millis(100);
        f.apply(
            1,
            FleetEvent::Connected {
                protocol: Protocol::V2,
                name: "one".into(),
            },
            t0,
        );
        f.apply(
            1,
            FleetEvent::Sensor {
                packet: Default::default(),
                seq: Some(0),
                fresh: true,
            },
            t0,
        );
        f.apply(
            2,
            FleetEvent::Connected {
                protocol: Protocol::Legacy,
                name: "two".into(),
            },
            t0,
        );
        f.apply(2, FleetEvent::Disconnected, t0);
        let s = FleetStatus::of(&f, Duration::from_millis(350));
        assert_eq!(s.connected, 1);
        assert_eq!(s.robots[0].latest_age_ms, Some(250));
        assert_eq!(s.robots[1].latest_age_ms, None);
        assert_eq!(s.table().lines().count(), 4);
        let back: FleetStatus = serde_json::from_str(&serde_json::to_string(&s).unwrap()).unwrap();
        assert_eq!(back, s);
    }
}
