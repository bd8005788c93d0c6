//! Integration tests of the legacy (firmware machine-mode) codec: check
//! values, hand-computed frames, the exact firmware text, decoder behaviour
//! on shell text, garbage, damage and overlong lines, commands and the
//! robot-side command parser.

use evobot_proto::legacy::{
    CommandDecoder, EncodeError, LimitsError, Mode, UplinkDecoder, UplinkLimits, crc16,
    encode_command, encode_frame, encode_uplink,
};
use evobot_proto::message::{Command, Reply, SensorPacket, Uplink};
use evobot_proto::reject::RejectCounts;

/// Decode `bytes` in one piece with default limits.
fn decode(bytes: &[u8]) -> (Vec<Uplink>, RejectCounts) {
    let mut dec = UplinkDecoder::default();
    dec.feed(bytes);
    (std::iter::from_fn(|| dec.poll()).collect(), *dec.rejects())
}

fn frame(msg: &Uplink) -> Vec<u8> {
    let mut out = Vec::new();
    encode_uplink(msg, &mut out).expect("encodable");
    out
}

fn reply(r: Reply) -> Uplink {
    Uplink::Reply(r)
}

/// The packet of the worked example in docs/protocol.md.
fn example_packet() -> SensorPacket {
    SensorPacket {
        time_ms: 123_456,
        current_ma: 12.345,
        voltage_v: 3.7,
        ir_mm: [-1, 270, 708],
        imu_disp: [0.1, -0.2],
        yaw_deg: 179.94,
        flow_mm: [1.5, -2.5],
        flow_yaw_deg: 0.25, // an exact binary tie: C prints 0.2 (half to even)
        encoder: [10_600, -10_600],
        motor: [100, -100],
    }
}

const EXAMPLE_TEXT: &[u8] =
    b"&;123456;12.345;3.700;-1;270;708;0.1;-0.2;179.9;1.5;-2.5;0.2;10600;-10600;100;-100;\n\r";

#[test]
fn crc_check_values() {
    assert_eq!(crc16(b"123456789"), 0xFEE8);
    assert_eq!(crc16(b"EBOTDEMO\n\r"), 0x730B);
    assert_eq!(crc16(b"&\n\r"), 0x3ED6);
    assert_eq!(crc16(EXAMPLE_TEXT), 0x98C8);
}

#[test]
fn worked_example_connection_frame() {
    // "EBOTDEMO\n\r" then CRC 0x730B as nibbles 7, 3, 0, B, then CR LF.
    let expected = [
        0x45, 0x42, 0x4F, 0x54, 0x44, 0x45, 0x4D, 0x4F, 0x0A, 0x0D, 0x07, 0x03, 0x00, 0x0B, 0x0D,
        0x0A,
    ];
    assert_eq!(frame(&reply(Reply::Connection)), expected);
    let mut raw = Vec::new();
    encode_frame(b"EBOTDEMO\n\r", &mut raw);
    assert_eq!(raw, expected);
    assert_eq!(
        decode(&expected),
        (vec![reply(Reply::Connection)], RejectCounts::default())
    );
}

#[test]
fn worked_example_nibbles_equal_to_line_ends() {
    // CRC 0x3A5A: nibbles 3, A, 5, A -- two of them are LF bytes.
    let motor = reply(Reply::Motor {
        left_mm_s: 100,
        right_mm_s: -100,
        stop_after_ms: 500,
    });
    let mut expected = b"L=100;R=-100;t=500\n\r".to_vec();
    expected.extend_from_slice(&[0x03, 0x0A, 0x05, 0x0A, 0x0D, 0x0A]);
    assert_eq!(frame(&motor), expected);
    // CRC 0x3ED6: nibbles 3, E, D, 6 -- one of them is a CR byte.
    let machine = [0x26, 0x0A, 0x0D, 0x03, 0x0E, 0x0D, 0x06, 0x0D, 0x0A];
    assert_eq!(frame(&reply(Reply::MachineMode)), machine);
    let mut both = expected.clone();
    both.extend_from_slice(&machine);
    both.extend_from_slice(&expected);
    let (msgs, rej) = decode(&both);
    assert_eq!(msgs, [motor.clone(), reply(Reply::MachineMode), motor]);
    assert_eq!(rej.total(), 0);
}

#[test]
fn sensor_packet_text_is_firmware_exact() {
    let bytes = frame(&Uplink::Sensor(example_packet()));
    assert_eq!(&bytes[..bytes.len() - 6], EXAMPLE_TEXT);
    assert_eq!(
        &bytes[bytes.len() - 6..],
        &[0x09, 0x08, 0x0C, 0x08, b'\r', b'\n']
    );
    let (msgs, rej) = decode(&bytes);
    assert_eq!(rej.total(), 0);
    let expected = SensorPacket {
        yaw_deg: 179.9,
        flow_yaw_deg: 0.2,
        ..example_packet()
    };
    assert_eq!(msgs, [Uplink::Sensor(expected)]);
}

#[test]
fn boot_shell_then_machine_mode() {
    // What a robot prints at boot (tinysh echo and prompts, unframed), then
    // its answer to `&` right after a prompt.
    let mut wire = b"\r$ \n$ BT shell initialized\r\n$ ".to_vec();
    wire.extend_from_slice(&frame(&reply(Reply::MachineMode)));
    wire.extend_from_slice(&frame(&Uplink::Sensor(example_packet())));
    let (msgs, rej) = decode(&wire);
    assert_eq!(msgs.len(), 2);
    assert_eq!(msgs[0], reply(Reply::MachineMode));
    assert!(matches!(msgs[1], Uplink::Sensor(_)));
    assert_eq!(rej.framing, 3); // "\r$ \n", "$ BT shell initialized\r\n", "$ "
    assert_eq!(rej.crc + rej.parse + rej.length, 0);
    assert_eq!(rej.bytes_discarded, 4 + 24 + 2);
}

#[test]
fn garbage_without_line_feed_before_a_sensor_frame() {
    let mut wire = b"\x00\xFF&;12;zz".to_vec();
    wire.extend_from_slice(&frame(&Uplink::Sensor(example_packet())));
    let (msgs, rej) = decode(&wire);
    assert_eq!(msgs.len(), 1);
    assert_eq!(rej.framing, 1);
    assert_eq!(rej.bytes_discarded, 9);
}

#[test]
fn nul_bytes_before_a_frame_are_garbage() {
    // A CRC that starts from 0 ignores leading zero bytes, so "\0\0" + frame
    // has the frame's CRC; the NULs are not part of the (C string) payload.
    // Found by prop_valid_frame_after_arbitrary_garbage_is_decoded.
    let mut wire = vec![0, 0];
    wire.extend_from_slice(&frame(&Uplink::Sensor(example_packet())));
    wire.extend_from_slice(b"x\0");
    wire.extend_from_slice(&frame(&reply(Reply::Connection)));
    let (msgs, rej) = decode(&wire);
    assert!(matches!(msgs[0], Uplink::Sensor(_)));
    // "x\0EBOTDEMO" has a NUL inside: no longer the frame's CRC, no `&`.
    assert_eq!(msgs.len(), 1);
    assert_eq!((rej.framing, rej.crc, rej.total()), (1, 1, 2));
    let mut crc_good_with_nul = Vec::new();
    encode_frame(b"a\0b\n\r", &mut crc_good_with_nul);
    assert_eq!(decode(&crc_good_with_nul).1.parse, 1);
}

#[test]
fn damaged_frames_are_rejected_and_the_next_one_decoded() {
    let good = frame(&Uplink::Sensor(example_packet()));
    // A changed digit: CRC mismatch.
    let mut bad_crc = good.clone();
    bad_crc[5] = b'9';
    // A trailer cut short by lost bytes.
    let cut = &good[..good.len() - 3];
    // A non-nibble in the CRC.
    let mut bad_nibble = good.clone();
    let n = bad_nibble.len();
    bad_nibble[n - 5] |= 0x40;
    for damaged in [&bad_crc[..], cut, &bad_nibble[..]] {
        let mut wire = damaged.to_vec();
        wire.extend_from_slice(&good);
        let (msgs, rej) = decode(&wire);
        assert_eq!(msgs.len(), 1, "{rej:?}");
        assert!(rej.total() >= 1);
    }
    let (_, rej) = decode(&[bad_crc.clone(), good.clone()].concat());
    assert_eq!((rej.crc, rej.total()), (1, 1));
    assert_eq!(rej.bytes_discarded, good.len() as u64);
}

#[test]
fn crc_good_but_malformed_is_a_parse_reject() {
    let mut wire = Vec::new();
    encode_frame(b"&;1;2;3;\n\r", &mut wire);
    encode_frame(b"L=1;R=x;t=3\n\r", &mut wire);
    encode_frame(b"\n\r", &mut wire);
    encode_frame(b"hello world\n\r", &mut wire);
    let (msgs, rej) = decode(&wire);
    assert_eq!(msgs, [reply(Reply::Text("hello world".into()))]);
    assert_eq!((rej.parse, rej.total()), (3, 3));
}

#[test]
fn firmware_nan_is_decoded() {
    let mut wire = Vec::new();
    encode_frame(b"y;nan;\n\r", &mut wire);
    encode_frame(b"I-inf;\n\r", &mut wire);
    let (msgs, _) = decode(&wire);
    assert!(matches!(msgs[0], Uplink::Reply(Reply::Yaw(v)) if v.is_nan()));
    assert_eq!(msgs[1], reply(Reply::Current(f64::NEG_INFINITY)));
}

#[test]
fn overlong_line_is_a_length_reject_and_bounded() {
    let limits = UplinkLimits::new(64).unwrap();
    let mut dec = UplinkDecoder::new(limits);
    let noise = vec![b'z'; 1000];
    dec.feed(&noise);
    assert!(dec.buffered() <= limits.max_buffered());
    dec.feed(&frame(&reply(Reply::Connection)));
    // The kept tail of the long line runs into the frame, which has no `&`
    // to restart at: the frame is lost, never misread.
    assert_eq!(dec.poll(), None);
    let r = *dec.rejects();
    assert_eq!(r.length, 1);
    assert_eq!(r.parse, 0);
    assert_eq!(r.bytes_discarded, 1000 + 16);
    // ...unless it starts with `&`, as sensor packets do.
    dec.feed(&noise);
    let long_packet = frame(&Uplink::Sensor(SensorPacket::default()));
    dec.feed(&long_packet);
    assert!(matches!(dec.poll(), Some(Uplink::Sensor(_))));
    assert_eq!(dec.rejects().length, 2);
}

#[test]
fn payload_bound_is_inclusive() {
    let text = "x".repeat(62);
    let msg = reply(Reply::Text(text));
    let mut dec = UplinkDecoder::new(UplinkLimits::new(64).unwrap());
    dec.feed(&frame(&msg)); // 62 + "\n\r" = 64 bytes
    assert_eq!(dec.poll(), Some(msg));
    dec.feed(&frame(&reply(Reply::Text("y".repeat(63)))));
    assert_eq!(dec.poll(), None);
    assert_eq!(dec.rejects().length, 1);
}

#[test]
fn limits_are_checked() {
    assert!(matches!(
        UplinkLimits::new(2),
        Err(LimitsError::MaxPayload { value: 2, .. })
    ));
    assert!(UplinkLimits::new(3).is_ok());
    assert!(UplinkLimits::new(1 << 21).is_err());
}

#[test]
fn non_finite_floats_are_typed_errors() {
    let cases = [
        (
            Uplink::Sensor(SensorPacket {
                voltage_v: f64::INFINITY,
                ..SensorPacket::default()
            }),
            "voltage_v",
        ),
        (
            Uplink::Sensor(SensorPacket {
                flow_yaw_deg: f64::NAN,
                ..SensorPacket::default()
            }),
            "flow_yaw_deg",
        ),
        (
            reply(Reply::Imu {
                acc: [0.0, f64::NEG_INFINITY, 0.0],
                ypr: [0.0; 3],
            }),
            "acc_y",
        ),
        (
            reply(Reply::Flow([0.0, 0.0, 0.0, f64::NAN])),
            "flow_dy_right",
        ),
        (reply(Reply::Current(f64::NAN)), "current"),
    ];
    for (msg, name) in cases {
        let mut out = b"keep".to_vec();
        match encode_uplink(&msg, &mut out) {
            Err(EncodeError::NonFinite { field, .. }) => assert_eq!(field, name),
            other => panic!("{msg:?}: {other:?}"),
        }
        assert_eq!(out, b"keep");
    }
}

#[test]
fn every_command_encodes_as_the_firmware_expects() {
    let cases: [(Command, &[u8]); 17] = [
        (Command::EnterMachineMode, b"&"),
        (Command::LeaveMachineMode, b"$"),
        (Command::Connect, b"?"),
        (Command::RequestSensors, b"A"),
        (
            Command::SetWheelSpeeds {
                left_mm_s: -150,
                right_mm_s: 150,
                stop_after_ms: 0,
            },
            b"w-150;150;0;",
        ),
        (Command::Stop, b"s"),
        (
            Command::MotorScale {
                left_pct: 100,
                right_pct: 95,
            },
            b"M100;95;",
        ),
        (
            Command::EncoderCalibration {
                increment_milli: 94,
                wheelbase_milli: 98_000,
            },
            b"K94;98000;",
        ),
        (
            Command::FlowCalibration {
                left_px_per_mm_milli: 17_500,
                right_px_per_mm_milli: 17_200,
                distance_um: 60_000,
            },
            b"k17500;17200;60000;",
        ),
        (Command::CalibrateImu, b"U"),
        (Command::CalibrateFlow, b"u"),
        (Command::CalibrateLine, b"j"),
        (Command::ReadImu, b"i"),
        (Command::ReadYaw, b"Y"),
        (Command::ReadFlow, b"O"),
        (Command::ReadIr, b"I"),
        (Command::ReadCurrent, b"c"),
    ];
    let mut stream = Vec::new();
    for (cmd, text) in &cases {
        let mut out = Vec::new();
        encode_command(cmd, &mut out).unwrap();
        assert_eq!(out, *text, "{cmd:?}");
        // Keep the parser in machine mode until the end.
        if !matches!(cmd, Command::LeaveMachineMode | Command::EnterMachineMode) {
            stream.extend_from_slice(&out);
        }
    }
    let mut dec = CommandDecoder::new();
    dec.feed(b"&");
    dec.feed(&stream);
    dec.feed(b"$");
    let got: Vec<_> = std::iter::from_fn(|| dec.poll()).collect();
    let mut want = vec![Command::EnterMachineMode];
    want.extend(
        cases
            .iter()
            .map(|(c, _)| *c)
            .filter(|c| !matches!(c, Command::LeaveMachineMode | Command::EnterMachineMode)),
    );
    want.push(Command::LeaveMachineMode);
    assert_eq!(got, want);
    assert_eq!(dec.rejects().total(), 0);
    assert_eq!(dec.mode(), Mode::Shell);
}

#[test]
fn matlab_server_wheel_command() {
    // EvoBotSLAM.m sends `w100;100;2000;` after `&` (and MATLAB's fprintf
    // may add a line feed, which machine mode ignores).
    let mut dec = CommandDecoder::new();
    dec.feed(b"&\nw100;100;2000;\n");
    assert_eq!(dec.poll(), Some(Command::EnterMachineMode));
    assert_eq!(
        dec.poll(),
        Some(Command::SetWheelSpeeds {
            left_mm_s: 100,
            right_mm_s: 100,
            stop_after_ms: 2000
        })
    );
    assert_eq!(dec.rejects().framing, 2);
}

#[test]
fn timeout_mid_argument_returns_zero_like_ros_get_cmd() {
    let mut dec = CommandDecoder::with_mode(Mode::Machine);
    dec.timeout(); // nothing pending: no effect
    dec.feed(b"k1500");
    dec.timeout(); // first argument times out: 0, partial digits lost
    dec.feed(b"20;30;");
    // The firmware ignores `k` with a zero argument.
    assert_eq!(dec.poll(), None);
    assert_eq!(dec.rejects().parse, 1);
    assert!(!dec.awaiting_argument());
    dec.feed(b"K5;");
    dec.timeout();
    assert_eq!(dec.poll(), None);
    dec.feed(b"w7;");
    dec.timeout();
    dec.timeout();
    assert_eq!(
        dec.poll(),
        Some(Command::SetWheelSpeeds {
            left_mm_s: 7,
            right_mm_s: 0,
            stop_after_ms: 0
        })
    );
}
