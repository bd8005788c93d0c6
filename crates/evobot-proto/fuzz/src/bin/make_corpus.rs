//! `make_corpus`: writes the checked-in seed corpus of the fuzz targets,
//! `corpus/v2_decoder/` and `corpus/legacy_decoder/`, from the crate's own
//! encoders; with `--check`, verifies that the checked-in files are exactly
//! what it would write, so the corpus cannot go stale silently.
//!
//! ```text
//! cd crates/evobot-proto/fuzz
//! cargo run --release --bin make_corpus            # (re)write corpus/
//! cargo run --release --bin make_corpus -- --check # exit 1 if corpus/ differs
//! cargo run --release --bin make_corpus -- --dir /tmp/c
//! ```
//!
//! Every file is a fuzz input in the targets' format: one byte that seeds
//! the chunk sizes ([`evobot_proto_fuzz::chunks`]), then the stream. The
//! files are valid: every frame in them decodes, with no reject, when fed as
//! the target feeds them (checked here before anything is written). There
//! is one file per message type and variant, both directions (every v2
//! message, command, reply, ack status and bye reason; every legacy command
//! and uplink kind), a few multi-frame streams, and the same streams with
//! seed bytes chosen so that chunk boundaries fall inside frames (in the
//! sync, the header, its CRC, the payload, the trailer).
//!
//! Generation is deterministic: no clock, no randomness, sorted output.
//! Adding a variant to `Message`, `Command`, `Reply`, `AckStatus` or
//! `ByeReason` breaks the build here (exhaustive matches) until it has a
//! seed.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use evobot_proto::legacy::{self, CommandDecoder, UplinkDecoder, UplinkLimits};
use evobot_proto::message::{Command, Reply, SensorPacket, Uplink};
use evobot_proto::v2::{
    self, AckStatus, ByeReason, CommandAck, Frame, Hello, HelloAck, Message, VersionSet,
};
use evobot_proto_fuzz::chunks;
// Linked for its sanitizer-coverage hooks only: CI builds every binary of
// this crate with the sancov passes, whose instrumentation calls them (the
// program's `main` is still this file's).
use libfuzzer_sys as _;

/// The fuzz targets, by directory name.
const TARGETS: [&str; 2] = ["v2_decoder", "legacy_decoder"];

/// What a seed's stream must decode to.
#[derive(Debug, Clone)]
enum Expect {
    /// v2: exactly these frames.
    Frames(Vec<Frame>),
    /// Legacy robot -> server: this many messages, which re-encode to the
    /// stream byte for byte.
    Uplinks(usize),
    /// Legacy server -> robot: exactly these commands (the first one
    /// entering machine mode), which re-encode to the stream.
    Commands(Vec<Command>),
}

/// One corpus file.
#[derive(Debug, Clone)]
struct Seed {
    target: &'static str,
    name: String,
    /// Seed byte, then stream.
    data: Vec<u8>,
    expect: Expect,
}

/// The first chunk size a seed byte gives.
fn first_chunk(seed: u8) -> usize {
    chunks(&[seed]).0[0]
}

/// Where the chunk boundaries of seed byte `seed` fall in a stream of `len`
/// bytes (offsets at which one `feed` ends and the next begins).
fn boundaries(seed: u8, len: usize) -> Vec<usize> {
    let (sizes, _) = chunks(&[seed]);
    let mut out = Vec::new();
    let mut at = 0;
    for n in sizes.iter().cycle() {
        at += n;
        if at >= len {
            break;
        }
        out.push(at);
    }
    out
}

/// For each part of a frame that `part` names (given the offset of a
/// boundary inside a frame and the frame's length), the smallest seed byte
/// that puts a chunk boundary there in some frame of the stream. The seed
/// byte gives only 128 chunkings (the targets use `seed | 1`), so not every
/// offset can be hit; every named part that can is.
fn split_seeds(
    frames: &[(usize, usize)],
    part: impl Fn(usize, usize) -> Option<&'static str>,
) -> BTreeMap<&'static str, u8> {
    let len = frames.last().map_or(0, |(a, n)| a + n);
    let mut out = BTreeMap::new();
    for seed in 0..=255u8 {
        for b in boundaries(seed, len) {
            let Some(&(start, n)) = frames.iter().find(|(a, n)| (*a..a + n).contains(&b)) else {
                continue;
            };
            if let Some(name) = part(b - start, n) {
                out.entry(name).or_insert(seed);
            }
        }
    }
    out
}

/// The part of a v2 frame of `len` bytes that a boundary `k` bytes into it
/// splits.
fn v2_part(k: usize, len: usize) -> Option<&'static str> {
    Some(match k {
        0 => return None,
        1 => "sync",
        2..=14 => "header",
        15 | 16 => "header_crc",
        17 => "header_end",
        k if k + v2::TRAILER_LEN < len => "payload",
        k if k + v2::TRAILER_LEN == len => "payload_end",
        _ => "trailer",
    })
}

/// The part of a legacy uplink frame of `len` bytes (payload, `\n\r`, four
/// CRC nibbles, `\r\n`) that a boundary `k` bytes into it splits.
fn legacy_part(k: usize, len: usize) -> Option<&'static str> {
    let payload = len - legacy::TRAILER_LEN;
    Some(match k {
        0 => return None,
        k if k + 2 < payload => "payload",
        k if k + 2 == payload => "before_lf",
        k if k + 1 == payload => "lf_cr",
        k if k == payload => "after_cr",
        k if k < payload + 4 => "crc_nibbles",
        k if k == payload + 4 => "after_nibbles",
        _ => "cr_lf",
    })
}

/// The seed byte for single frames: the largest first chunk, so that a
/// short frame arrives in one piece.
fn whole_seed() -> u8 {
    (0..=255u8)
        .max_by_key(|&s| (first_chunk(s), std::cmp::Reverse(s)))
        .expect("256 seeds")
}

/// The seed byte whose chunks are smallest on average: nearly every frame is
/// cut several times.
fn small_chunks_seed() -> u8 {
    (0..=255u8)
        .min_by_key(|&s| (chunks(&[s]).0.iter().sum::<usize>(), s))
        .expect("256 seeds")
}

fn with_seed(seed: u8, stream: &[u8]) -> Vec<u8> {
    let mut data = Vec::with_capacity(1 + stream.len());
    data.push(seed);
    data.extend_from_slice(stream);
    data
}

/// `name` for a file: lower case, `-` between words.
fn slug(s: &str) -> String {
    let mut out = String::new();
    for (i, c) in s.chars().enumerate() {
        if c.is_ascii_uppercase() {
            if i > 0 {
                out.push('_');
            }
            out.push(c.to_ascii_lowercase());
        } else {
            out.push(c);
        }
    }
    out
}

fn command_name(c: &Command) -> &'static str {
    match c {
        Command::EnterMachineMode => "EnterMachineMode",
        Command::LeaveMachineMode => "LeaveMachineMode",
        Command::Connect => "Connect",
        Command::RequestSensors => "RequestSensors",
        Command::SetWheelSpeeds { .. } => "SetWheelSpeeds",
        Command::Stop => "Stop",
        Command::MotorScale { .. } => "MotorScale",
        Command::EncoderCalibration { .. } => "EncoderCalibration",
        Command::FlowCalibration { .. } => "FlowCalibration",
        Command::CalibrateImu => "CalibrateImu",
        Command::CalibrateFlow => "CalibrateFlow",
        Command::CalibrateLine => "CalibrateLine",
        Command::ReadImu => "ReadImu",
        Command::ReadYaw => "ReadYaw",
        Command::ReadFlow => "ReadFlow",
        Command::ReadIr => "ReadIr",
        Command::ReadCurrent => "ReadCurrent",
    }
}

fn reply_name(r: &Reply) -> &'static str {
    match r {
        Reply::MachineMode => "MachineMode",
        Reply::EndConnection => "EndConnection",
        Reply::Connection => "Connection",
        Reply::Motor { .. } => "Motor",
        Reply::MotorScale { .. } => "MotorScale",
        Reply::EncoderCalibration { .. } => "EncoderCalibration",
        Reply::FlowCalibration { .. } => "FlowCalibration",
        Reply::Imu { .. } => "Imu",
        Reply::Yaw(_) => "Yaw",
        Reply::Flow(_) => "Flow",
        Reply::Ir(_) => "Ir",
        Reply::Current(_) => "Current",
        Reply::Text(_) => "Text",
    }
}

fn message_name(m: &Message) -> &'static str {
    match m {
        Message::Hello(_) => "Hello",
        Message::HelloAck(_) => "HelloAck",
        Message::Heartbeat => "Heartbeat",
        Message::Sensor(_) => "Sensor",
        Message::Reply(_) => "Reply",
        Message::Command(_) => "Command",
        Message::CommandAck(_) => "CommandAck",
        Message::Bye(_) => "Bye",
    }
}

fn ack_status_name(s: AckStatus) -> &'static str {
    match s {
        AckStatus::Ok => "Ok",
        AckStatus::Duplicate => "Duplicate",
        AckStatus::InvalidArgument => "InvalidArgument",
        AckStatus::Unsupported => "Unsupported",
        AckStatus::Busy => "Busy",
    }
}

fn bye_name(b: ByeReason) -> &'static str {
    match b {
        ByeReason::Shutdown => "Shutdown",
        ByeReason::NoCommonVersion => "NoCommonVersion",
        ByeReason::Timeout => "Timeout",
        ByeReason::Other => "Other",
    }
}

/// Every command, with arguments the firmware accepts (so the legacy
/// encoder takes them and the virtual robot would execute them).
fn commands() -> Vec<Command> {
    vec![
        Command::EnterMachineMode,
        Command::LeaveMachineMode,
        Command::Connect,
        Command::RequestSensors,
        Command::SetWheelSpeeds {
            left_mm_s: 120,
            right_mm_s: -120,
            stop_after_ms: 500,
        },
        Command::Stop,
        Command::MotorScale {
            left_pct: 100,
            right_pct: 1,
        },
        Command::EncoderCalibration {
            increment_milli: 94,
            wheelbase_milli: 98_000,
        },
        Command::FlowCalibration {
            left_px_per_mm_milli: 1_250,
            right_px_per_mm_milli: 1_310,
            distance_um: 52_000,
        },
        Command::CalibrateImu,
        Command::CalibrateFlow,
        Command::CalibrateLine,
        Command::ReadImu,
        Command::ReadYaw,
        Command::ReadFlow,
        Command::ReadIr,
        Command::ReadCurrent,
    ]
}

/// Commands with extreme arguments: the longest the firmware reads (8
/// bytes), negative ones, a run-on wheel command.
fn extreme_commands() -> Vec<(&'static str, Command)> {
    vec![
        (
            "wheels-max-args",
            Command::SetWheelSpeeds {
                left_mm_s: 99_999_999,
                right_mm_s: -9_999_999,
                stop_after_ms: 99_999_999,
            },
        ),
        (
            "wheels-run-on",
            Command::SetWheelSpeeds {
                left_mm_s: 0,
                right_mm_s: 0,
                stop_after_ms: 0,
            },
        ),
        (
            "calibration-max-args",
            Command::FlowCalibration {
                left_px_per_mm_milli: 99_999_999,
                right_px_per_mm_milli: 1,
                distance_um: 99_999_999,
            },
        ),
    ]
}

/// Every reply, with values the legacy text represents exactly (three
/// decimals), so that decoding and re-encoding give the same bytes.
fn replies() -> Vec<Reply> {
    vec![
        Reply::MachineMode,
        Reply::EndConnection,
        Reply::Connection,
        // Its CRC nibbles include `\n` and `\r` (0x0A, 0x0D).
        Reply::Motor {
            left_mm_s: 100,
            right_mm_s: -100,
            stop_after_ms: 500,
        },
        Reply::MotorScale {
            left_pct: 50,
            right_pct: 100,
        },
        Reply::EncoderCalibration {
            increment_milli: 94,
            wheelbase_milli: 98_000,
        },
        Reply::FlowCalibration {
            left_px_per_mm_milli: 1_250,
            right_px_per_mm_milli: 1_310,
            distance_um: 52_000,
        },
        Reply::Imu {
            acc: [0.125, -9.81, 0.0],
            ypr: [1.5, -0.25, 3.125],
        },
        Reply::Yaw(-179.5),
        Reply::Flow([0.5, -0.25, 0.0, 12.0]),
        Reply::Ir([-1, 270, 708, -1, -1]),
        Reply::Current(123.457),
        Reply::Text("BT shell initialized\r".into()),
    ]
}

fn sensor_packet(k: u64) -> SensorPacket {
    let k32 = k as i32;
    SensorPacket {
        time_ms: 96 + 70 * k,
        current_ma: 212.5 + k as f64,
        voltage_v: 3.912,
        ir_mm: [-1, 270 + k32, 708],
        imu_disp: [0.5, -0.25],
        yaw_deg: -12.5,
        flow_mm: [1.5, 0.0],
        flow_yaw_deg: -0.5,
        encoder: [1_060 * k32, -1_055 * k32],
        motor: [35, -35],
    }
}

/// A packet with the extremes of every field the legacy text can carry.
fn extreme_packet() -> SensorPacket {
    SensorPacket {
        time_ms: u64::from(u32::MAX) + 1,
        current_ma: -1_234.567,
        voltage_v: 0.0,
        ir_mm: [-1, -1, -1],
        imu_disp: [-1_000.5, 1_000.5],
        yaw_deg: 180.0,
        flow_mm: [-99.9, 99.9],
        flow_yaw_deg: -180.0,
        encoder: [i32::MIN, i32::MAX],
        motor: [-100, 100],
    }
}

fn hello(name: &str) -> Hello {
    Hello {
        versions: VersionSet::V2,
        name: name.into(),
        firmware: "evobot-proto virtual 0.1.0".into(),
        packet_period_ms: 70,
        max_payload: v2::MAX_PAYLOAD_LEN as u16,
    }
}

fn hello_ack(robot_id: u16) -> HelloAck {
    HelloAck {
        version: v2::PROTOCOL_VERSION,
        robot_id,
        heartbeat_ms: v2::DEFAULT_HEARTBEAT_MS,
        timeout_ms: v2::DEFAULT_TIMEOUT_MS,
    }
}

/// Every v2 message, each with the direction(s) it travels in: `up` (robot
/// to server) or `down`, and a name.
fn v2_messages() -> Vec<(String, Message)> {
    let mut out: Vec<(String, Message)> = vec![
        ("hello".into(), Message::Hello(hello("evobot-3"))),
        (
            "hello-longest-names".into(),
            Message::Hello(Hello {
                versions: VersionSet(u32::MAX),
                name: "n".repeat(v2::MAX_NAME_LEN),
                firmware: "\u{e9}".repeat(v2::MAX_NAME_LEN / 2),
                packet_period_ms: u32::MAX,
                max_payload: u16::MAX,
            }),
        ),
        (
            "hello-empty".into(),
            Message::Hello(Hello {
                versions: VersionSet::EMPTY,
                ..Hello::default()
            }),
        ),
        ("hello_ack".into(), Message::HelloAck(hello_ack(3))),
        ("heartbeat".into(), Message::Heartbeat),
        ("sensor".into(), Message::Sensor(sensor_packet(1))),
        (
            "sensor-extremes".into(),
            Message::Sensor(SensorPacket {
                time_ms: u64::MAX,
                current_ma: f64::MAX,
                voltage_v: -0.0,
                ir_mm: [i32::MIN, 0, i32::MAX],
                imu_disp: [f64::MIN_POSITIVE, f64::MIN],
                yaw_deg: f64::INFINITY,
                flow_mm: [f64::NEG_INFINITY, 1e-300],
                flow_yaw_deg: -180.0,
                encoder: [i32::MIN, i32::MAX],
                motor: [-100, 100],
            }),
        ),
    ];
    for r in replies() {
        out.push((format!("reply-{}", slug(reply_name(&r))), Message::Reply(r)));
    }
    out.push((
        "reply-text-long".into(),
        // Near the payload bound: 1000 bytes of text.
        Message::Reply(Reply::Text("evobot ".repeat(142) + "ok!!!!")),
    ));
    for c in commands() {
        out.push((
            format!("command-{}", slug(command_name(&c))),
            Message::Command(c),
        ));
    }
    for (name, c) in extreme_commands() {
        out.push((format!("command-{name}"), Message::Command(c)));
    }
    for status in [
        AckStatus::Ok,
        AckStatus::Duplicate,
        AckStatus::InvalidArgument,
        AckStatus::Unsupported,
        AckStatus::Busy,
    ] {
        out.push((
            format!("command_ack-{}", slug(ack_status_name(status))),
            Message::CommandAck(CommandAck {
                acked_seq: 41,
                status,
                reply: None,
            }),
        ));
    }
    for r in replies() {
        out.push((
            format!("command_ack-ok-reply-{}", slug(reply_name(&r))),
            Message::CommandAck(CommandAck {
                acked_seq: u32::MAX,
                status: AckStatus::Ok,
                reply: Some(r),
            }),
        ));
    }
    for b in [
        ByeReason::Shutdown,
        ByeReason::NoCommonVersion,
        ByeReason::Timeout,
        ByeReason::Other,
    ] {
        out.push((format!("bye-{}", slug(bye_name(b))), Message::Bye(b)));
    }
    out
}

/// Encode frames into one stream.
fn v2_stream(frames: &[Frame]) -> Vec<u8> {
    let mut out = Vec::new();
    for f in frames {
        v2::encode(f, &mut out).expect("seed frames encode");
    }
    out
}

fn v2_seeds() -> Vec<Seed> {
    let mut seeds = Vec::new();
    let whole = whole_seed();
    let mut single = |name: String, frame: Frame| {
        let stream = v2_stream(std::slice::from_ref(&frame));
        seeds.push(Seed {
            target: "v2_decoder",
            name,
            data: with_seed(whole, &stream),
            expect: Expect::Frames(vec![frame]),
        });
    };
    for (name, message) in v2_messages() {
        let t = message.message_type();
        let kind = message_name(&message);
        debug_assert_eq!(kind, format!("{t:?}"));
        if t.sent_by_robot() {
            single(
                format!("up-{name}"),
                Frame {
                    robot_id: 3,
                    seq: 7,
                    robot_time_ms: 12_345,
                    message: message.clone(),
                },
            );
        }
        if t.sent_by_server() {
            single(
                format!("down-{name}"),
                Frame {
                    robot_id: 3,
                    seq: 41,
                    robot_time_ms: 12_345,
                    message,
                },
            );
        }
    }

    // Multi-frame streams.
    let up = |seq: u32, time: u32, message: Message| Frame {
        robot_id: 7,
        seq,
        robot_time_ms: time,
        message,
    };
    let down = |seq: u32, time: u32, message: Message| Frame {
        robot_id: 7,
        seq,
        robot_time_ms: time,
        message,
    };
    let wheels = Command::SetWheelSpeeds {
        left_mm_s: 90,
        right_mm_s: -90,
        stop_after_ms: 500,
    };
    let mut streams: Vec<(&str, Vec<Frame>)> = vec![
        (
            "stream-up-session",
            vec![
                up(0, 0, Message::Hello(hello("evobot-7"))),
                up(1, 70, Message::Sensor(sensor_packet(1))),
                up(2, 140, Message::Sensor(sensor_packet(2))),
                up(
                    3,
                    150,
                    Message::CommandAck(CommandAck {
                        acked_seq: 1,
                        status: AckStatus::Ok,
                        reply: Some(Reply::Motor {
                            left_mm_s: 90,
                            right_mm_s: -90,
                            stop_after_ms: 500,
                        }),
                    }),
                ),
                up(4, 210, Message::Sensor(sensor_packet(3))),
                up(5, 280, Message::Reply(Reply::Text("log: ok".into()))),
                up(6, 700, Message::Heartbeat),
                up(7, 720, Message::Bye(ByeReason::Shutdown)),
            ],
        ),
        (
            "stream-down-session",
            vec![
                down(0, 0, Message::HelloAck(hello_ack(7))),
                down(1, 70, Message::Command(wheels)),
                // A retransmission: the same frame again.
                down(1, 70, Message::Command(wheels)),
                down(2, 140, Message::Command(Command::ReadIr)),
                down(3, 640, Message::Heartbeat),
                down(4, 700, Message::Command(Command::Stop)),
                down(5, 720, Message::Bye(ByeReason::Shutdown)),
            ],
        ),
        (
            "stream-wrapping-counters",
            vec![
                up(
                    u32::MAX - 1,
                    u32::MAX - 69,
                    Message::Sensor(sensor_packet(4)),
                ),
                up(u32::MAX, u32::MAX, Message::Heartbeat),
                up(0, 70, Message::Sensor(sensor_packet(5))),
                up(1, 140, Message::Sensor(sensor_packet(6))),
            ],
        ),
        (
            "stream-two-robots",
            (0..6u32)
                .map(|i| Frame {
                    robot_id: 1 + (i % 2) as u16,
                    seq: i / 2,
                    robot_time_ms: 70 * i,
                    message: Message::Sensor(sensor_packet(u64::from(i))),
                })
                .collect(),
        ),
        (
            "stream-long-then-short",
            vec![
                up(
                    10,
                    1_000,
                    Message::Reply(Reply::Text("evobot ".repeat(142) + "ok!!!!")),
                ),
                up(11, 1_001, Message::Heartbeat),
                up(12, 1_070, Message::Sensor(sensor_packet(7))),
            ],
        ),
    ];
    for (name, frames) in streams.drain(..) {
        let stream = v2_stream(&frames);
        let mut extents = Vec::new();
        let mut at = 0;
        for f in &frames {
            let n = v2_stream(std::slice::from_ref(f)).len();
            extents.push((at, n));
            at += n;
        }
        let mut variants: Vec<(String, u8)> = vec![("whole".into(), whole)];
        // Chunk boundaries inside the sync, the header, its CRC, the
        // payload, the trailer (each where some seed byte puts one).
        for (what, s) in split_seeds(&extents, v2_part) {
            variants.push((format!("split-{what}"), s));
        }
        variants.push(("small-chunks".into(), small_chunks_seed()));
        for (what, s) in variants {
            seeds.push(Seed {
                target: "v2_decoder",
                name: format!("{name}-{what}"),
                data: with_seed(s, &stream),
                expect: Expect::Frames(frames.clone()),
            });
        }
    }
    seeds
}

/// A legacy stream seed: name, bytes, what it decodes to, and the extents
/// (start, length) of its uplink frames (none for a command stream).
type LegacyStream = (&'static str, Vec<u8>, Expect, Vec<(usize, usize)>);

fn legacy_seeds() -> Vec<Seed> {
    let mut seeds = Vec::new();
    let whole = whole_seed();
    let uplink_stream = |msgs: &[Uplink]| {
        let mut out = Vec::new();
        for m in msgs {
            legacy::encode_uplink(m, &mut out).expect("seed uplinks encode");
        }
        out
    };
    let command_stream = |cmds: &[Command]| {
        let mut out = Vec::new();
        for c in cmds {
            legacy::encode_command(c, &mut out).expect("seed commands encode");
        }
        out
    };

    // Robot -> server, one message each.
    let mut ups: Vec<(String, Uplink)> = vec![
        ("sensor".into(), Uplink::Sensor(sensor_packet(1))),
        ("sensor-extremes".into(), Uplink::Sensor(extreme_packet())),
    ];
    for r in replies() {
        ups.push((format!("reply-{}", slug(reply_name(&r))), Uplink::Reply(r)));
    }
    ups.push((
        "reply-text-long".into(),
        // The firmware's longest payload: 511 bytes with its `\n\r`.
        Uplink::Reply(Reply::Text("x".repeat(legacy::MAX_FIRMWARE_PAYLOAD - 2))),
    ));
    for (name, m) in ups {
        seeds.push(Seed {
            target: "legacy_decoder",
            name: format!("up-{name}"),
            data: with_seed(whole, &uplink_stream(std::slice::from_ref(&m))),
            expect: Expect::Uplinks(1),
        });
    }

    // Server -> robot, one command each, after entering machine mode (the
    // decoder starts in the boot shell, like the firmware).
    let mut downs: Vec<(String, Vec<Command>)> = Vec::new();
    for c in commands() {
        let cmds = match c {
            Command::EnterMachineMode => vec![c],
            _ => vec![Command::EnterMachineMode, c],
        };
        downs.push((format!("command-{}", slug(command_name(&c))), cmds));
    }
    for (name, c) in extreme_commands() {
        downs.push((
            format!("command-{name}"),
            vec![Command::EnterMachineMode, c],
        ));
    }
    for (name, cmds) in downs {
        seeds.push(Seed {
            target: "legacy_decoder",
            name: format!("down-{name}"),
            data: with_seed(whole, &command_stream(&cmds)),
            expect: Expect::Commands(cmds),
        });
    }

    // Streams.
    let mut session_up = vec![Uplink::Reply(Reply::MachineMode)];
    for k in 1..=3 {
        session_up.push(Uplink::Sensor(sensor_packet(k)));
    }
    session_up.extend(replies().into_iter().map(Uplink::Reply));
    session_up.push(Uplink::Sensor(sensor_packet(4)));
    // Every command in machine mode, then out of it and back in, and a
    // last reading.
    let mut session_down: Vec<Command> = commands()
        .into_iter()
        .filter(|c| *c != Command::LeaveMachineMode)
        .collect();
    session_down.extend([
        Command::LeaveMachineMode,
        Command::EnterMachineMode,
        Command::ReadIr,
    ]);
    let sensors: Vec<Uplink> = (10..16).map(|k| Uplink::Sensor(sensor_packet(k))).collect();
    let extents = |msgs: &[Uplink]| {
        let mut out = Vec::new();
        let mut at = 0;
        for m in msgs {
            let n = uplink_stream(std::slice::from_ref(m)).len();
            out.push((at, n));
            at += n;
        }
        out
    };
    let streams: Vec<LegacyStream> = vec![
        (
            "stream-up-session",
            uplink_stream(&session_up),
            Expect::Uplinks(session_up.len()),
            extents(&session_up),
        ),
        (
            "stream-up-sensors",
            uplink_stream(&sensors),
            Expect::Uplinks(sensors.len()),
            extents(&sensors),
        ),
        (
            "stream-down-session",
            command_stream(&session_down),
            Expect::Commands(session_down),
            Vec::new(),
        ),
    ];
    for (name, stream, expect, extents) in streams {
        let mut variants: Vec<(String, u8)> = vec![("whole".into(), whole)];
        // Uplinks: chunk boundaries inside the payload, its `\n\r`, the
        // CRC nibbles and the closing `\r\n`. (Commands are cut everywhere
        // by the small chunks.)
        for (what, s) in split_seeds(&extents, legacy_part) {
            variants.push((format!("split-{what}"), s));
        }
        variants.push(("small-chunks".into(), small_chunks_seed()));
        for (what, s) in variants {
            seeds.push(Seed {
                target: "legacy_decoder",
                name: format!("{name}-{what}"),
                data: with_seed(s, &stream),
                expect: expect.clone(),
            });
        }
    }
    seeds
}

/// Every seed, by target and file name.
fn corpus() -> Result<BTreeMap<&'static str, BTreeMap<String, Seed>>, String> {
    let mut out: BTreeMap<&'static str, BTreeMap<String, Seed>> =
        TARGETS.iter().map(|t| (*t, BTreeMap::new())).collect();
    for seed in v2_seeds().into_iter().chain(legacy_seeds()) {
        let dir = out.get_mut(seed.target).expect("known target");
        let name = seed.name.clone();
        if dir.insert(name.clone(), seed).is_some() {
            return Err(format!("two seeds named {name}"));
        }
    }
    Ok(out)
}

/// Feed `stream` in the given chunk sizes (cycled), as the targets do.
fn feed_chunked(stream: &[u8], sizes: &[usize], mut feed: impl FnMut(&[u8])) {
    let mut rest = stream;
    for &n in sizes.iter().cycle() {
        if rest.is_empty() {
            break;
        }
        let n = n.min(rest.len());
        feed(&rest[..n]);
        rest = &rest[n..];
    }
}

/// Decode a seed the way its target does and compare with what it should
/// give: every frame, no reject, nothing left over.
fn check_valid(seed: &Seed) -> Result<(), String> {
    let (sizes, stream) = chunks(&seed.data);
    let fail = |what: String| Err(format!("{}/{}: {what}", seed.target, seed.name));
    match &seed.expect {
        Expect::Frames(want) => {
            let mut d = v2::Decoder::new(v2::Limits::default());
            let mut got = Vec::new();
            feed_chunked(stream, &sizes, |c| {
                d.feed(c);
                got.extend(std::iter::from_fn(|| d.poll()));
            });
            if d.rejects().total() != 0 {
                return fail(format!("rejects {:?}", d.rejects()));
            }
            if d.buffered() != 0 {
                return fail(format!("{} bytes left in the decoder", d.buffered()));
            }
            if &got != want {
                return fail(format!(
                    "decoded {} frames, not the {} encoded",
                    got.len(),
                    want.len()
                ));
            }
        }
        Expect::Uplinks(n) => {
            let mut d = UplinkDecoder::new(UplinkLimits::default());
            let mut got = Vec::new();
            feed_chunked(stream, &sizes, |c| {
                d.feed(c);
                got.extend(std::iter::from_fn(|| d.poll()));
            });
            if d.rejects().total() != 0 {
                return fail(format!("rejects {:?}", d.rejects()));
            }
            if got.len() != *n {
                return fail(format!("decoded {} messages, not {n}", got.len()));
            }
            let mut again = Vec::new();
            for m in &got {
                legacy::encode_uplink(m, &mut again).map_err(|e| e.to_string())?;
            }
            if again != stream {
                return fail("the decoded messages re-encode differently".into());
            }
        }
        Expect::Commands(want) => {
            let mut d = CommandDecoder::new();
            let mut got = Vec::new();
            feed_chunked(stream, &sizes, |c| {
                d.feed(c);
                got.extend(std::iter::from_fn(|| d.poll()));
            });
            if d.rejects().total() != 0 {
                return fail(format!("rejects {:?}", d.rejects()));
            }
            if d.awaiting_argument() {
                return fail("a command is left unfinished".into());
            }
            if &got != want {
                return fail(format!("decoded {got:?}, not {want:?}"));
            }
        }
    }
    Ok(())
}

/// Whether `name` is one libFuzzer gave a unit it added to a corpus
/// directory (the SHA-1 of its bytes): `cargo fuzz run` writes those into
/// `corpus/<target>/`; they are not seeds, and neither checked nor removed.
fn is_fuzzer_unit(name: &str) -> bool {
    name.len() == 40 && name.bytes().all(|b| b.is_ascii_hexdigit())
}

/// Differences between the corpus and `root`: missing, extra and changed
/// files (units a fuzzer added are not extra).
fn diff(
    corpus: &BTreeMap<&'static str, BTreeMap<String, Seed>>,
    root: &Path,
) -> Result<Vec<String>, String> {
    let mut out = Vec::new();
    for (target, seeds) in corpus {
        let dir = root.join(target);
        let mut on_disk = BTreeMap::new();
        if dir.exists() {
            for entry in std::fs::read_dir(&dir).map_err(|e| format!("{}: {e}", dir.display()))? {
                let entry = entry.map_err(|e| e.to_string())?;
                let name = entry.file_name().to_string_lossy().into_owned();
                let bytes = std::fs::read(entry.path()).map_err(|e| format!("{name}: {e}"))?;
                on_disk.insert(name, bytes);
            }
        }
        for (name, seed) in seeds {
            match on_disk.remove(name) {
                None => out.push(format!("missing {target}/{name}")),
                Some(bytes) if bytes != seed.data => out.push(format!("differs {target}/{name}")),
                Some(_) => {}
            }
        }
        out.extend(
            on_disk
                .into_keys()
                .filter(|n| !is_fuzzer_unit(n))
                .map(|n| format!("extra {target}/{n}")),
        );
    }
    Ok(out)
}

fn write(
    corpus: &BTreeMap<&'static str, BTreeMap<String, Seed>>,
    root: &Path,
) -> Result<(), String> {
    for (target, seeds) in corpus {
        let dir = root.join(target);
        std::fs::create_dir_all(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
        // Files the generator no longer makes go.
        for entry in std::fs::read_dir(&dir).map_err(|e| e.to_string())? {
            let entry = entry.map_err(|e| e.to_string())?;
            let name = entry.file_name().to_string_lossy().into_owned();
            if !seeds.contains_key(&name)
                && !is_fuzzer_unit(&name)
                && entry.file_type().is_ok_and(|t| t.is_file())
            {
                std::fs::remove_file(entry.path()).map_err(|e| format!("{name}: {e}"))?;
            }
        }
        for (name, seed) in seeds {
            let path = dir.join(name);
            std::fs::write(&path, &seed.data).map_err(|e| format!("{}: {e}", path.display()))?;
        }
    }
    Ok(())
}

fn default_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("corpus")
}

fn run() -> Result<bool, String> {
    let mut check = false;
    let mut root = default_dir();
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--check" => check = true,
            "--dir" => root = args.next().ok_or("--dir needs a path")?.into(),
            "-h" | "--help" => {
                println!(
                    "usage: make_corpus [--check] [--dir DIR]   (default DIR: {})",
                    default_dir().display()
                );
                return Ok(true);
            }
            other => return Err(format!("unknown argument {other:?} (try --help)")),
        }
    }
    let corpus = corpus()?;
    for seed in corpus.values().flat_map(|s| s.values()) {
        check_valid(seed)?;
    }
    let counts: Vec<String> = corpus
        .iter()
        .map(|(t, s)| format!("{t}: {} files", s.len()))
        .collect();
    if check {
        let d = diff(&corpus, &root)?;
        for line in &d {
            eprintln!("make_corpus: {line}");
        }
        if !d.is_empty() {
            eprintln!(
                "make_corpus: {} is stale; regenerate it with `cargo run --release --bin make_corpus`",
                root.display()
            );
            return Ok(false);
        }
        eprintln!(
            "make_corpus: {} is up to date ({}), every file valid",
            root.display(),
            counts.join(", ")
        );
    } else {
        write(&corpus, &root)?;
        eprintln!(
            "make_corpus: wrote {} ({})",
            root.display(),
            counts.join(", ")
        );
    }
    Ok(true)
}

fn main() -> ExitCode {
    match run() {
        Ok(true) => ExitCode::SUCCESS,
        Ok(false) => ExitCode::FAILURE,
        Err(e) => {
            eprintln!("make_corpus: {e}");
            ExitCode::FAILURE
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_seed_decodes_without_rejects() {
        for seed in corpus().unwrap().values().flat_map(|s| s.values()) {
            check_valid(seed).unwrap();
        }
    }

    #[test]
    fn the_checked_in_corpus_is_what_the_generator_writes() {
        let d = diff(&corpus().unwrap(), &default_dir()).unwrap();
        assert!(
            d.is_empty(),
            "corpus/ is stale ({d:?}); run `cargo run --release --bin make_corpus`"
        );
    }

    #[test]
    fn generation_is_deterministic() {
        let a = corpus().unwrap();
        let b = corpus().unwrap();
        for (t, seeds) in &a {
            let other = &b[t];
            assert_eq!(seeds.len(), other.len());
            for (name, s) in seeds {
                assert_eq!(s.data, other[name].data, "{t}/{name}");
            }
        }
    }

    #[test]
    fn streams_are_split_in_every_part_of_a_frame() {
        let c = corpus().unwrap();
        for part in ["sync", "header", "header_crc", "payload", "trailer"] {
            let name = format!("stream-up-session-split-{part}");
            assert!(c["v2_decoder"].contains_key(&name), "{name}");
        }
        for part in ["payload", "crc_nibbles"] {
            let name = format!("stream-up-session-split-{part}");
            assert!(c["legacy_decoder"].contains_key(&name), "{name}");
        }
        // A single frame is fed whole; the small chunks are small.
        assert_eq!(
            first_chunk(whole_seed()),
            63,
            "the largest first chunk a seed byte gives"
        );
        assert!(chunks(&[small_chunks_seed()]).0.iter().sum::<usize>() < 16 * 32);
    }

    #[test]
    fn every_message_type_both_ways() {
        let c = corpus().unwrap();
        let names: Vec<&String> = c["v2_decoder"].keys().collect();
        for t in v2::MessageType::ALL {
            let kind = slug(&format!("{t:?}"));
            if t.sent_by_robot() {
                assert!(
                    names.iter().any(|n| n.starts_with(&format!("up-{kind}"))),
                    "up {kind}"
                );
            }
            if t.sent_by_server() {
                assert!(
                    names.iter().any(|n| n.starts_with(&format!("down-{kind}"))),
                    "down {kind}"
                );
            }
        }
    }
}
