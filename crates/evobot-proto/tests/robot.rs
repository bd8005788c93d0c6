//! The virtual robot's firmware behaviour, in simulated time: the boot
//! shell, machine mode, the packet period on the main-loop grid, command
//! answers, the legacy `s` quirk, and the v2 handshake and timeouts.

use std::time::Duration;

use evobot_proto::fleet::Protocol;
use evobot_proto::legacy::{UplinkDecoder, UplinkLimits, encode_command};
use evobot_proto::message::{Command, Reply, Uplink};
use evobot_proto::robot::{BOOT_BANNER, VirtualFirmware, VirtualRobotConfig};
use evobot_proto::v2::{self, Frame, HelloAck, Message};

fn ms(t: u64) -> Duration {
    Duration::from_millis(t)
}

fn legacy(period_ms: u32, loop_ms: u32) -> VirtualFirmware {
    VirtualFirmware::new(VirtualRobotConfig {
        protocol: Protocol::Legacy,
        period_ms,
        loop_ms,
        ..VirtualRobotConfig::default()
    })
    .unwrap()
}

fn drain(fw: &mut VirtualFirmware) -> Vec<Vec<u8>> {
    std::iter::from_fn(|| fw.poll_transmit()).collect()
}

/// The legacy frames among `chunks`, decoded.
fn uplinks(chunks: &[Vec<u8>]) -> Vec<Uplink> {
    let mut d = UplinkDecoder::new(UplinkLimits::default());
    for c in chunks {
        d.feed(c);
    }
    std::iter::from_fn(|| d.poll()).collect()
}

fn command(c: Command) -> Vec<u8> {
    let mut out = Vec::new();
    encode_command(&c, &mut out).unwrap();
    out
}

#[test]
fn the_shell_echoes_until_ampersand_then_machine_mode_streams_on_the_loop_grid() {
    let mut fw = legacy(70, 20);
    assert_eq!(drain(&mut fw), vec![BOOT_BANNER.to_vec()]);
    fw.receive(b"help", ms(5));
    fw.advance_to(ms(20));
    assert_eq!(drain(&mut fw), vec![b"help".to_vec()]);
    // Nothing streams in the shell.
    fw.advance_to(ms(500));
    assert!(drain(&mut fw).is_empty());
    fw.receive(b"&", ms(505));
    fw.advance_to(ms(1500));
    let frames = uplinks(&drain(&mut fw));
    assert_eq!(frames[0], Uplink::Reply(Reply::MachineMode));
    let times: Vec<u64> = frames[1..]
        .iter()
        .map(|f| match f {
            Uplink::Sensor(p) => p.time_ms,
            other => panic!("{other:?}"),
        })
        .collect();
    // 70 ms period on a 20 ms loop: every 80 ms, on the loop's ticks.
    assert!(times.len() >= 10);
    assert!(times.windows(2).all(|w| w[1] - w[0] == 80), "{times:?}");
    assert!(times.iter().all(|t| t % 20 == 0));
    // Machine mode echoes nothing; `$` leaves it and the shell echoes again.
    fw.receive(b"$x", ms(1510));
    fw.advance_to(ms(1600));
    let chunks = drain(&mut fw);
    assert!(chunks.contains(&b"x".to_vec()));
    assert!(uplinks(&chunks).contains(&Uplink::Reply(Reply::EndConnection)));
}

#[test]
fn the_firmwares_own_80_ms_gives_100_ms_packets() {
    let mut fw = legacy(80, 20);
    fw.receive(b"&", ms(0));
    fw.advance_to(ms(2000));
    let times: Vec<u64> = uplinks(&drain(&mut fw))
        .iter()
        .filter_map(|f| match f {
            Uplink::Sensor(p) => Some(p.time_ms),
            _ => None,
        })
        .collect();
    assert!(times.windows(2).all(|w| w[1] - w[0] == 100), "{times:?}");
}

#[test]
fn commands_are_answered_at_the_next_loop_tick_as_the_firmware_does() {
    let mut fw = legacy(70, 20);
    fw.receive(b"&", ms(0));
    fw.advance_to(ms(100));
    let _ = drain(&mut fw);
    let w = Command::SetWheelSpeeds {
        left_mm_s: 100,
        right_mm_s: 100,
        stop_after_ms: 0,
    };
    fw.receive(&command(w), ms(105));
    fw.advance_to(ms(119));
    assert!(
        uplinks(&drain(&mut fw)).is_empty(),
        "not before the tick at 120 ms"
    );
    fw.advance_to(ms(120));
    assert_eq!(
        uplinks(&drain(&mut fw)),
        vec![Uplink::Reply(Reply::Motor {
            left_mm_s: 100,
            right_mm_s: 100,
            stop_after_ms: 0
        })]
    );
    // `M` out of range gets no answer, as on the firmware.
    fw.receive(
        &command(Command::MotorScale {
            left_pct: 50,
            right_pct: 60,
        }),
        ms(121),
    );
    fw.receive(&command(Command::Connect), ms(122));
    fw.advance_to(ms(140));
    let answers = uplinks(&drain(&mut fw));
    assert!(answers.contains(&Uplink::Reply(Reply::MotorScale {
        left_pct: 50,
        right_pct: 60
    })));
    assert!(answers.contains(&Uplink::Reply(Reply::Connection)));
}

#[test]
fn legacy_s_only_zeroes_the_outputs_until_the_next_speed_loop_tick() {
    let mut fw = legacy(70, 20);
    fw.receive(b"&", ms(0));
    fw.receive(
        &command(Command::SetWheelSpeeds {
            left_mm_s: 120,
            right_mm_s: 120,
            stop_after_ms: 0,
        }),
        ms(1),
    );
    fw.advance_to(ms(1000));
    assert!(fw.robot().motor_outputs()[0] > 0);
    fw.receive(&command(Command::Stop), ms(1001));
    fw.advance_to(ms(1020));
    assert_eq!(fw.robot().motor_outputs(), [0, 0]);
    fw.advance_to(ms(1200));
    assert!(
        fw.robot().motor_outputs()[0] > 0,
        "the integral loop drives the motors again"
    );
}

fn wheels(v: i32) -> Command {
    Command::SetWheelSpeeds {
        left_mm_s: v,
        right_mm_s: v,
        stop_after_ms: 0,
    }
}

fn v2_robot() -> VirtualFirmware {
    VirtualFirmware::new(VirtualRobotConfig {
        protocol: Protocol::V2,
        robot_id: 3,
        ..VirtualRobotConfig::default()
    })
    .unwrap()
}

fn v2_frames(chunks: &[Vec<u8>]) -> Vec<Frame> {
    let mut d = v2::Decoder::new(v2::Limits::default());
    for c in chunks {
        d.feed(c);
    }
    std::iter::from_fn(|| d.poll()).collect()
}

fn to_robot(seq: u32, message: Message) -> Vec<u8> {
    Frame {
        robot_id: 3,
        seq,
        robot_time_ms: 0,
        message,
    }
    .to_bytes()
    .unwrap()
}

#[test]
fn a_v2_robot_says_hello_until_acked_and_stops_when_the_server_goes_silent() {
    let mut fw = v2_robot();
    fw.advance_to(ms(1200));
    let hellos = v2_frames(&drain(&mut fw));
    assert_eq!(hellos.len(), 3, "at 0, 500 and 1000 ms");
    assert!(
        hellos
            .iter()
            .all(|f| matches!(f.message, Message::Hello(_)))
    );
    // A command before the HelloAck is not taken.
    fw.receive(&to_robot(0, Message::Command(wheels(80))), ms(1210));
    fw.advance_to(ms(1240));
    assert!(v2_frames(&drain(&mut fw)).is_empty());
    let ack = HelloAck {
        version: 2,
        robot_id: 3,
        heartbeat_ms: 500,
        timeout_ms: 2000,
    };
    fw.receive(&to_robot(1, Message::HelloAck(ack)), ms(1250));
    fw.receive(&to_robot(2, Message::Command(wheels(80))), ms(1260));
    fw.advance_to(ms(2000));
    let frames = v2_frames(&drain(&mut fw));
    assert!(frames.iter().any(|f| matches!(
        &f.message,
        Message::CommandAck(a) if a.acked_seq == 2 && a.status == v2::AckStatus::Ok
    )));
    assert!(
        frames
            .iter()
            .any(|f| matches!(f.message, Message::Sensor(_)))
    );
    assert!(fw.robot().motor_outputs()[0] > 0);
    // The same command again (its ack was lost): not executed twice.
    fw.receive(&to_robot(2, Message::Command(wheels(80))), ms(2001));
    fw.advance_to(ms(2040));
    assert!(v2_frames(&drain(&mut fw)).iter().any(|f| matches!(
        &f.message,
        Message::CommandAck(a) if a.status == v2::AckStatus::Duplicate
    )));
    assert_eq!(fw.counts().duplicate_commands, 1);
    // The server goes silent: after its 2 s timeout the robot stops and
    // says hello again.
    fw.advance_to(ms(4200));
    assert_eq!(fw.counts().server_timeouts, 1);
    assert_eq!(fw.robot().set_points(), [0, 0]);
    let after = v2_frames(&drain(&mut fw));
    assert!(matches!(after.last().unwrap().message, Message::Hello(_)));
}
