//! One server-side link, sans-IO: bytes and commands in; fleet events and
//! bytes out. The server's link task (or a test) feeds it and drains it, in
//! the style of quinn-proto's `Connection`.
//!
//! Version negotiation: a v2 robot speaks first, with a hello. A legacy
//! robot (the real firmware) says nothing until told `&` once it has booted
//! (its shell prints a banner and a prompt, which is not v2). So a session
//! waits up to [`SessionConfig::negotiation_timeout`] for the first bytes:
//! v2 sync bytes make it a v2 session; anything else, or silence, makes it a
//! legacy session, which sends `&` to enter machine mode (`&` is ignored by a
//! robot already in machine mode, so it is always safe).

use std::collections::VecDeque;
use std::time::Duration;

use crate::fleet::{FleetEvent, Protocol, RobotId, UnansweredCause};
use crate::legacy;
use crate::message::{Command, Reply, Uplink};
use crate::reject::RejectCounts;
use crate::v2;

/// How a session behaves.
#[derive(Debug, Clone, PartialEq)]
pub struct SessionConfig {
    /// Time to wait for a v2 hello before speaking legacy (three hello
    /// intervals, so one or two lost hellos do not demote a v2 robot).
    pub negotiation_timeout: Duration,
    /// v2: send a heartbeat after this long without sending anything; also
    /// offered to the robot in the `HelloAck`.
    pub heartbeat_interval: Duration,
    /// v2: a link that delivers no valid frame for this long is lost
    /// (offered to the robot too, which then stops its motors).
    pub link_timeout: Duration,
    /// v2: a command not acknowledged within this is sent again, byte for
    /// byte.
    pub ack_timeout: Duration,
    /// v2: retransmissions of one command before it is counted unanswered.
    pub max_retransmits: u32,
    /// Legacy: a command whose echo has not come within this is counted
    /// unanswered (legacy commands are never retransmitted: the firmware
    /// cannot tell a repeat from a new command).
    pub answer_timeout: Duration,
    /// v2: a partial frame left in the decoder after this long without
    /// bytes is expired (counted as a length reject).
    pub partial_timeout: Duration,
    /// How often the link task calls [`Session::tick`].
    pub tick_interval: Duration,
    /// A link that has delivered no valid frame (no v2 frame, no legacy
    /// line that decodes) this long after it opened is closed: it reports
    /// [`SessionEvent::TimedOut`] and [`Session::idle`] is true. Silent or
    /// garbage-only peers would otherwise hold a link and a robot record
    /// forever (docs/protocol.md section 3.1).
    pub idle_timeout: Duration,
    /// Commands sent and still waiting for their answer at most; while this
    /// many are pending, [`Session::can_send_command`] is false and the
    /// server leaves further commands in the link's bounded queue.
    pub max_in_flight: usize,
}

impl Default for SessionConfig {
    fn default() -> Self {
        Self {
            negotiation_timeout: Duration::from_millis(u64::from(v2::HELLO_WAIT_MS)),
            heartbeat_interval: Duration::from_millis(u64::from(v2::DEFAULT_HEARTBEAT_MS)),
            link_timeout: Duration::from_millis(u64::from(v2::DEFAULT_TIMEOUT_MS)),
            ack_timeout: Duration::from_millis(300),
            max_retransmits: 3,
            answer_timeout: Duration::from_secs(2),
            partial_timeout: Duration::from_millis(200),
            tick_interval: Duration::from_millis(20),
            idle_timeout: Duration::from_secs(10),
            max_in_flight: 32,
        }
    }
}

/// What a session reports.
#[derive(Debug, Clone, PartialEq)]
pub enum SessionEvent {
    /// The link's robot is known: events that follow are its.
    Identified {
        /// The robot.
        robot_id: RobotId,
        /// The protocol the link speaks.
        protocol: Protocol,
        /// The robot's name (its hello's, or the link's description).
        name: String,
    },
    /// Something for the fleet's bookkeeping of the identified robot.
    Fleet(FleetEvent),
    /// v2: nothing valid arrived for [`SessionConfig::link_timeout`]; or,
    /// on any link, nothing valid ever arrived within
    /// [`SessionConfig::idle_timeout`] ([`Session::idle`]): the link is lost
    /// and should be closed.
    TimedOut,
    /// v2: the robot said `Bye`; the link should be closed.
    Closed,
}

/// A command was given to a session whose robot is not identified yet.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("the link's robot is not identified yet")]
pub struct NotIdentified;

/// A link's command queue was full: the command was not queued.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("the link's command queue is full ({capacity} commands)")]
pub struct QueueFull {
    /// The queue's capacity.
    pub capacity: usize,
}

/// The bounded queue of commands waiting for a link to take them (the
/// server keeps one per link, between the controllers and the link task).
///
/// Policy when full: a new command is refused with [`QueueFull`] (the
/// server counts it `commands_queue_full` and answers the controller with
/// an error), never queued beyond the bound and never dropping an older
/// command silently. A `SetWheelSpeeds` always supersedes every older
/// `SetWheelSpeeds` still queued (they are removed and counted by the
/// caller as `commands_coalesced`), as v2 supersedes an unacknowledged one
/// on the wire; so a stream of wheel commands never fills a queue, and a
/// robot is always driven by the newest one.
///
/// ```
/// use evobot_proto::message::Command;
/// use evobot_proto::session::CommandQueue;
/// let wheels = |s| Command::SetWheelSpeeds { left_mm_s: s, right_mm_s: s, stop_after_ms: 0 };
/// let mut q = CommandQueue::new(2);
/// assert_eq!(q.push(wheels(1)), Ok(0));
/// assert_eq!(q.push(Command::Stop), Ok(0));
/// assert!(q.push(Command::ReadIr).is_err());
/// assert_eq!(q.push(wheels(2)), Ok(1)); // replaces wheels(1)
/// assert_eq!(q.pop(), Some(Command::Stop));
/// assert_eq!(q.pop(), Some(wheels(2)));
/// ```
#[derive(Debug, Clone)]
pub struct CommandQueue {
    capacity: usize,
    queue: VecDeque<Command>,
}

impl CommandQueue {
    /// An empty queue of at most `capacity` commands (at least 1).
    pub fn new(capacity: usize) -> Self {
        Self {
            capacity: capacity.max(1),
            queue: VecDeque::new(),
        }
    }

    /// Queue `command`; returns how many older wheel commands it replaced.
    pub fn push(&mut self, command: Command) -> Result<usize, QueueFull> {
        let mut superseded = 0;
        if matches!(command, Command::SetWheelSpeeds { .. }) {
            let before = self.queue.len();
            self.queue
                .retain(|c| !matches!(c, Command::SetWheelSpeeds { .. }));
            superseded = before - self.queue.len();
        }
        if self.queue.len() >= self.capacity {
            return Err(QueueFull {
                capacity: self.capacity,
            });
        }
        self.queue.push_back(command);
        Ok(superseded)
    }

    /// The oldest queued command.
    pub fn pop(&mut self) -> Option<Command> {
        self.queue.pop_front()
    }

    /// Commands queued.
    pub fn len(&self) -> usize {
        self.queue.len()
    }

    /// Whether nothing is queued.
    pub fn is_empty(&self) -> bool {
        self.queue.is_empty()
    }

    /// Empty the queue; returns how many commands it held.
    pub fn clear(&mut self) -> usize {
        let n = self.queue.len();
        self.queue.clear();
        n
    }
}

/// A command waiting for its answer.
#[derive(Debug, Clone)]
struct Pending {
    /// v2: the command frame's sequence number.
    seq: Option<u32>,
    /// Legacy: the reply the firmware gives to it.
    answer: Option<AnswerKind>,
    /// Legacy: the exact echo, for the commands whose answer repeats their
    /// arguments (`w`, `M`, `K`, `k`).
    echo: Option<Reply>,
    /// First sent; round trips are measured from here.
    sent_at: Duration,
    /// v2: the frame, for retransmission byte for byte.
    frame: Vec<u8>,
    /// v2: last (re)sent.
    last_sent: Duration,
    /// v2: retransmissions so far.
    retransmits: u32,
    /// v2: a wheel command, which a newer wheel command supersedes.
    wheels: bool,
}

/// The kind of legacy reply a command gets, for matching echoes to
/// commands (the firmware answers in order, one line per command).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum AnswerKind {
    MachineMode,
    EndConnection,
    Connection,
    Motor,
    MotorScale,
    EncoderCalibration,
    FlowCalibration,
    Imu,
    Yaw,
    Flow,
    Ir,
    Current,
}

impl AnswerKind {
    /// What the firmware answers to `cmd`, if anything (`ros_shell_connection`:
    /// `s`, `A` (a sensor packet, indistinguishable from the stream) and the
    /// calibration triggers get no line; `M`, `K`, `k` answer only valid
    /// arguments).
    fn of_command(cmd: &Command) -> Option<Self> {
        use Command as C;
        Some(match cmd {
            C::EnterMachineMode => Self::MachineMode,
            C::LeaveMachineMode => Self::EndConnection,
            C::Connect => Self::Connection,
            C::SetWheelSpeeds { .. } => Self::Motor,
            C::MotorScale {
                left_pct,
                right_pct,
            } if (1..=100).contains(left_pct) && (1..=100).contains(right_pct) => Self::MotorScale,
            C::EncoderCalibration {
                increment_milli,
                wheelbase_milli,
            } if *increment_milli > 0 && *wheelbase_milli > 0 => Self::EncoderCalibration,
            C::FlowCalibration {
                left_px_per_mm_milli,
                right_px_per_mm_milli,
                distance_um,
            } if *left_px_per_mm_milli > 0 && *right_px_per_mm_milli > 0 && *distance_um > 0 => {
                Self::FlowCalibration
            }
            C::ReadImu => Self::Imu,
            C::ReadYaw => Self::Yaw,
            C::ReadFlow => Self::Flow,
            C::ReadIr => Self::Ir,
            C::ReadCurrent => Self::Current,
            _ => return None,
        })
    }

    /// The echo the firmware gives to `cmd`, for commands whose answer
    /// repeats their arguments (`ros_shell_connection`'s `sprintf`s of the
    /// parsed values).
    fn echo_of(cmd: &Command) -> Option<Reply> {
        Some(match *cmd {
            Command::SetWheelSpeeds {
                left_mm_s,
                right_mm_s,
                stop_after_ms,
            } => Reply::Motor {
                left_mm_s,
                right_mm_s,
                stop_after_ms: i32::try_from(stop_after_ms).unwrap_or(i32::MAX),
            },
            Command::MotorScale {
                left_pct,
                right_pct,
            } => Reply::MotorScale {
                left_pct,
                right_pct,
            },
            Command::EncoderCalibration {
                increment_milli,
                wheelbase_milli,
            } => Reply::EncoderCalibration {
                increment_milli,
                wheelbase_milli,
            },
            Command::FlowCalibration {
                left_px_per_mm_milli,
                right_px_per_mm_milli,
                distance_um,
            } => Reply::FlowCalibration {
                left_px_per_mm_milli,
                right_px_per_mm_milli,
                distance_um,
            },
            _ => return None,
        })
    }

    fn of_reply(reply: &Reply) -> Option<Self> {
        Some(match reply {
            Reply::MachineMode => Self::MachineMode,
            Reply::EndConnection => Self::EndConnection,
            Reply::Connection => Self::Connection,
            Reply::Motor { .. } => Self::Motor,
            Reply::MotorScale { .. } => Self::MotorScale,
            Reply::EncoderCalibration { .. } => Self::EncoderCalibration,
            Reply::FlowCalibration { .. } => Self::FlowCalibration,
            Reply::Imu { .. } => Self::Imu,
            Reply::Yaw(_) => Self::Yaw,
            Reply::Flow(_) => Self::Flow,
            Reply::Ir(_) => Self::Ir,
            Reply::Current(_) => Self::Current,
            Reply::Text(_) => return None,
        })
    }
}

#[derive(Debug)]
enum State {
    Negotiating {
        buffered: Vec<u8>,
    },
    Legacy {
        decoder: legacy::UplinkDecoder,
        /// Until the first legacy frame is accepted, the first bytes are
        /// kept: a v2 robot that booted slower than the negotiation timeout
        /// is still recognised by its hello.
        probe: Option<Vec<u8>>,
    },
    V2 {
        decoder: v2::Decoder,
        robot_id: Option<RobotId>,
    },
}

/// One link's protocol state.
///
/// ```
/// use std::time::Duration;
/// use evobot_proto::session::{Session, SessionConfig, SessionEvent};
/// use evobot_proto::fleet::Protocol;
/// let mut s = Session::new(SessionConfig::default(), 5, "ttyUSB0", Duration::ZERO);
/// // Silence past the negotiation timeout: the robot is a legacy one.
/// s.tick(Duration::from_secs(2));
/// assert!(matches!(s.poll_event(), Some(SessionEvent::Identified { robot_id: 5, protocol: Protocol::Legacy, .. })));
/// let mut out = Vec::new();
/// while s.poll_transmit(&mut out) {}
/// assert_eq!(out, b"&"); // enter machine mode
/// ```
#[derive(Debug)]
pub struct Session {
    config: SessionConfig,
    state: State,
    legacy_id: RobotId,
    name: String,
    started: Duration,
    events: VecDeque<SessionEvent>,
    transmit: VecDeque<Vec<u8>>,
    pending: VecDeque<Pending>,
    reported_rejects: RejectCounts,
    uplink_seq: v2::SeqTracker,
    next_seq: u32,
    last_sent: Duration,
    last_robot_time: u32,
    negotiation_discarded: usize,
    /// Server time of the last valid frame (v2 link timeout).
    last_heard: Duration,
    timed_out: bool,
    /// Sequence number and robot time of the last hello taken.
    last_hello: Option<(u32, u32)>,
    /// Server time bytes last arrived.
    last_bytes: Duration,
    /// Whether any valid frame (v2 frame or decoded legacy line) arrived.
    heard_valid: bool,
    /// Closed for want of any valid frame within the idle timeout.
    idle: bool,
}

/// Bytes kept to recognise the protocol: the newest ones, as a sliding
/// window, so a v2 header is found after any amount of line noise. Two
/// largest v2 frames always hold a whole header.
const NEGOTIATION_BYTES: usize = 2 * v2::MAX_FRAME_LEN;

/// Append `bytes` to the sliding window `window` of at most
/// [`NEGOTIATION_BYTES`].
fn slide(window: &mut Vec<u8>, bytes: &[u8]) {
    let keep = bytes.len().min(NEGOTIATION_BYTES);
    window.extend_from_slice(&bytes[bytes.len() - keep..]);
    if window.len() > NEGOTIATION_BYTES {
        window.drain(..window.len() - NEGOTIATION_BYTES);
    }
}

impl Session {
    /// A session on a new link opened at `now`. `legacy_id` is the robot's id
    /// if it turns out to speak legacy (which carries no id); `name`
    /// describes the link.
    pub fn new(
        config: SessionConfig,
        legacy_id: RobotId,
        name: impl Into<String>,
        now: Duration,
    ) -> Self {
        Self {
            config,
            state: State::Negotiating {
                buffered: Vec::new(),
            },
            legacy_id,
            name: name.into(),
            started: now,
            events: VecDeque::new(),
            transmit: VecDeque::new(),
            pending: VecDeque::new(),
            reported_rejects: RejectCounts::default(),
            uplink_seq: v2::SeqTracker::new(),
            next_seq: 0,
            last_sent: now,
            last_robot_time: 0,
            negotiation_discarded: 0,
            last_heard: now,
            timed_out: false,
            last_hello: None,
            last_bytes: now,
            heard_valid: false,
            idle: false,
        }
    }

    /// Server time the link last delivered a valid frame (the link's opening
    /// before any).
    pub fn last_heard(&self) -> Duration {
        self.last_heard
    }

    /// Whether the link was given up because nothing valid ever arrived
    /// within [`SessionConfig::idle_timeout`].
    pub fn idle(&self) -> bool {
        self.idle
    }

    /// Whether a new command may be given now: the robot is identified and
    /// fewer than [`SessionConfig::max_in_flight`] commands wait for their
    /// answer.
    pub fn can_send_command(&self) -> bool {
        let identified = match self.state {
            State::Negotiating { .. } | State::V2 { robot_id: None, .. } => false,
            State::Legacy { .. } | State::V2 { .. } => true,
        };
        identified && self.pending.len() < self.config.max_in_flight
    }

    /// Refuse the identity this link just announced (the server found it
    /// taken by a live link, docs/protocol.md section 3.2): whatever was
    /// queued for sending (the `HelloAck`) is withdrawn, a v2 robot is told
    /// `Bye(Other)`, and [`SessionEvent::Closed`] follows. Nothing more is
    /// reported for that robot.
    pub fn refuse_identity(&mut self, now: Duration) {
        self.transmit.clear();
        self.pending.clear();
        if let State::V2 { robot_id, .. } = &mut self.state
            && let Some(id) = robot_id.take()
        {
            self.send_v2_to(id, v2::Message::Bye(v2::ByeReason::Other), now);
        }
        self.timed_out = true;
        self.events.clear();
        self.events.push_back(SessionEvent::Closed);
    }

    /// How often the link task should call [`Session::tick`].
    pub fn tick_interval(&self) -> Duration {
        self.config.tick_interval
    }

    /// The protocol, once decided.
    pub fn protocol(&self) -> Option<Protocol> {
        match self.state {
            State::Negotiating { .. } => None,
            State::Legacy { .. } => Some(Protocol::Legacy),
            State::V2 { .. } => Some(Protocol::V2),
        }
    }

    /// Bytes arrived from the robot at `now`.
    pub fn receive(&mut self, bytes: &[u8], now: Duration) {
        if !bytes.is_empty() {
            self.last_bytes = now;
        }
        if let State::Negotiating { buffered } = &mut self.state {
            let offered = buffered.len() + bytes.len();
            slide(buffered, bytes);
            // Noise that slid out of the window is reported as a framing
            // reject once the robot is known.
            self.negotiation_discarded += offered - buffered.len();
            match v2::detect(buffered) {
                v2::Detected::V2 => {
                    let first = std::mem::take(buffered);
                    self.state = State::V2 {
                        decoder: v2::Decoder::new(v2::Limits::default()),
                        robot_id: None,
                    };
                    self.feed(&first, now);
                }
                v2::Detected::Legacy => {
                    let first = std::mem::take(buffered);
                    self.become_legacy(now);
                    self.feed(&first, now);
                }
                v2::Detected::Undecided => {}
            }
        } else {
            self.feed(bytes, now);
        }
        self.report_rejects();
    }

    /// Time passed: negotiation timeout, heartbeats, answer timeouts.
    pub fn tick(&mut self, now: Duration) {
        if !self.heard_valid
            && !self.timed_out
            && now.saturating_sub(self.started) >= self.config.idle_timeout
        {
            self.timed_out = true;
            self.idle = true;
            self.fail_pending(UnansweredCause::LinkTimeout);
            self.events.push_back(SessionEvent::TimedOut);
            return;
        }
        if matches!(self.state, State::Negotiating { .. })
            && now.saturating_sub(self.started) >= self.config.negotiation_timeout
        {
            let buffered = match &mut self.state {
                State::Negotiating { buffered } => std::mem::take(buffered),
                _ => Vec::new(),
            };
            self.become_legacy(now);
            self.feed(&buffered, now);
            self.report_rejects();
        }
        // A frame cut off by a link hiccup would otherwise sit in the
        // decoder until later bytes complete (and fail) it.
        if now.saturating_sub(self.last_bytes) >= self.config.partial_timeout
            && let State::V2 { decoder, .. } = &mut self.state
            && decoder.buffered() > 0
        {
            decoder.expire_partial();
            self.report_rejects();
        }
        let identified_v2 = matches!(
            self.state,
            State::V2 {
                robot_id: Some(_),
                ..
            }
        );
        if identified_v2 {
            if now.saturating_sub(self.last_heard) >= self.config.link_timeout {
                if !self.timed_out {
                    self.timed_out = true;
                    self.fail_pending(UnansweredCause::LinkTimeout);
                    self.events.push_back(SessionEvent::TimedOut);
                }
                return;
            }
            if now.saturating_sub(self.last_sent) >= self.config.heartbeat_interval {
                self.send_v2(v2::Message::Heartbeat, now);
            }
            // Section 2.11 of docs/protocol.md: resend unacknowledged commands
            // byte for byte, then give up.
            let mut failed = 0;
            let mut resend = Vec::new();
            let (ack_timeout, max) = (self.config.ack_timeout, self.config.max_retransmits);
            self.pending.retain_mut(|p| {
                if now.saturating_sub(p.last_sent) < ack_timeout {
                    return true;
                }
                if p.retransmits >= max {
                    failed += 1;
                    return false;
                }
                p.retransmits += 1;
                p.last_sent = now;
                resend.push(p.frame.clone());
                true
            });
            for frame in resend {
                self.events
                    .push_back(SessionEvent::Fleet(FleetEvent::CommandRetransmitted));
                self.transmit.push_back(frame);
                self.last_sent = now;
            }
            for _ in 0..failed {
                self.events
                    .push_back(SessionEvent::Fleet(FleetEvent::CommandUnanswered(
                        UnansweredCause::NoAnswer,
                    )));
            }
        } else {
            while let Some(p) = self.pending.front() {
                if now.saturating_sub(p.sent_at) < self.config.answer_timeout {
                    break;
                }
                self.pending.pop_front();
                self.events
                    .push_back(SessionEvent::Fleet(FleetEvent::CommandUnanswered(
                        UnansweredCause::NoAnswer,
                    )));
            }
        }
    }

    /// The link is ending (end of stream, write error, shutdown): commands
    /// still waiting for an answer are counted unanswered, and a v2 robot is
    /// told `Bye(Shutdown)` (queued; the caller sends it if it still can).
    pub fn close(&mut self, now: Duration) {
        self.fail_pending(UnansweredCause::LinkClosed);
        if matches!(
            self.state,
            State::V2 {
                robot_id: Some(_),
                ..
            }
        ) && !self.timed_out
        {
            self.send_v2(v2::Message::Bye(v2::ByeReason::Shutdown), now);
        }
    }

    fn fail_pending(&mut self, cause: UnansweredCause) {
        for _ in self.pending.drain(..) {
            self.events
                .push_back(SessionEvent::Fleet(FleetEvent::CommandUnanswered(cause)));
        }
    }

    /// Send `command` to the robot at `now`.
    ///
    /// Before the robot is identified no encoding is known to be safe, and
    /// there is no robot to count the command against: that is
    /// [`NotIdentified`], and nothing is sent. (The server only hands
    /// commands to identified links.)
    pub fn send_command(&mut self, command: Command, now: Duration) -> Result<(), NotIdentified> {
        match &self.state {
            State::Negotiating { .. } | State::V2 { robot_id: None, .. } => {
                return Err(NotIdentified);
            }
            State::Legacy { .. } => {
                let mut out = Vec::new();
                if legacy::encode_command(&command, &mut out).is_err() {
                    self.events
                        .push_back(SessionEvent::Fleet(FleetEvent::CommandInvalid));
                    return Ok(());
                }
                self.transmit.push_back(out);
                self.last_sent = now;
                if let Some(answer) = AnswerKind::of_command(&command) {
                    self.pending.push_back(Pending {
                        seq: None,
                        answer: Some(answer),
                        echo: AnswerKind::echo_of(&command),
                        sent_at: now,
                        frame: Vec::new(),
                        last_sent: now,
                        retransmits: 0,
                        wheels: false,
                    });
                }
            }
            State::V2 { .. } => {
                let wheels = matches!(command, Command::SetWheelSpeeds { .. });
                if wheels {
                    // A newer wheel command makes an unacknowledged older
                    // one moot: it is no longer retransmitted.
                    let before = self.pending.len();
                    self.pending.retain(|p| !p.wheels);
                    for _ in self.pending.len()..before {
                        self.events
                            .push_back(SessionEvent::Fleet(FleetEvent::CommandSuperseded));
                    }
                }
                let seq = self.send_v2(v2::Message::Command(command), now);
                let frame = self.transmit.back().cloned().unwrap_or_default();
                self.pending.push_back(Pending {
                    seq: Some(seq),
                    answer: None,
                    echo: None,
                    sent_at: now,
                    frame,
                    last_sent: now,
                    retransmits: 0,
                    wheels,
                });
            }
        }
        self.events
            .push_back(SessionEvent::Fleet(FleetEvent::CommandSent));
        Ok(())
    }

    /// The next event, if any.
    pub fn poll_event(&mut self) -> Option<SessionEvent> {
        self.events.pop_front()
    }

    /// Append the next chunk of bytes to send to `out`; `false` when there
    /// is nothing left.
    pub fn poll_transmit(&mut self, out: &mut Vec<u8>) -> bool {
        match self.transmit.pop_front() {
            Some(bytes) => {
                out.extend_from_slice(&bytes);
                true
            }
            None => false,
        }
    }

    fn v2_params(&self) -> v2::SessionParams {
        v2::SessionParams {
            heartbeat_ms: self.config.heartbeat_interval.as_millis() as u32,
            timeout_ms: self.config.link_timeout.as_millis() as u32,
            ..v2::SessionParams::default()
        }
    }

    fn become_legacy(&mut self, now: Duration) {
        self.state = State::Legacy {
            decoder: legacy::UplinkDecoder::new(legacy::UplinkLimits::default()),
            probe: Some(Vec::new()),
        };
        self.events.push_back(SessionEvent::Identified {
            robot_id: self.legacy_id,
            protocol: Protocol::Legacy,
            name: self.name.clone(),
        });
        // Enter machine mode. Its `&` answer is not tracked: a robot already
        // in machine mode ignores `&` and gives none.
        let mut out = Vec::new();
        if legacy::encode_command(&Command::EnterMachineMode, &mut out).is_ok() {
            self.transmit.push_back(out);
        }
        self.last_sent = now;
    }

    fn feed(&mut self, bytes: &[u8], now: Duration) {
        if bytes.is_empty() {
            return;
        }
        match &mut self.state {
            State::Negotiating { .. } => {}
            State::Legacy { decoder, probe } => {
                if let Some(p) = probe {
                    slide(p, bytes);
                    if v2::detect(p) == v2::Detected::V2 {
                        // The legacy decoder has already counted the bytes
                        // before the window; the window goes to v2.
                        let first = std::mem::take(p);
                        // Not a legacy robot after all: start over as v2.
                        // The identity announced as legacy is withdrawn
                        // by the v2 identification that follows.
                        self.state = State::V2 {
                            decoder: v2::Decoder::new(v2::Limits::default()),
                            robot_id: None,
                        };
                        self.reported_rejects = RejectCounts::default();
                        self.feed(&first, now);
                        return;
                    }
                }
                decoder.feed(bytes);
                let mut got = Vec::new();
                while let Some(msg) = decoder.poll() {
                    got.push(msg);
                }
                if !got.is_empty() {
                    *probe = None;
                    self.heard_valid = true;
                    self.last_heard = now;
                }
                for msg in got {
                    self.on_legacy(msg, now);
                }
            }
            State::V2 { decoder, .. } => {
                decoder.feed(bytes);
                let mut got = Vec::new();
                while let Some(frame) = decoder.poll() {
                    got.push(frame);
                }
                for frame in got {
                    self.on_v2(frame, now);
                }
            }
        }
    }

    fn on_legacy(&mut self, msg: Uplink, now: Duration) {
        match msg {
            Uplink::Sensor(packet) => {
                self.events
                    .push_back(SessionEvent::Fleet(FleetEvent::Sensor {
                        packet,
                        seq: None,
                        fresh: true,
                    }))
            }
            Uplink::Reply(reply) => {
                // The firmware answers in order, but an answer lost on the
                // way leaves its command pending: an echo that repeats its
                // command's arguments is matched to that command, not to
                // the oldest one of its kind (whose echo was the lost one),
                // so a loss neither shifts every later round trip by a
                // command period nor is charged to a later command.
                if let Some(kind) = AnswerKind::of_reply(&reply)
                    && let Some(i) = self
                        .pending
                        .iter()
                        .position(|p| p.answer == Some(kind) && p.echo.as_ref() == Some(&reply))
                        .or_else(|| self.pending.iter().position(|p| p.answer == Some(kind)))
                {
                    let p = self.pending.remove(i).expect("index from position");
                    self.events
                        .push_back(SessionEvent::Fleet(FleetEvent::CommandAcked {
                            rtt: now.saturating_sub(p.sent_at),
                        }));
                }
                self.events
                    .push_back(SessionEvent::Fleet(FleetEvent::Reply(reply)));
            }
        }
    }

    fn on_v2(&mut self, frame: v2::Frame, now: Duration) {
        let State::V2 { robot_id, .. } = &self.state else {
            return;
        };
        if robot_id.is_some_and(|id| id != frame.robot_id) {
            // A frame naming another robot on this robot's link (a second
            // robot with the same link, or a misconfigured id): counted,
            // never mixed into this robot's data.
            self.events
                .push_back(SessionEvent::Fleet(FleetEvent::Foreign));
            return;
        }
        self.last_heard = now;
        if robot_id.is_none() {
            // Nothing counts before the hello: a robot's first frame names it.
            let v2::Message::Hello(hello) = &frame.message else {
                return;
            };
            let answer = v2::answer_hello(hello, frame.robot_id, &self.v2_params());
            if !matches!(answer, v2::Message::HelloAck(_)) {
                // No common version: say so, to the robot that asked, and
                // stay unidentified.
                self.last_robot_time = frame.robot_time_ms;
                self.send_v2_to(frame.robot_id, answer, now);
                return;
            }
            if let State::V2 { robot_id, .. } = &mut self.state {
                *robot_id = Some(frame.robot_id);
            }
            self.heard_valid = true;
            let name = if hello.name.is_empty() {
                self.name.clone()
            } else {
                hello.name.clone()
            };
            self.events.push_back(SessionEvent::Identified {
                robot_id: frame.robot_id,
                protocol: Protocol::V2,
                name,
            });
            self.uplink_seq = v2::SeqTracker::new();
            self.uplink_seq.observe(frame.seq);
            self.last_robot_time = frame.robot_time_ms;
            self.last_hello = Some((frame.seq, frame.robot_time_ms));
            self.send_v2(answer, now);
            return;
        }
        if let v2::Message::Hello(hello) = &frame.message {
            if self.last_hello == Some((frame.seq, frame.robot_time_ms)) {
                // The same hello twice (the link repeated it): a duplicate,
                // not a restart.
                self.events
                    .push_back(SessionEvent::Fleet(FleetEvent::Sequence {
                        lost: 0,
                        duplicates: 1,
                        late: 0,
                        stale: 0,
                    }));
                return;
            }
            self.last_hello = Some((frame.seq, frame.robot_time_ms));
            // Section 2.7.1: a hello in an established session is a robot that
            // restarted: answer again, start its sequence afresh, and fail
            // what it will never acknowledge.
            let answer = v2::answer_hello(hello, frame.robot_id, &self.v2_params());
            self.uplink_seq = v2::SeqTracker::new();
            self.uplink_seq.observe(frame.seq);
            self.last_robot_time = frame.robot_time_ms;
            self.fail_pending(UnansweredCause::RobotRestart);
            self.send_v2(answer, now);
            return;
        }
        let mut fresh = true;
        let seq_event = |lost, duplicates, late, stale| {
            SessionEvent::Fleet(FleetEvent::Sequence {
                lost,
                duplicates,
                late,
                stale,
            })
        };
        match self.uplink_seq.observe(frame.seq) {
            v2::SeqStatus::First | v2::SeqStatus::InOrder => {}
            v2::SeqStatus::Gap(lost) => self.events.push_back(seq_event(u64::from(lost), 0, 0, 0)),
            // Seen before: a repeat carries nothing new.
            v2::SeqStatus::Duplicate => {
                self.events.push_back(seq_event(0, 1, 0, 0));
                return;
            }
            // Counted lost by a gap, arrived after all: new, but older than
            // what the controller already has.
            v2::SeqStatus::Late => {
                self.events.push_back(seq_event(0, 0, 1, 0));
                fresh = false;
            }
            v2::SeqStatus::Stale => {
                self.events.push_back(seq_event(0, 0, 0, 1));
                return;
            }
        }
        if fresh {
            self.last_robot_time = frame.robot_time_ms;
        }
        match frame.message {
            v2::Message::Sensor(packet) => {
                self.events
                    .push_back(SessionEvent::Fleet(FleetEvent::Sensor {
                        packet,
                        seq: Some(frame.seq),
                        fresh,
                    }))
            }
            v2::Message::Reply(reply) => self
                .events
                .push_back(SessionEvent::Fleet(FleetEvent::Reply(reply))),
            v2::Message::Heartbeat => self
                .events
                .push_back(SessionEvent::Fleet(FleetEvent::Heartbeat)),
            v2::Message::CommandAck(ack) => {
                if let Some(i) = self
                    .pending
                    .iter()
                    .position(|p| p.seq == Some(ack.acked_seq))
                {
                    let p = self.pending.remove(i).expect("index from position");
                    let rtt = now.saturating_sub(p.sent_at);
                    // `Duplicate` means executed earlier (its first ack was
                    // lost): acknowledged. The others mean not executed.
                    let event = match ack.status {
                        v2::AckStatus::Ok | v2::AckStatus::Duplicate => {
                            FleetEvent::CommandAcked { rtt }
                        }
                        v2::AckStatus::InvalidArgument
                        | v2::AckStatus::Unsupported
                        | v2::AckStatus::Busy => FleetEvent::CommandRefused { rtt },
                    };
                    self.events.push_back(SessionEvent::Fleet(event));
                }
                // A one-shot reading rides on its acknowledgement.
                if let Some(reply) = ack.reply {
                    self.events
                        .push_back(SessionEvent::Fleet(FleetEvent::Reply(reply)));
                }
            }
            // A second hello on the same link is a robot that restarted
            // without the link noticing: answer it again.
            v2::Message::Hello(_) => {}
            // The robot is going away: end the link now rather than wait
            // for the timeout.
            v2::Message::Bye(_) => {
                self.fail_pending(UnansweredCause::RobotBye);
                self.events.push_back(SessionEvent::Closed);
            }
            // Robots never send these; ignore rather than fail.
            v2::Message::HelloAck(_) | v2::Message::Command(_) => {}
        }
    }

    /// Encode `message` as the next downlink frame; returns its sequence
    /// number.
    fn send_v2(&mut self, message: v2::Message, now: Duration) -> u32 {
        let robot_id = match self.state {
            State::V2 { robot_id, .. } => robot_id.unwrap_or(0),
            _ => 0,
        };
        self.send_v2_to(robot_id, message, now)
    }

    fn send_v2_to(&mut self, robot_id: RobotId, message: v2::Message, now: Duration) -> u32 {
        let seq = self.next_seq;
        self.next_seq = self.next_seq.wrapping_add(1);
        let frame = v2::Frame {
            robot_id,
            seq,
            // Downlink frames echo the robot's latest clock (docs/protocol.md).
            robot_time_ms: self.last_robot_time,
            message,
        };
        let mut out = Vec::new();
        // Server messages are small and bounded; an encoding failure would be
        // a bug in the message set, not bad input, and the frame is dropped.
        if v2::encode(&frame, &mut out).is_ok() {
            self.transmit.push_back(out);
        }
        self.last_sent = now;
        seq
    }

    fn report_rejects(&mut self) {
        // Until the robot is known, rejects stay in the decoder's counts and
        // go out with the first report after identification: none is lost.
        let now = match &self.state {
            State::Negotiating { .. } | State::V2 { robot_id: None, .. } => return,
            State::Legacy { decoder, .. } => *decoder.rejects(),
            State::V2 { decoder, .. } => *decoder.rejects(),
        };
        let discarded = std::mem::take(&mut self.negotiation_discarded);
        if now != self.reported_rejects || discarded > 0 {
            let r = &self.reported_rejects;
            let mut delta = RejectCounts {
                crc: now.crc.saturating_sub(r.crc),
                framing: now.framing.saturating_sub(r.framing),
                length: now.length.saturating_sub(r.length),
                parse: now.parse.saturating_sub(r.parse),
                bytes_discarded: now.bytes_discarded.saturating_sub(r.bytes_discarded),
            };
            if discarded > 0 {
                delta.record(crate::reject::RejectReason::Framing, discarded);
            }
            self.reported_rejects = now;
            self.events
                .push_back(SessionEvent::Fleet(FleetEvent::Rejected(delta)));
        }
    }
}
