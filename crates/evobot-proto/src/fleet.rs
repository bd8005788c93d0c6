//! The server's view of its robots, kept without any IO.
//!
//! Thesis appendix A.3.3: a swarm controller must act on the *latest* data of
//! every robot, so each robot has a one-slot buffer that a new packet
//! overwrites, never a queue that a slow controller would fall behind on.
//! Appendix A.3.1: the EKF's sampling time varies, so the interval between a
//! robot's own timestamps is kept with every packet rather than assuming the
//! nominal period.
//!
//! [`Fleet`] is driven by the transport layer (or by a test) with plain
//! events and explicit times, which keeps it deterministic.

use std::collections::{BTreeMap, BTreeSet};
use std::time::Duration;

use serde::{Deserialize, Serialize};

use crate::message::{Reply, SensorPacket};
use crate::reject::RejectCounts;

/// A robot's identity on the server.
///
/// v2 robots announce theirs in their hello; legacy robots have none on the
/// wire, so the server gives them the id configured for their link.
pub type RobotId = u16;

/// Which wire protocol a link speaks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Protocol {
    /// The firmware's machine mode ([`crate::legacy`]).
    Legacy,
    /// Our framed binary protocol ([`crate::v2`]).
    V2,
}

/// The most recent sensor packet of a robot, with what the server knows
/// about its arrival.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Latest {
    /// The packet itself.
    pub packet: SensorPacket,
    /// Server time of arrival, since the server started.
    pub received_at: Duration,
    /// Interval since the robot's previous received packet, from the
    /// robot's own clock (`time_ms` difference), measured across a
    /// reconnection too; `None` for the robot's first packet or when its
    /// clock went backwards (a reboot).
    pub sampling_interval_ms: Option<u64>,
    /// v2 sequence number of the packet; `None` on legacy links.
    pub seq: Option<u32>,
    /// How many packets this robot has delivered so far; a controller can
    /// compare it with the value it last saw to know whether data is new.
    pub count: u64,
}

/// Per-robot counters. Every packet the robot's links carried is counted
/// here once: received, rejected by reason, lost, or duplicated.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Counters {
    /// Sensor packets accepted.
    pub sensor_packets: u64,
    /// Replies accepted (legacy answer lines, and v2 acknowledgements that
    /// carry a reply).
    pub replies: u64,
    /// Heartbeats accepted (v2).
    pub heartbeats: u64,
    /// Frames the decoders rejected, by reason.
    pub rejected: RejectCounts,
    /// Frames missing by sequence gap (v2).
    pub lost: u64,
    /// Frames received twice (v2).
    pub duplicates: u64,
    /// Frames that arrived after a gap had counted them lost (v2); they are
    /// taken off `lost` again.
    pub late: u64,
    /// Frames too old to tell whether they were seen before (v2), dropped.
    pub stale: u64,
    /// Valid v2 frames on this robot's link that named another robot id,
    /// dropped.
    pub foreign: u64,
    /// Commands sent.
    pub commands_sent: u64,
    /// Commands acknowledged as executed (v2 ack `Ok` or `Duplicate`, or
    /// the legacy echo).
    pub commands_acked: u64,
    /// v2 commands the robot acknowledged as not executed
    /// (`InvalidArgument`, `Unsupported`, `Busy`).
    pub commands_refused: u64,
    /// Commands that expected an answer and got none in time.
    pub commands_unanswered: u64,
    /// v2 command frames sent again for want of an acknowledgement.
    pub commands_retransmitted: u64,
    /// v2 wheel commands replaced by a newer one before their
    /// acknowledgement (no longer retransmitted).
    pub commands_superseded: u64,
    /// Commands not sent because the link's protocol cannot encode them
    /// (an argument outside what the firmware parses).
    pub commands_invalid: u64,
    /// Times this robot's link came up; more than 1 means it reconnected.
    pub connections: u64,
    /// Commands the server refused because the link's bounded command
    /// queue was full (the controller got an error; never sent).
    #[serde(default)]
    pub commands_queue_full: u64,
    /// Wheel commands replaced in the link's queue by a newer one before
    /// they were sent (never sent, not in `commands_sent`).
    #[serde(default)]
    pub commands_coalesced: u64,
    /// Commands still in the link's queue when the link ended (never sent).
    #[serde(default)]
    pub commands_dropped: u64,
    /// `commands_unanswered` by cause: no answer in time on a live link
    /// ([`UnansweredCause::NoAnswer`]).
    #[serde(default)]
    pub unanswered_no_answer: u64,
    /// ... the link timed out ([`UnansweredCause::LinkTimeout`]).
    #[serde(default)]
    pub unanswered_link_timeout: u64,
    /// ... the robot restarted its session ([`UnansweredCause::RobotRestart`]).
    #[serde(default)]
    pub unanswered_robot_restart: u64,
    /// ... the robot said `Bye` ([`UnansweredCause::RobotBye`]).
    #[serde(default)]
    pub unanswered_robot_bye: u64,
    /// ... the link ended ([`UnansweredCause::LinkClosed`]).
    #[serde(default)]
    pub unanswered_link_closed: u64,
    /// Links refused because they said `Hello` with this robot's id while
    /// its link was alive (docs/protocol.md section 3.2).
    #[serde(default)]
    pub id_conflicts: u64,
}

/// Summary of command round-trip times, in microseconds.
///
/// Keeps every sample up to a bound (then a uniform reservoir would be
/// better; a fixed ring of the latest samples is simpler and what a live
/// status view wants).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Latency {
    samples_us: Vec<u64>,
    next: usize,
    /// Number of samples ever recorded.
    pub count: u64,
}

impl Latency {
    /// Samples kept for percentiles.
    pub const WINDOW: usize = 4096;

    /// Record one round trip.
    pub fn record(&mut self, rtt: Duration) {
        let us = rtt.as_micros().min(u128::from(u64::MAX)) as u64;
        if self.samples_us.len() < Self::WINDOW {
            self.samples_us.push(us);
        } else {
            self.samples_us[self.next] = us;
            self.next = (self.next + 1) % Self::WINDOW;
        }
        self.count += 1;
    }

    /// The `q`-quantile (0..=1, nearest rank) of the kept samples, in
    /// microseconds, or `None` without samples.
    ///
    /// ```
    /// use std::time::Duration;
    /// use evobot_proto::fleet::Latency;
    /// let mut l = Latency::default();
    /// for ms in 1..=100 { l.record(Duration::from_millis(ms)); }
    /// assert_eq!(l.quantile_us(0.5), Some(50_000));
    /// assert_eq!(l.quantile_us(0.99), Some(99_000));
    /// ```
    pub fn quantile_us(&self, q: f64) -> Option<u64> {
        if self.samples_us.is_empty() || !(0.0..=1.0).contains(&q) {
            return None;
        }
        let mut sorted = self.samples_us.clone();
        sorted.sort_unstable();
        let rank = (q * sorted.len() as f64).ceil() as usize;
        Some(sorted[rank.clamp(1, sorted.len()) - 1])
    }

    /// The kept samples, in microseconds, oldest first once the window has
    /// wrapped.
    pub fn samples_us(&self) -> Vec<u64> {
        let mut v = self.samples_us[self.next..].to_vec();
        v.extend_from_slice(&self.samples_us[..self.next]);
        v
    }
}

/// Running statistics of a robot's sampling intervals (robot clock), the
/// thesis's "variable sampling time" (A.3.1).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct IntervalStats {
    /// Intervals seen.
    pub count: u64,
    /// Mean interval, ms.
    pub mean_ms: f64,
    /// Smallest interval, ms.
    pub min_ms: u64,
    /// Largest interval, ms.
    pub max_ms: u64,
}

impl IntervalStats {
    fn record(&mut self, ms: u64) {
        self.count += 1;
        self.mean_ms += (ms as f64 - self.mean_ms) / self.count as f64;
        self.min_ms = if self.count == 1 {
            ms
        } else {
            self.min_ms.min(ms)
        };
        self.max_ms = self.max_ms.max(ms);
    }
}

/// Everything the server keeps about one robot, across reconnections.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct RobotRecord {
    /// Protocol of the current or last link.
    pub protocol: Option<Protocol>,
    /// Whether a link to the robot is up.
    pub connected: bool,
    /// Name the robot gave in its hello, or the link's description.
    pub name: String,
    /// The latest sensor packet.
    pub latest: Option<Latest>,
    /// The latest reply other than a sensor packet.
    pub last_reply: Option<Reply>,
    /// Counters.
    pub counters: Counters,
    /// Command round trips.
    pub latency: Latency,
    /// Robot-clock sampling intervals.
    pub intervals: IntervalStats,
    /// Server time the link last carried anything.
    pub last_heard: Option<Duration>,
}

/// Why a command that was sent and expected an answer is counted
/// unanswered (every `commands_unanswered` has exactly one).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum UnansweredCause {
    /// No answer within the answer window while the link stayed up: v2,
    /// no acknowledgement of the frame or of any of its
    /// `max_retransmits` retransmissions; legacy, no echo within
    /// `answer_timeout`.
    NoAnswer,
    /// The link was declared lost while the command waited: the v2 link
    /// timeout (nothing valid heard), or the idle timeout.
    LinkTimeout,
    /// The robot started a new session on the link (a new v2 `Hello`): it
    /// will not acknowledge what the old session sent.
    RobotRestart,
    /// The robot said `Bye` while the command waited.
    RobotBye,
    /// The link ended while the command waited: end of stream, a read or
    /// write error or timeout, eviction, or the server shutting down.
    LinkClosed,
}

/// What a link reports to the fleet. Times are server times since start.
#[derive(Debug, Clone, PartialEq)]
pub enum FleetEvent {
    /// A link to the robot came up.
    Connected {
        /// Protocol the link speaks.
        protocol: Protocol,
        /// Name announced or configured.
        name: String,
    },
    /// The link went down.
    Disconnected,
    /// A sensor packet arrived.
    Sensor {
        /// The packet.
        packet: SensorPacket,
        /// Its v2 sequence number, if any.
        seq: Option<u32>,
        /// Whether it is newer than every packet before it. A late packet
        /// (overtaken on the link) is counted but does not replace the
        /// latest one: a controller always acts on the freshest data.
        fresh: bool,
    },
    /// A reply arrived (for a command sent earlier).
    Reply(Reply),
    /// A heartbeat arrived.
    Heartbeat,
    /// A valid frame named another robot than the link's.
    Foreign,
    /// A command was acknowledged after `rtt`.
    CommandAcked {
        /// Round-trip time from sending to the acknowledgement.
        rtt: Duration,
    },
    /// The robot acknowledged a command as not executed, after `rtt`.
    CommandRefused {
        /// Round-trip time from sending to the acknowledgement.
        rtt: Duration,
    },
    /// A command was sent.
    CommandSent,
    /// A command was refused: the link's command queue was full.
    CommandQueueFull,
    /// A queued wheel command was replaced by a newer one before it was
    /// sent.
    CommandCoalesced,
    /// Queued commands were dropped unsent because the link ended.
    CommandsDropped(u64),
    /// A second link claimed this robot's id while its link was alive, and
    /// was refused.
    IdConflict,
    /// A command that expected an answer got none, for this reason.
    CommandUnanswered(UnansweredCause),
    /// A command could not be encoded for the link and was not sent.
    CommandInvalid,
    /// A command frame was sent again.
    CommandRetransmitted,
    /// A wheel command was replaced by a newer one before its ack.
    CommandSuperseded,
    /// Frames were lost (sequence gap), duplicated, late or stale.
    Sequence {
        /// Frames missing.
        lost: u64,
        /// Frames seen twice.
        duplicates: u64,
        /// Frames counted lost that arrived after all.
        late: u64,
        /// Frames too old to classify.
        stale: u64,
    },
    /// The link's decoder rejected frames since its last report.
    Rejected(RejectCounts),
}

/// All robots the server has seen.
///
/// ```
/// use std::time::Duration;
/// use evobot_proto::fleet::{Fleet, FleetEvent, Protocol};
/// use evobot_proto::message::SensorPacket;
/// let mut fleet = Fleet::default();
/// let t = Duration::from_millis(5);
/// fleet.apply(7, FleetEvent::Connected { protocol: Protocol::V2, name: "bot7".into() }, t);
/// for (i, time_ms) in [100u64, 196, 292].into_iter().enumerate() {
///     let packet = SensorPacket { time_ms, ..SensorPacket::default() };
///     fleet.apply(7, FleetEvent::Sensor { packet, seq: Some(i as u32), fresh: true }, t);
/// }
/// let latest = fleet.robot(7).unwrap().latest.unwrap();
/// assert_eq!(latest.packet.time_ms, 292);
/// assert_eq!(latest.sampling_interval_ms, Some(96));
/// ```
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Fleet {
    robots: BTreeMap<RobotId, RobotRecord>,
}

impl Fleet {
    /// Apply one event of robot `id` at server time `now`.
    pub fn apply(&mut self, id: RobotId, event: FleetEvent, now: Duration) {
        let r = self.robots.entry(id).or_default();
        // Refusals are the server's doing, not something the link carried.
        if !matches!(
            event,
            FleetEvent::CommandQueueFull | FleetEvent::IdConflict | FleetEvent::CommandCoalesced
        ) {
            r.last_heard = Some(now);
        }
        match event {
            FleetEvent::Connected { protocol, name } => {
                r.protocol = Some(protocol);
                r.connected = true;
                r.name = name;
                r.counters.connections += 1;
                // The next packet's interval is measured against the robot
                // clock across the outage; after a reboot the clock went
                // backwards and the interval is unknown, never negative.
            }
            FleetEvent::Disconnected => r.connected = false,
            FleetEvent::Sensor { packet, seq, fresh } => {
                r.counters.sensor_packets += 1;
                if !fresh {
                    return;
                }
                let interval = match r.latest {
                    Some(prev) if r.counters.sensor_packets > 1 => {
                        packet.time_ms.checked_sub(prev.packet.time_ms)
                    }
                    _ => None,
                };
                if let Some(ms) = interval {
                    r.intervals.record(ms);
                }
                r.latest = Some(Latest {
                    packet,
                    received_at: now,
                    sampling_interval_ms: interval,
                    seq,
                    count: r.counters.sensor_packets,
                });
            }
            FleetEvent::Reply(reply) => {
                r.counters.replies += 1;
                r.last_reply = Some(reply);
            }
            FleetEvent::Heartbeat => r.counters.heartbeats += 1,
            FleetEvent::Foreign => r.counters.foreign += 1,
            FleetEvent::CommandAcked { rtt } => {
                r.counters.commands_acked += 1;
                r.latency.record(rtt);
            }
            FleetEvent::CommandRefused { rtt } => {
                r.counters.commands_refused += 1;
                r.latency.record(rtt);
            }
            FleetEvent::CommandSent => r.counters.commands_sent += 1,
            FleetEvent::CommandQueueFull => r.counters.commands_queue_full += 1,
            FleetEvent::CommandCoalesced => r.counters.commands_coalesced += 1,
            FleetEvent::CommandsDropped(n) => r.counters.commands_dropped += n,
            FleetEvent::IdConflict => r.counters.id_conflicts += 1,
            FleetEvent::CommandUnanswered(cause) => {
                let c = &mut r.counters;
                c.commands_unanswered += 1;
                *match cause {
                    UnansweredCause::NoAnswer => &mut c.unanswered_no_answer,
                    UnansweredCause::LinkTimeout => &mut c.unanswered_link_timeout,
                    UnansweredCause::RobotRestart => &mut c.unanswered_robot_restart,
                    UnansweredCause::RobotBye => &mut c.unanswered_robot_bye,
                    UnansweredCause::LinkClosed => &mut c.unanswered_link_closed,
                } += 1;
            }
            FleetEvent::CommandInvalid => r.counters.commands_invalid += 1,
            FleetEvent::CommandRetransmitted => r.counters.commands_retransmitted += 1,
            FleetEvent::CommandSuperseded => r.counters.commands_superseded += 1,
            FleetEvent::Sequence {
                lost,
                duplicates,
                late,
                stale,
            } => {
                r.counters.lost = (r.counters.lost + lost).saturating_sub(late);
                r.counters.duplicates += duplicates;
                r.counters.late += late;
                r.counters.stale += stale;
            }
            FleetEvent::Rejected(counts) => r.counters.rejected.merge(&counts),
        }
    }

    /// Forget robot `id` if nothing but its connection was ever recorded
    /// (a provisional identity a link gave up); returns whether it did.
    pub fn forget_if_empty(&mut self, id: RobotId) -> bool {
        let empty = self.robots.get(&id).is_some_and(|r| {
            let c = &r.counters;
            r.latest.is_none()
                && c.replies == 0
                && c.heartbeats == 0
                && c.commands_sent == 0
                && c.connections <= 1
        });
        if empty {
            self.robots.remove(&id);
        }
        empty
    }

    /// The record of robot `id`, if it was ever seen.
    pub fn robot(&self, id: RobotId) -> Option<&RobotRecord> {
        self.robots.get(&id)
    }

    /// All robots, by id.
    pub fn robots(&self) -> impl Iterator<Item = (RobotId, &RobotRecord)> {
        self.robots.iter().map(|(id, r)| (*id, r))
    }

    /// Ids of the robots whose link is up.
    pub fn connected(&self) -> Vec<RobotId> {
        self.robots
            .iter()
            .filter(|(_, r)| r.connected)
            .map(|(id, _)| *id)
            .collect()
    }

    /// Fleet-wide totals of the per-robot counters.
    pub fn totals(&self) -> Counters {
        let mut t = Counters::default();
        for r in self.robots.values() {
            let c = &r.counters;
            t.sensor_packets += c.sensor_packets;
            t.replies += c.replies;
            t.heartbeats += c.heartbeats;
            t.rejected.merge(&c.rejected);
            t.lost += c.lost;
            t.duplicates += c.duplicates;
            t.late += c.late;
            t.stale += c.stale;
            t.foreign += c.foreign;
            t.commands_sent += c.commands_sent;
            t.commands_acked += c.commands_acked;
            t.commands_refused += c.commands_refused;
            t.commands_unanswered += c.commands_unanswered;
            t.commands_invalid += c.commands_invalid;
            t.commands_retransmitted += c.commands_retransmitted;
            t.commands_superseded += c.commands_superseded;
            t.connections += c.connections;
            t.commands_queue_full += c.commands_queue_full;
            t.commands_coalesced += c.commands_coalesced;
            t.commands_dropped += c.commands_dropped;
            t.id_conflicts += c.id_conflicts;
            t.unanswered_no_answer += c.unanswered_no_answer;
            t.unanswered_link_timeout += c.unanswered_link_timeout;
            t.unanswered_robot_restart += c.unanswered_robot_restart;
            t.unanswered_robot_bye += c.unanswered_robot_bye;
            t.unanswered_link_closed += c.unanswered_link_closed;
        }
        t
    }

    /// Number of robots known, connected or not.
    pub fn len(&self) -> usize {
        self.robots.len()
    }

    /// Whether no robot is known.
    pub fn is_empty(&self) -> bool {
        self.robots.is_empty()
    }

    /// Keep at most `max` records of robots whose link is down: the ones
    /// heard from longest ago are forgotten first (their ids become free
    /// again, section 3.2 of docs/protocol.md). Returns how many were
    /// forgotten.
    ///
    /// ```
    /// use std::time::Duration;
    /// use evobot_proto::fleet::{Fleet, FleetEvent, Protocol};
    /// let mut f = Fleet::default();
    /// for id in 0..5u16 {
    ///     let t = Duration::from_secs(u64::from(id));
    ///     f.apply(id, FleetEvent::Connected { protocol: Protocol::V2, name: String::new() }, t);
    ///     if id != 0 { f.apply(id, FleetEvent::Disconnected, t); }
    /// }
    /// assert_eq!(f.prune_departed(2), 2);
    /// assert_eq!(f.robots().map(|(id, _)| id).collect::<Vec<_>>(), [0, 3, 4]);
    /// ```
    pub fn prune_departed(&mut self, max: usize) -> usize {
        let mut departed: Vec<(Option<Duration>, RobotId)> = self
            .robots
            .iter()
            .filter(|(_, r)| !r.connected)
            .map(|(id, r)| (r.last_heard, *id))
            .collect();
        if departed.len() <= max {
            return 0;
        }
        departed.sort_unstable();
        let n = departed.len() - max;
        for (_, id) in &departed[..n] {
            self.robots.remove(id);
        }
        n
    }

    /// Round-trip quantiles over all robots' kept samples, microseconds.
    pub fn latency_quantiles_us(&self, qs: &[f64]) -> Vec<Option<u64>> {
        let mut all = Latency::default();
        for r in self.robots.values() {
            for us in r.latency.samples_us() {
                all.samples_us.push(us);
            }
        }
        qs.iter().map(|&q| all.quantile_us(q)).collect()
    }
}

/// No legacy robot id is free.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("every legacy robot id from {first} to 65535 is in use")]
pub struct IdsExhausted {
    /// First id of the legacy range.
    pub first: RobotId,
}

/// The ids the server gives to TCP links (which may turn out legacy, and
/// have no id on the wire): `first..=65535`, never below `first` (the v2
/// robots' own ids), and never an id whose robot is known or whose link is
/// still open (docs/protocol.md section 3.2).
///
/// ```
/// use evobot_proto::fleet::LegacyIds;
/// let mut ids = LegacyIds::new(0xFFFE);
/// assert_eq!(ids.allocate(|_| false), Ok(0xFFFE));
/// assert_eq!(ids.allocate(|_| false), Ok(0xFFFF));
/// assert!(ids.allocate(|_| false).is_err()); // never wraps to 0
/// ids.release(0xFFFE);
/// assert_eq!(ids.allocate(|_| false), Ok(0xFFFE));
/// ```
#[derive(Debug, Clone)]
pub struct LegacyIds {
    first: RobotId,
    next: RobotId,
    reserved: BTreeSet<RobotId>,
}

impl LegacyIds {
    /// The range `first..=65535`.
    pub fn new(first: RobotId) -> Self {
        Self {
            first,
            next: first,
            reserved: BTreeSet::new(),
        }
    }

    /// Reserve the next free id at or after the last one given (cycling in
    /// the range), skipping reserved ids and those `known` says are taken.
    pub fn allocate(&mut self, known: impl Fn(RobotId) -> bool) -> Result<RobotId, IdsExhausted> {
        let size = u32::from(RobotId::MAX - self.first) + 1;
        let mut id = self.next.max(self.first);
        for _ in 0..size {
            let candidate = id;
            id = if id == RobotId::MAX {
                self.first
            } else {
                id + 1
            };
            if !self.reserved.contains(&candidate) && !known(candidate) {
                self.reserved.insert(candidate);
                self.next = id;
                return Ok(candidate);
            }
        }
        Err(IdsExhausted { first: self.first })
    }

    /// Give back an id reserved by [`LegacyIds::allocate`] (its link ended;
    /// a robot record under that id still keeps it taken).
    pub fn release(&mut self, id: RobotId) {
        self.reserved.remove(&id);
    }

    /// Ids reserved now.
    pub fn reserved(&self) -> usize {
        self.reserved.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn packet(time_ms: u64) -> SensorPacket {
        SensorPacket {
            time_ms,
            ..SensorPacket::default()
        }
    }

    #[test]
    fn latest_overwrites_and_intervals_follow_the_robot_clock() {
        let mut f = Fleet::default();
        let t0 = Duration::ZERO;
        let connected = FleetEvent::Connected {
            protocol: Protocol::Legacy,
            name: "a".into(),
        };
        f.apply(1, connected.clone(), t0);
        for ms in [1000, 1096, 1170, 1266] {
            f.apply(
                1,
                FleetEvent::Sensor {
                    packet: packet(ms),
                    seq: None,
                    fresh: true,
                },
                t0,
            );
        }
        let r = f.robot(1).unwrap();
        assert_eq!(r.latest.unwrap().packet.time_ms, 1266);
        assert_eq!(r.latest.unwrap().count, 4);
        assert_eq!(r.intervals.count, 3);
        assert_eq!(r.intervals.min_ms, 74);
        assert_eq!(r.intervals.max_ms, 96);
        assert!((r.intervals.mean_ms - 266.0 / 3.0).abs() < 1e-9);

        // A reboot: the clock restarts and the interval is unknown, not
        // a huge wrapped number.
        f.apply(1, FleetEvent::Disconnected, t0);
        assert!(!f.robot(1).unwrap().connected);
        f.apply(1, connected, t0);
        f.apply(
            1,
            FleetEvent::Sensor {
                packet: packet(20),
                seq: None,
                fresh: true,
            },
            t0,
        );
        let r = f.robot(1).unwrap();
        assert_eq!(r.latest.unwrap().sampling_interval_ms, None);
        assert_eq!(r.counters.connections, 2);
        assert_eq!(r.intervals.count, 3);
    }

    #[test]
    fn totals_add_up_over_robots() {
        let mut f = Fleet::default();
        let t = Duration::ZERO;
        for id in 0..3 {
            f.apply(id, FleetEvent::CommandSent, t);
            f.apply(
                id,
                FleetEvent::Sequence {
                    lost: 2,
                    duplicates: 1,
                    late: 0,
                    stale: 0,
                },
                t,
            );
            let mut rej = RejectCounts::default();
            rej.record(crate::reject::RejectReason::Crc, 40);
            f.apply(id, FleetEvent::Rejected(rej), t);
        }
        let tot = f.totals();
        assert_eq!(tot.commands_sent, 3);
        assert_eq!(tot.lost, 6);
        assert_eq!(tot.duplicates, 3);
        assert_eq!(tot.rejected.crc, 3);
        assert_eq!(tot.rejected.bytes_discarded, 120);
    }

    #[test]
    fn latency_window_wraps_and_quantiles_use_nearest_rank() {
        let mut l = Latency::default();
        for i in 0..(Latency::WINDOW as u64 + 10) {
            l.record(Duration::from_micros(i));
        }
        assert_eq!(l.count, Latency::WINDOW as u64 + 10);
        let s = l.samples_us();
        assert_eq!(s.len(), Latency::WINDOW);
        assert_eq!(s[0], 10);
        assert_eq!(*s.last().unwrap(), Latency::WINDOW as u64 + 9);
        assert_eq!(l.quantile_us(0.0), Some(10));
        assert_eq!(l.quantile_us(1.0), Some(Latency::WINDOW as u64 + 9));
        assert_eq!(l.quantile_us(1.5), None);
        assert_eq!(Latency::default().quantile_us(0.5), None);
    }
}
