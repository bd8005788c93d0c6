//! Unit tests of the v2 protocol: the documented worked examples byte for
//! byte, the check values, each reject reason, resynchronisation, the
//! sequence tracker and link detection.

use evobot_proto::message::{Command, Reply, SensorPacket};
use evobot_proto::reject::RejectCounts;
use evobot_proto::v2::*;

fn hex(bytes: &[u8]) -> String {
    bytes
        .iter()
        .map(|b| format!("{b:02X}"))
        .collect::<Vec<_>>()
        .join(" ")
}

fn unhex(text: &str) -> Vec<u8> {
    text.split_whitespace()
        .map(|b| u8::from_str_radix(b, 16).expect("hex byte"))
        .collect()
}

fn decode_all(bytes: &[u8]) -> (Vec<Frame>, RejectCounts, Decoder) {
    let mut decoder = Decoder::new(Limits::default());
    decoder.feed(bytes);
    let frames = std::iter::from_fn(|| decoder.poll()).collect();
    (frames, *decoder.rejects(), decoder)
}

/// A raw frame with both CRCs correct but arbitrary header fields and
/// payload, to test what the encoder would refuse to produce.
fn raw_frame(msg_type: u8, declared_len: u16, payload: &[u8]) -> Vec<u8> {
    let mut out = vec![0xEB, 0xB2];
    out.extend_from_slice(&declared_len.to_le_bytes());
    out.push(msg_type);
    out.extend_from_slice(&3u16.to_le_bytes());
    out.extend_from_slice(&7u32.to_le_bytes());
    out.extend_from_slice(&1_000u32.to_le_bytes());
    let hcrc = crc16(&out);
    out.extend_from_slice(&hcrc.to_le_bytes());
    out.extend_from_slice(payload);
    let crc = crc32c(&out);
    out.extend_from_slice(&crc.to_le_bytes());
    out
}

fn heartbeat(seq: u32) -> Frame {
    Frame {
        robot_id: 3,
        seq,
        robot_time_ms: 100_000,
        message: Message::Heartbeat,
    }
}

/// The worked examples of docs/protocol.md (section 2.6), as (frame, hex).
fn worked_examples() -> Vec<(Frame, &'static str)> {
    vec![
        (
            Frame {
                robot_id: 3,
                seq: 0,
                robot_time_ms: 1_000,
                message: Message::Hello(Hello {
                    versions: VersionSet::V2,
                    name: "evobot-3".into(),
                    firmware: "eb-2.0".into(),
                    packet_period_ms: 80,
                    max_payload: 1024,
                }),
            },
            "EB B2 16 00 00 03 00 00 00 00 00 E8 03 00 00 9C D9 00 04 08 65 76 6F 62 6F 74 2D 33 06 65 62 \
             2D 32 2E 30 50 FB 00 04 78 FE AD 6A",
        ),
        (
            Frame {
                robot_id: 3,
                seq: 0,
                robot_time_ms: 1_000,
                message: Message::HelloAck(HelloAck {
                    version: 2,
                    robot_id: 3,
                    heartbeat_ms: 500,
                    timeout_ms: 2_000,
                }),
            },
            "EB B2 09 00 01 03 00 00 00 00 00 E8 03 00 00 F6 E3 01 02 03 FB F4 01 FB D0 07 6D BB 07 C3",
        ),
        (
            heartbeat(258),
            "EB B2 01 00 02 03 00 02 01 00 00 A0 86 01 00 71 7B 02 0F 48 52 AF",
        ),
        (
            Frame {
                robot_id: 3,
                seq: 41,
                robot_time_ms: 100_000,
                message: Message::Command(Command::SetWheelSpeeds {
                    left_mm_s: 120,
                    right_mm_s: -120,
                    stop_after_ms: 500,
                }),
            },
            "EB B2 07 00 05 03 00 29 00 00 00 A0 86 01 00 30 48 05 04 F0 EF FB F4 01 C6 06 1C C9",
        ),
        (
            Frame {
                robot_id: 3,
                seq: 259,
                robot_time_ms: 100_040,
                message: Message::CommandAck(CommandAck {
                    acked_seq: 41,
                    status: AckStatus::Ok,
                    reply: Some(Reply::Motor {
                        left_mm_s: 120,
                        right_mm_s: -120,
                        stop_after_ms: 500,
                    }),
                }),
            },
            "EB B2 0A 00 06 03 00 03 01 00 00 C8 86 01 00 38 FB 06 29 00 01 03 F0 EF FB E8 03 8F 37 ED D8",
        ),
        (
            Frame {
                robot_id: 3,
                seq: 260,
                robot_time_ms: 100_080,
                message: Message::Sensor(SensorPacket {
                    time_ms: 100_080,
                    current_ma: 250.5,
                    voltage_v: 3.75,
                    ir_mm: [-1, 270, 708],
                    imu_disp: [0.5, -0.25],
                    yaw_deg: 90.0,
                    flow_mm: [1.5, 0.0],
                    flow_yaw_deg: -0.5,
                    encoder: [1060, -1060],
                    motor: [40, -40],
                }),
            },
            "EB B2 55 00 03 03 00 04 01 00 00 F0 86 01 00 72 C9 03 FC F0 86 01 00 00 00 00 00 00 50 6F 40 \
             00 00 00 00 00 00 0E 40 01 FB 1C 02 FB 88 05 00 00 00 00 00 00 E0 3F 00 00 00 00 00 00 D0 BF \
             00 00 00 00 00 80 56 40 00 00 00 00 00 00 F8 3F 00 00 00 00 00 00 00 00 00 00 00 00 00 00 E0 \
             BF FB 48 08 FB 47 08 50 4F A9 A9 4F 22",
        ),
    ]
}

#[test]
fn worked_examples_match_encoder_byte_for_byte() {
    for (frame, expected) in worked_examples() {
        let bytes = frame.to_bytes().unwrap();
        assert_eq!(hex(&bytes), hex(&unhex(expected)), "{:?}", frame.message);
        let (frames, rejects, _) = decode_all(&bytes);
        assert_eq!(frames, vec![frame]);
        assert_eq!(rejects, RejectCounts::default());
    }
}

/// The hex in the document is the hex tested above (the document may have
/// been merged into docs/protocol.md; either file will do).
#[test]
fn worked_examples_appear_in_docs() {
    let docs = concat!(env!("CARGO_MANIFEST_DIR"), "/../../docs/");
    let text: String = ["protocol-v2.md", "protocol.md"]
        .iter()
        .filter_map(|f| std::fs::read_to_string(format!("{docs}{f}")).ok())
        .collect();
    // The document wraps long frames at 16 bytes a line.
    let flat = text.split_whitespace().collect::<Vec<_>>().join(" ");
    for (frame, expected) in worked_examples() {
        let wanted = hex(&unhex(expected));
        assert!(
            flat.contains(&wanted),
            "docs lack the {:?} example: {wanted}",
            frame.message.message_type()
        );
    }
}

#[test]
fn crc_check_values() {
    assert_eq!(crc16(b"123456789"), 0x906E);
    assert_eq!(crc32c(b"123456789"), 0xE306_9283);
}

#[test]
fn type_byte_is_the_payload_variant_index() {
    for (frame, _) in worked_examples() {
        let bytes = frame.to_bytes().unwrap();
        assert_eq!(bytes[4], bytes[HEADER_LEN]);
        assert_eq!(
            MessageType::from_u8(bytes[4]),
            Some(frame.message.message_type())
        );
    }
    for (i, t) in MessageType::ALL.iter().enumerate() {
        assert_eq!(*t as usize, i);
    }
}

#[test]
fn length_above_max_is_rejected_at_the_header_without_allocation() {
    let mut decoder = Decoder::new(Limits::default());
    let capacity = decoder.buffer_capacity();
    // A header claiming 60 000 bytes, CRC-correct so only the length is wrong.
    let header = &raw_frame(2, 60_000, &[])[..HEADER_LEN];
    decoder.feed(header);
    assert_eq!(decoder.rejects().length, 1, "decided at the header");
    assert_eq!(decoder.rejects().total(), 1);
    // Whatever follows is scanned, not stored for that frame.
    decoder.feed(&vec![0u8; 100_000]);
    assert_eq!(decoder.buffer_capacity(), capacity);
    assert!(decoder.buffered() <= decoder.max_buffered());
    // And a good frame after it is decoded.
    decoder.feed(&heartbeat(1).to_bytes().unwrap());
    assert_eq!(decoder.poll(), Some(heartbeat(1)));
}

#[test]
fn length_above_a_lowered_limit_is_a_length_reject() {
    let text = Message::Reply(Reply::Text("x".repeat(300)));
    let frame = Frame {
        robot_id: 1,
        seq: 0,
        robot_time_ms: 0,
        message: text,
    };
    let mut decoder = Decoder::new(Limits { max_payload: 256 });
    decoder.feed(&frame.to_bytes().unwrap());
    assert_eq!(decoder.poll(), None);
    assert!(decoder.rejects().length >= 1);
    assert_eq!(decoder.max_buffered(), HEADER_LEN + 256 + TRAILER_LEN);
}

#[test]
fn corrupted_length_is_rejected_at_once_not_waited_for() {
    let mut bytes = heartbeat(5).to_bytes().unwrap();
    bytes[3] ^= 0x02; // length 1 -> 513
    let mut decoder = Decoder::new(Limits::default());
    decoder.feed(&bytes[..HEADER_LEN]);
    assert_eq!(decoder.rejects().crc, 1);
    // The next frame is decoded as soon as it is complete.
    decoder.feed(&bytes[HEADER_LEN..]);
    decoder.feed(&heartbeat(6).to_bytes().unwrap());
    assert_eq!(decoder.poll(), Some(heartbeat(6)));
    assert_eq!(
        decoder.rejects().total(),
        1,
        "remains of the bad frame counted with it"
    );
}

#[test]
fn payload_too_long_is_an_encode_error_and_writes_nothing() {
    let frame = Frame {
        robot_id: 1,
        seq: 0,
        robot_time_ms: 0,
        message: Message::Reply(Reply::Text("y".repeat(2_000))),
    };
    let mut out = vec![1, 2, 3];
    match encode(&frame, &mut out) {
        Err(EncodeError::PayloadTooLong { len, max }) => {
            assert_eq!(max, MAX_PAYLOAD_LEN);
            assert!(len > 2_000);
        }
        other => panic!("{other:?}"),
    }
    assert_eq!(out, [1, 2, 3]);
    // The largest text that fits: variant 4, Text variant 12, length FB xx xx.
    let fits = "z".repeat(MAX_PAYLOAD_LEN - 5);
    let frame = Frame {
        message: Message::Reply(Reply::Text(fits)),
        ..frame
    };
    let bytes = frame.to_bytes().unwrap();
    assert_eq!(bytes.len(), MAX_FRAME_LEN);
    assert_eq!(decode_all(&bytes).0, vec![frame]);
}

#[test]
fn hello_name_bounds_are_enforced_both_ways() {
    let hello = Hello {
        name: "n".repeat(MAX_NAME_LEN + 1),
        ..Hello::default()
    };
    let frame = Frame {
        robot_id: 1,
        seq: 0,
        robot_time_ms: 0,
        message: Message::Hello(hello.clone()),
    };
    assert!(matches!(
        frame.to_bytes(),
        Err(EncodeError::FieldTooLong {
            field: "Hello.name",
            ..
        })
    ));
    // A peer that sends one anyway: CRC-correct, so a Parse reject.
    let payload =
        bincode::serde::encode_to_vec(Message::Hello(hello), bincode::config::standard()).unwrap();
    let (frames, rejects, _) = decode_all(&raw_frame(0, payload.len() as u16, &payload));
    assert!(frames.is_empty());
    assert_eq!((rejects.parse, rejects.total()), (1, 1));
}

#[test]
fn type_mismatch_unknown_type_and_trailing_bytes_are_parse_rejects() {
    let payload = [2u8]; // Heartbeat
    let cases = [
        raw_frame(3, 1, &payload),          // header says Sensor
        raw_frame(200, 1, &payload),        // no such type
        raw_frame(2, 2, &[2, 0]),           // a byte after the message
        raw_frame(5, 2, &[5, 99]),          // no such command
        raw_frame(4, 3, &[4, 12, 5]),       // text shorter than its length
        raw_frame(4, 4, &[4, 12, 2, 0xFF]), // text not UTF-8 (and short)
        raw_frame(4, 0, &[]),               // empty payload
    ];
    for bytes in cases {
        // A Parse reject skips the whole frame: the next one follows at once.
        let mut stream = bytes.clone();
        stream.extend(heartbeat(1).to_bytes().unwrap());
        let (frames, rejects, _) = decode_all(&stream);
        assert_eq!(frames, vec![heartbeat(1)], "{}", hex(&bytes));
        assert_eq!((rejects.parse, rejects.total()), (1, 1), "{}", hex(&bytes));
        assert_eq!(rejects.bytes_discarded, bytes.len() as u64);
    }
}

#[test]
fn string_length_prefix_cannot_make_the_decoder_allocate() {
    // Reply::Text claiming 2^60 bytes: bincode's limit refuses it.
    let mut payload = vec![4, 12, 0xFD];
    payload.extend_from_slice(&(1u64 << 60).to_le_bytes());
    let (frames, rejects, _) = decode_all(&raw_frame(4, payload.len() as u16, &payload));
    assert!(frames.is_empty());
    assert_eq!(rejects.parse, 1);
}

#[test]
fn crc_errors_in_header_and_body() {
    let good = heartbeat(9).to_bytes().unwrap();
    for i in 2..good.len() {
        let mut bad = good.clone();
        bad[i] ^= 0x10;
        bad.extend_from_slice(&good);
        let (frames, rejects, _) = decode_all(&bad);
        assert_eq!(frames, vec![heartbeat(9)], "byte {i}");
        assert_eq!((rejects.crc, rejects.total()), (1, 1), "byte {i}");
        assert_eq!(rejects.bytes_discarded, good.len() as u64);
    }
}

#[test]
fn garbage_runs_are_counted_once_each() {
    let frame = heartbeat(1).to_bytes().unwrap();
    let mut stream = b"boot noise".to_vec();
    stream.extend(&frame);
    stream.extend(b"\x00\xEB\x00more");
    stream.extend(&frame);
    stream.extend(&frame);
    stream.push(0xEB);
    let (frames, rejects, decoder) = decode_all(&stream);
    assert_eq!(frames.len(), 3);
    assert_eq!(rejects.framing, 2);
    assert_eq!(rejects.bytes_discarded, 10 + 7);
    assert_eq!(decoder.buffered(), 1, "a final 0xEB may start a frame");
}

#[test]
fn chunked_byte_by_byte_equals_one_shot() {
    let mut stream = Vec::new();
    for (frame, _) in worked_examples() {
        stream.extend(b"~~");
        encode(&frame, &mut stream).unwrap();
    }
    stream[40] ^= 1;
    let (frames, rejects, _) = decode_all(&stream);
    let mut decoder = Decoder::new(Limits::default());
    let mut chunked = Vec::new();
    for b in &stream {
        decoder.feed(std::slice::from_ref(b));
        chunked.extend(std::iter::from_fn(|| decoder.poll()));
    }
    assert_eq!(chunked, frames);
    assert_eq!(*decoder.rejects(), rejects);
    assert_eq!(frames.len(), worked_examples().len() - 1);
}

#[test]
fn truncated_frame_then_expire_partial() {
    let long = worked_examples().pop().unwrap().0.to_bytes().unwrap(); // Sensor, 106 bytes
    let mut decoder = Decoder::new(Limits::default());
    decoder.feed(&long[..50]);
    let short = heartbeat(2).to_bytes().unwrap();
    decoder.feed(&short);
    // The truncated frame's claimed extent is not complete yet.
    assert_eq!(decoder.poll(), None);
    decoder.expire_partial();
    assert_eq!(decoder.poll(), Some(heartbeat(2)));
    assert_eq!(decoder.buffered(), 0);
    assert_eq!(
        (decoder.rejects().length, decoder.rejects().total()),
        (1, 1)
    );
    assert_eq!(decoder.rejects().bytes_discarded, 50);
}

#[test]
fn truncated_frame_is_recovered_by_later_bytes() {
    let long = worked_examples().pop().unwrap().0.to_bytes().unwrap();
    let mut stream = long[..50].to_vec();
    for seq in 0..5 {
        stream.extend(heartbeat(seq).to_bytes().unwrap());
    }
    let (frames, rejects, _) = decode_all(&stream);
    assert_eq!(frames, (0..5).map(heartbeat).collect::<Vec<_>>());
    assert_eq!((rejects.crc, rejects.total()), (1, 1));
}

#[test]
fn accounting_covers_every_byte() {
    let mut stream = b"abc".to_vec();
    stream.extend(heartbeat(1).to_bytes().unwrap());
    stream.extend(&heartbeat(2).to_bytes().unwrap()[..10]);
    let (_, rejects, decoder) = decode_all(&stream);
    assert_eq!(
        decoder.bytes_accepted() + rejects.bytes_discarded + decoder.buffered() as u64,
        stream.len() as u64
    );
    assert_eq!(decoder.frames_accepted(), 1);
}

#[test]
fn seq_tracker_wraps_around() {
    let mut t = SeqTracker::new();
    assert_eq!(t.observe(u32::MAX - 1), SeqStatus::First);
    assert_eq!(t.observe(u32::MAX), SeqStatus::InOrder);
    assert_eq!(t.observe(0), SeqStatus::InOrder);
    assert_eq!(t.observe(2), SeqStatus::Gap(1));
    assert_eq!(t.observe(u32::MAX), SeqStatus::Duplicate);
    assert_eq!(t.observe(1), SeqStatus::Late);
    assert_eq!(t.stats().lost, 0);
    let mut t = SeqTracker::new();
    t.observe(u32::MAX - 2);
    assert_eq!(t.observe(1), SeqStatus::Gap(3));
    assert_eq!(t.newest(), Some(1));
}

#[test]
fn seq_tracker_stale_and_window() {
    let mut t = SeqTracker::new();
    t.observe(100);
    assert_eq!(t.observe(99), SeqStatus::Stale, "before the first number");
    assert_eq!(t.observe(300), SeqStatus::Gap(199));
    assert_eq!(t.observe(300 - 63), SeqStatus::Late);
    assert_eq!(t.observe(300 - 64), SeqStatus::Stale);
    assert_eq!(t.observe(300 - 63), SeqStatus::Duplicate);
    // Half the number space back is old, not a gap of two billion.
    assert_eq!(t.observe(300u32.wrapping_sub(1 << 31)), SeqStatus::Stale);
    let s = t.stats();
    assert_eq!(
        (s.received, s.lost, s.late, s.duplicates, s.stale),
        (7, 198, 1, 1, 3)
    );
}

#[test]
fn detect_v2_legacy_and_undecided() {
    let hello = worked_examples()[0].0.to_bytes().unwrap();
    assert_eq!(detect(&hello), Detected::V2);
    assert_eq!(detect(&hello[..HEADER_LEN]), Detected::V2);
    assert_eq!(detect(&hello[..HEADER_LEN - 1]), Detected::Undecided);
    // Joining mid-frame: the tail of one frame, then the next header.
    let mut mid = hello[20..].to_vec();
    mid.extend(&hello);
    assert_eq!(detect(&mid), Detected::V2);
    assert_eq!(detect(&hello[20..]), Detected::Undecided);
    // Noise, then a v2 frame.
    let mut noisy = vec![0xFF, 0x00, 0xEB];
    noisy.extend(&hello);
    assert_eq!(detect(&noisy), Detected::V2);

    assert_eq!(detect(b""), Detected::Undecided);
    assert_eq!(detect(b"&\n\r\x07\x03\x00\x0B\r\n"), Detected::Legacy);
    assert_eq!(detect(b"EBOTDEMO\n\r"), Detected::Legacy);
    assert_eq!(detect(b"Welcome to the EvoBot shell\r\n"), Detected::Legacy);
    assert_eq!(detect(b"\xFF\x00Boot ok\r\n"), Detected::Legacy);
    assert_eq!(detect(b"&;1000;"), Detected::Undecided);
    assert_eq!(
        detect(b"Boot ok\r\n\xFF"),
        Detected::Undecided,
        "binary after the line"
    );
    assert_eq!(detect(b"\r\n"), Detected::Undecided);
}

#[test]
fn negotiation_picks_the_highest_common_version() {
    let robot = VersionSet::EMPTY.with(2).with(5);
    assert_eq!(negotiate(robot, VersionSet::V2.with(5)), Some(5));
    assert_eq!(negotiate(robot, VersionSet::V2), Some(2));
    assert_eq!(negotiate(VersionSet::EMPTY.with(3), VersionSet::V2), None);
    let hello = Hello {
        versions: VersionSet::EMPTY.with(3),
        ..Hello::default()
    };
    assert_eq!(
        answer_hello(&hello, 1, &SessionParams::default()),
        Message::Bye(ByeReason::NoCommonVersion)
    );
}

#[test]
fn direction_of_each_type() {
    use MessageType::*;
    for t in MessageType::ALL {
        assert!(t.sent_by_robot() || t.sent_by_server());
    }
    assert!(Heartbeat.sent_by_robot() && Heartbeat.sent_by_server());
    assert!(Bye.sent_by_robot() && Bye.sent_by_server());
    assert!(!Hello.sent_by_server() && !CommandAck.sent_by_server());
}
