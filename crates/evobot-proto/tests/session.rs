//! The server side of one link, driven frame by frame in simulated time:
//! negotiation, retransmission, supersession, refusals, restarts, Bye,
//! link timeout and the accounting of commands left pending at the end.

use std::time::Duration;

use evobot_proto::fleet::{FleetEvent, Protocol, UnansweredCause};
use evobot_proto::legacy;
use evobot_proto::message::{Command, Reply, Uplink};
use evobot_proto::session::{Session, SessionConfig, SessionEvent};
use evobot_proto::v2::{self, AckStatus, CommandAck, Frame, Hello, Message, VersionSet};

const ID: u16 = 4;

fn ms(t: u64) -> Duration {
    Duration::from_millis(t)
}

fn frame(seq: u32, t: u32, message: Message) -> Vec<u8> {
    Frame {
        robot_id: ID,
        seq,
        robot_time_ms: t,
        message,
    }
    .to_bytes()
    .unwrap()
}

fn hello() -> Message {
    Message::Hello(Hello {
        versions: VersionSet::V2,
        name: "r4".into(),
        ..Hello::default()
    })
}

/// Everything the session sent, decoded.
fn sent(s: &mut Session) -> Vec<Frame> {
    let mut bytes = Vec::new();
    while s.poll_transmit(&mut bytes) {}
    let mut d = v2::Decoder::new(v2::Limits::default());
    d.feed(&bytes);
    std::iter::from_fn(|| d.poll()).collect()
}

fn events(s: &mut Session) -> Vec<SessionEvent> {
    std::iter::from_fn(|| s.poll_event()).collect()
}

fn count(evs: &[SessionEvent], want: fn(&FleetEvent) -> bool) -> usize {
    evs.iter()
        .filter(|e| matches!(e, SessionEvent::Fleet(f) if want(f)))
        .count()
}

/// A session with robot `ID` identified over v2.
fn identified() -> Session {
    let mut s = Session::new(SessionConfig::default(), 900, "test", ms(0));
    s.receive(&frame(0, 10, hello()), ms(1));
    let evs = events(&mut s);
    assert!(matches!(
        evs[0],
        SessionEvent::Identified {
            robot_id: ID,
            protocol: Protocol::V2,
            ..
        }
    ));
    let acks = sent(&mut s);
    assert!(matches!(acks[0].message, Message::HelloAck(a) if a.robot_id == ID && a.version == 2));
    // The downlink echoes the robot's clock.
    assert_eq!(acks[0].robot_time_ms, 10);
    s
}

#[test]
fn unacknowledged_commands_are_resent_byte_for_byte_then_counted_unanswered() {
    let mut s = identified();
    s.send_command(Command::ReadYaw, ms(100)).unwrap();
    let first = sent(&mut s);
    assert_eq!(first.len(), 1);
    let seq = first[0].seq;
    let mut resent = 0;
    // Robot frames keep the link alive; the acks never come.
    for (k, t) in (110..=1400).step_by(10).enumerate() {
        s.receive(&frame(1 + k as u32, t as u32, Message::Heartbeat), ms(t));
        s.tick(ms(t));
        for f in sent(&mut s) {
            if let Message::Command(Command::ReadYaw) = f.message {
                assert_eq!(f.seq, seq, "a retransmission keeps its number");
                resent += 1;
            }
        }
    }
    assert_eq!(resent, 3, "300 ms apart, three times");
    let evs = events(&mut s);
    assert_eq!(
        count(&evs, |e| matches!(e, FleetEvent::CommandRetransmitted)),
        3
    );
    assert_eq!(
        count(&evs, |e| matches!(
            e,
            FleetEvent::CommandUnanswered(UnansweredCause::NoAnswer)
        )),
        1
    );
}

#[test]
fn acks_end_retransmission_and_refusals_are_told_apart() {
    let mut s = identified();
    s.send_command(Command::ReadYaw, ms(100)).unwrap();
    s.send_command(
        Command::MotorScale {
            left_pct: 0,
            right_pct: 50,
        },
        ms(100),
    )
    .unwrap();
    let cmds = sent(&mut s);
    let ack = |seq: u32, status| {
        Message::CommandAck(CommandAck {
            acked_seq: seq,
            status,
            reply: None,
        })
    };
    s.receive(&frame(1, 150, ack(cmds[0].seq, AckStatus::Ok)), ms(150));
    s.receive(
        &frame(2, 160, ack(cmds[1].seq, AckStatus::InvalidArgument)),
        ms(160),
    );
    for t in (170..1500).step_by(10) {
        s.receive(&frame(3 + t as u32, t as u32, Message::Heartbeat), ms(t));
        s.tick(ms(t));
    }
    assert!(
        sent(&mut s)
            .iter()
            .all(|f| !matches!(f.message, Message::Command(_)))
    );
    let evs = events(&mut s);
    assert_eq!(
        count(&evs, |e| matches!(e, FleetEvent::CommandAcked { .. })),
        1
    );
    assert_eq!(
        count(&evs, |e| matches!(e, FleetEvent::CommandRefused { .. })),
        1
    );
    assert_eq!(
        count(&evs, |e| matches!(e, FleetEvent::CommandUnanswered(_))),
        0
    );
}

#[test]
fn a_newer_wheel_command_supersedes_an_unacknowledged_one() {
    let mut s = identified();
    let w = |v| Command::SetWheelSpeeds {
        left_mm_s: v,
        right_mm_s: v,
        stop_after_ms: 0,
    };
    s.send_command(w(10), ms(100)).unwrap();
    s.send_command(w(20), ms(150)).unwrap();
    let _ = sent(&mut s);
    s.receive(&frame(1, 200, Message::Heartbeat), ms(450));
    s.tick(ms(460));
    let resent = sent(&mut s);
    // Only the newer one is resent.
    assert_eq!(resent.len(), 1);
    assert!(matches!(resent[0].message, Message::Command(c) if c == w(20)));
    let evs = events(&mut s);
    assert_eq!(
        count(&evs, |e| matches!(e, FleetEvent::CommandSuperseded)),
        1
    );
}

#[test]
fn a_new_hello_is_a_restart_and_the_same_hello_twice_a_duplicate() {
    let mut s = identified();
    s.send_command(Command::ReadIr, ms(100)).unwrap();
    let _ = sent(&mut s);
    // The first hello again (same seq and time): a duplicate.
    s.receive(&frame(0, 10, hello()), ms(120));
    let evs = events(&mut s);
    assert!(evs.iter().any(|e| matches!(
        e,
        SessionEvent::Fleet(FleetEvent::Sequence { duplicates: 1, .. })
    )));
    assert!(sent(&mut s).is_empty());
    // A rebooted robot: seq and clock start over.
    s.receive(&frame(0, 5, hello()), ms(130));
    let evs = events(&mut s);
    assert_eq!(
        count(&evs, |e| matches!(
            e,
            FleetEvent::CommandUnanswered(UnansweredCause::RobotRestart)
        )),
        1
    );
    assert!(matches!(sent(&mut s)[0].message, Message::HelloAck(_)));
    // Its sequence restarted: frame 1 is in order, nothing lost.
    s.receive(&frame(1, 80, Message::Heartbeat), ms(140));
    let evs = events(&mut s);
    assert_eq!(count(&evs, |e| matches!(e, FleetEvent::Sequence { .. })), 0);
}

#[test]
fn bye_closes_silence_times_out_and_close_counts_what_is_pending() {
    let mut s = identified();
    s.receive(&frame(1, 20, Message::Bye(v2::ByeReason::Shutdown)), ms(50));
    assert!(events(&mut s).contains(&SessionEvent::Closed));

    let mut s = identified();
    s.send_command(Command::ReadImu, ms(10)).unwrap();
    for t in (20..=2100).step_by(20) {
        s.tick(ms(t));
    }
    let evs = events(&mut s);
    assert!(evs.contains(&SessionEvent::TimedOut));
    // Its retransmissions ran out (4 x 300 ms) before the link timeout.
    assert_eq!(
        count(&evs, |e| matches!(
            e,
            FleetEvent::CommandUnanswered(UnansweredCause::NoAnswer)
        )),
        1
    );
    // One sent within the retransmission horizon of the timeout goes with
    // the link.
    let mut s = identified();
    s.send_command(Command::ReadImu, ms(1_500)).unwrap();
    for t in (20..=2100).step_by(20) {
        s.tick(ms(t));
    }
    let evs = events(&mut s);
    assert!(evs.contains(&SessionEvent::TimedOut));
    assert_eq!(
        count(&evs, |e| matches!(
            e,
            FleetEvent::CommandUnanswered(UnansweredCause::LinkTimeout)
        )),
        1
    );
    assert_eq!(
        count(&evs, |e| matches!(e, FleetEvent::CommandUnanswered(_))),
        1
    );

    // A robot that says Bye takes its pending commands with it.
    let mut s = identified();
    s.send_command(Command::ReadIr, ms(10)).unwrap();
    s.receive(&frame(1, 20, Message::Bye(v2::ByeReason::Shutdown)), ms(50));
    let evs = events(&mut s);
    assert_eq!(
        count(&evs, |e| matches!(
            e,
            FleetEvent::CommandUnanswered(UnansweredCause::RobotBye)
        )),
        1
    );

    let mut s = identified();
    s.send_command(Command::ReadCurrent, ms(10)).unwrap();
    let _ = sent(&mut s);
    s.close(ms(20));
    let evs = events(&mut s);
    assert_eq!(
        count(&evs, |e| matches!(
            e,
            FleetEvent::CommandUnanswered(UnansweredCause::LinkClosed)
        )),
        1
    );
    assert!(matches!(
        sent(&mut s)[0].message,
        Message::Bye(v2::ByeReason::Shutdown)
    ));
}

#[test]
fn nothing_is_sent_before_identification_and_noise_is_counted_later() {
    let mut s = Session::new(SessionConfig::default(), 900, "test", ms(0));
    assert!(s.send_command(Command::Stop, ms(1)).is_err());
    // Line noise without a line end, then a v2 hello.
    s.receive(&[0xFFu8; 100], ms(2));
    s.receive(&frame(0, 3, hello()), ms(3));
    let evs = events(&mut s);
    assert!(matches!(
        evs[0],
        SessionEvent::Identified { robot_id: ID, .. }
    ));
    let rejected: u64 = evs
        .iter()
        .filter_map(|e| match e {
            SessionEvent::Fleet(FleetEvent::Rejected(r)) => Some(r.bytes_discarded),
            _ => None,
        })
        .sum();
    assert_eq!(rejected, 100, "every noise byte accounted for");
}

#[test]
fn a_frame_cut_short_is_expired_after_silence_and_counted() {
    let mut s = identified();
    let f = frame(1, 20, Message::Heartbeat);
    s.receive(&f[..f.len() - 3], ms(30));
    s.tick(ms(100));
    assert!(
        events(&mut s)
            .iter()
            .all(|e| !matches!(e, SessionEvent::Fleet(FleetEvent::Rejected(_))))
    );
    s.tick(ms(240));
    let evs = events(&mut s);
    let r = evs
        .iter()
        .find_map(|e| match e {
            SessionEvent::Fleet(FleetEvent::Rejected(r)) => Some(*r),
            _ => None,
        })
        .expect("the partial frame is counted");
    assert_eq!((r.length, r.bytes_discarded), (1, f.len() as u64 - 3));
    // The next whole frame is decoded as usual.
    s.receive(&frame(2, 300, Message::Heartbeat), ms(300));
    assert!(events(&mut s).contains(&SessionEvent::Fleet(FleetEvent::Heartbeat)));
}

#[test]
fn frames_naming_another_robot_are_counted_and_dropped() {
    let mut s = identified();
    let other = Frame {
        robot_id: ID + 1,
        seq: 1,
        robot_time_ms: 20,
        message: Message::Heartbeat,
    }
    .to_bytes()
    .unwrap();
    s.receive(&other, ms(20));
    let evs = events(&mut s);
    assert_eq!(count(&evs, |e| matches!(e, FleetEvent::Foreign)), 1);
    assert_eq!(count(&evs, |e| matches!(e, FleetEvent::Heartbeat)), 0);
    // The link's own robot is unaffected: its next frame is in order.
    s.receive(&frame(1, 30, Message::Heartbeat), ms(30));
    let evs = events(&mut s);
    assert_eq!(count(&evs, |e| matches!(e, FleetEvent::Heartbeat)), 1);
    assert_eq!(count(&evs, |e| matches!(e, FleetEvent::Sequence { .. })), 0);
}

/// A legacy session on which the robot is in machine mode.
fn legacy_session() -> Session {
    let mut s = Session::new(SessionConfig::default(), 5, "ttyUSB0", Duration::ZERO);
    s.tick(ms(2_000));
    let evs = events(&mut s);
    assert!(evs.iter().any(|e| matches!(
        e,
        SessionEvent::Identified {
            protocol: Protocol::Legacy,
            ..
        }
    )));
    let mut out = Vec::new();
    while s.poll_transmit(&mut out) {}
    assert_eq!(out, b"&");
    s
}

fn legacy_line(reply: Reply) -> Vec<u8> {
    let mut out = Vec::new();
    legacy::encode_uplink(&Uplink::Reply(reply), &mut out).unwrap();
    out
}

#[test]
fn a_lost_legacy_echo_is_charged_to_its_own_command() {
    // Regression: echoes were matched to the oldest pending command of their
    // kind, so after one lost `L=...` echo every later wheel echo was taken
    // for the previous command's (a round trip one command period too long)
    // and the newest command was the one counted unanswered.
    let mut s = legacy_session();
    let w = |v| Command::SetWheelSpeeds {
        left_mm_s: v,
        right_mm_s: -v,
        stop_after_ms: 500,
    };
    let echo = |v| Reply::Motor {
        left_mm_s: v,
        right_mm_s: -v,
        stop_after_ms: 500,
    };
    s.send_command(w(50), ms(2_000)).unwrap();
    // Its echo is lost. The next command's arrives 3 ms after it is sent.
    s.send_command(w(70), ms(3_000)).unwrap();
    s.receive(&legacy_line(echo(70)), ms(3_003));
    let evs = events(&mut s);
    let rtts: Vec<Duration> = evs
        .iter()
        .filter_map(|e| match e {
            SessionEvent::Fleet(FleetEvent::CommandAcked { rtt }) => Some(*rtt),
            _ => None,
        })
        .collect();
    assert_eq!(rtts, [ms(3)]);
    // The first command, not the second, times out.
    s.tick(ms(4_000));
    let evs = events(&mut s);
    assert_eq!(
        count(&evs, |e| matches!(
            e,
            FleetEvent::CommandUnanswered(UnansweredCause::NoAnswer)
        )),
        1
    );
    s.tick(ms(5_100));
    assert_eq!(
        count(&events(&mut s), |e| matches!(
            e,
            FleetEvent::CommandUnanswered(_)
        )),
        0
    );
    // Readings carry nothing to tell commands apart: the oldest of the kind
    // takes the answer, as before.
    s.send_command(Command::ReadYaw, ms(6_000)).unwrap();
    s.send_command(Command::ReadYaw, ms(6_010)).unwrap();
    s.receive(&legacy_line(Reply::Yaw(1.5)), ms(6_020));
    let evs = events(&mut s);
    assert!(evs.contains(&SessionEvent::Fleet(FleetEvent::CommandAcked {
        rtt: ms(20)
    })));
}

#[test]
fn unanswered_commands_are_counted_by_cause() {
    use evobot_proto::fleet::Fleet;
    let mut fleet = Fleet::default();
    let t = Duration::ZERO;
    fleet.apply(
        1,
        FleetEvent::Connected {
            protocol: Protocol::V2,
            name: "a".into(),
        },
        t,
    );
    for cause in [
        UnansweredCause::NoAnswer,
        UnansweredCause::LinkTimeout,
        UnansweredCause::RobotRestart,
        UnansweredCause::RobotBye,
        UnansweredCause::LinkClosed,
        UnansweredCause::LinkClosed,
    ] {
        fleet.apply(1, FleetEvent::CommandUnanswered(cause), t);
    }
    let c = fleet.totals();
    assert_eq!(c.commands_unanswered, 6);
    assert_eq!(
        [
            c.unanswered_no_answer,
            c.unanswered_link_timeout,
            c.unanswered_robot_restart,
            c.unanswered_robot_bye,
            c.unanswered_link_closed
        ],
        [1, 1, 1, 1, 2]
    );
}
