//! Property tests of the v2 protocol: round trips of every message, the
//! decoder's robustness (no panic, bounded memory, chunking invariance),
//! error detection (single-bit flips, bursts up to 16 bits), resync, reject
//! accounting, the sequence tracker against a model, and link detection.

use std::collections::HashSet;

use evobot_proto::message::{Command, Reply, SensorPacket};
use evobot_proto::reject::RejectCounts;
use evobot_proto::v2::*;
use proptest::prelude::*;
use proptest::sample::Index;

// ---------------------------------------------------------------- strategies

fn finite() -> impl Strategy<Value = f64> {
    any::<f64>().prop_filter("finite", |x| x.is_finite())
}

fn arb_sensor() -> impl Strategy<Value = SensorPacket> {
    (
        (any::<u64>(), finite(), finite(), any::<[i32; 3]>()),
        (
            [finite(), finite()],
            finite(),
            [finite(), finite()],
            finite(),
        ),
        (any::<[i32; 2]>(), any::<[i32; 2]>()),
    )
        .prop_map(
            |(
                (time_ms, current_ma, voltage_v, ir_mm),
                (imu_disp, yaw_deg, flow_mm, flow_yaw_deg),
                (encoder, motor),
            )| {
                SensorPacket {
                    time_ms,
                    current_ma,
                    voltage_v,
                    ir_mm,
                    imu_disp,
                    yaw_deg,
                    flow_mm,
                    flow_yaw_deg,
                    encoder,
                    motor,
                }
            },
        )
}

fn arb_command() -> impl Strategy<Value = Command> {
    prop_oneof![
        Just(Command::EnterMachineMode),
        Just(Command::LeaveMachineMode),
        Just(Command::Connect),
        Just(Command::RequestSensors),
        (any::<i32>(), any::<i32>(), any::<u32>()).prop_map(|(l, r, t)| Command::SetWheelSpeeds {
            left_mm_s: l,
            right_mm_s: r,
            stop_after_ms: t
        }),
        Just(Command::Stop),
        (any::<i32>(), any::<i32>()).prop_map(|(l, r)| Command::MotorScale {
            left_pct: l,
            right_pct: r
        }),
        (any::<i32>(), any::<i32>()).prop_map(|(a, b)| Command::EncoderCalibration {
            increment_milli: a,
            wheelbase_milli: b
        }),
        (any::<i32>(), any::<i32>(), any::<i32>()).prop_map(|(a, b, c)| Command::FlowCalibration {
            left_px_per_mm_milli: a,
            right_px_per_mm_milli: b,
            distance_um: c
        }),
        Just(Command::CalibrateImu),
        Just(Command::CalibrateFlow),
        Just(Command::CalibrateLine),
        Just(Command::ReadImu),
        Just(Command::ReadYaw),
        Just(Command::ReadFlow),
        Just(Command::ReadIr),
        Just(Command::ReadCurrent),
    ]
}

fn arb_reply() -> impl Strategy<Value = Reply> {
    prop_oneof![
        Just(Reply::MachineMode),
        Just(Reply::EndConnection),
        Just(Reply::Connection),
        (any::<i32>(), any::<i32>(), any::<i32>()).prop_map(|(l, r, t)| Reply::Motor {
            left_mm_s: l,
            right_mm_s: r,
            stop_after_ms: t
        }),
        (any::<i32>(), any::<i32>()).prop_map(|(l, r)| Reply::MotorScale {
            left_pct: l,
            right_pct: r
        }),
        (any::<i32>(), any::<i32>()).prop_map(|(a, b)| Reply::EncoderCalibration {
            increment_milli: a,
            wheelbase_milli: b
        }),
        (any::<i32>(), any::<i32>(), any::<i32>()).prop_map(|(a, b, c)| Reply::FlowCalibration {
            left_px_per_mm_milli: a,
            right_px_per_mm_milli: b,
            distance_um: c
        }),
        (
            [finite(), finite(), finite()],
            [finite(), finite(), finite()]
        )
            .prop_map(|(acc, ypr)| Reply::Imu { acc, ypr }),
        finite().prop_map(Reply::Yaw),
        [finite(), finite(), finite(), finite()].prop_map(Reply::Flow),
        any::<[i32; 5]>().prop_map(Reply::Ir),
        finite().prop_map(Reply::Current),
        "\\PC{0,60}".prop_map(Reply::Text),
    ]
}

fn arb_status() -> impl Strategy<Value = AckStatus> {
    prop_oneof![
        Just(AckStatus::Ok),
        Just(AckStatus::Duplicate),
        Just(AckStatus::InvalidArgument),
        Just(AckStatus::Unsupported),
        Just(AckStatus::Busy),
    ]
}

fn arb_bye() -> impl Strategy<Value = ByeReason> {
    prop_oneof![
        Just(ByeReason::Shutdown),
        Just(ByeReason::NoCommonVersion),
        Just(ByeReason::Timeout),
        Just(ByeReason::Other),
    ]
}

fn arb_message() -> impl Strategy<Value = Message> {
    prop_oneof![
        // At most 8 chars of at most 4 bytes: within MAX_NAME_LEN.
        (
            any::<u32>(),
            "\\PC{0,8}",
            "\\PC{0,8}",
            any::<u32>(),
            any::<u16>()
        )
            .prop_map(
                |(versions, name, firmware, packet_period_ms, max_payload)| Message::Hello(Hello {
                    versions: VersionSet(versions),
                    name,
                    firmware,
                    packet_period_ms,
                    max_payload,
                })
            ),
        (any::<u8>(), any::<u16>(), any::<u32>(), any::<u32>()).prop_map(
            |(version, robot_id, heartbeat_ms, timeout_ms)| {
                Message::HelloAck(HelloAck {
                    version,
                    robot_id,
                    heartbeat_ms,
                    timeout_ms,
                })
            }
        ),
        Just(Message::Heartbeat),
        arb_sensor().prop_map(Message::Sensor),
        arb_reply().prop_map(Message::Reply),
        arb_command().prop_map(Message::Command),
        (
            any::<u32>(),
            arb_status(),
            proptest::option::of(arb_reply())
        )
            .prop_map(|(acked_seq, status, reply)| {
                Message::CommandAck(CommandAck {
                    acked_seq,
                    status,
                    reply,
                })
            }),
        arb_bye().prop_map(Message::Bye),
    ]
}

fn arb_frame() -> impl Strategy<Value = Frame> {
    (any::<u16>(), any::<u32>(), any::<u32>(), arb_message()).prop_map(
        |(robot_id, seq, robot_time_ms, message)| Frame {
            robot_id,
            seq,
            robot_time_ms,
            message,
        },
    )
}

/// Bytes rich in sync bytes, so that many header candidates are tried.
fn sync_rich_bytes(max: usize) -> impl Strategy<Value = Vec<u8>> {
    proptest::collection::vec(
        prop_oneof![6 => any::<u8>(), 1 => Just(0xEB), 1 => Just(0xB2)],
        0..max,
    )
}

// ------------------------------------------------------------------- helpers

/// Decoded frames, reject counts and decoder after feeding `bytes` in the
/// given chunk sizes (cycled; the rest in one piece when none are given),
/// checking the memory bound after every feed.
fn decode_chunked(bytes: &[u8], chunks: &[usize]) -> (Vec<Frame>, RejectCounts, Decoder) {
    let mut decoder = Decoder::new(Limits::default());
    let capacity = decoder.buffer_capacity();
    let mut frames = Vec::new();
    let mut rest = bytes;
    let mut sizes = chunks.iter().cycle();
    while !rest.is_empty() {
        let n = sizes
            .next()
            .copied()
            .unwrap_or(rest.len())
            .clamp(1, rest.len());
        decoder.feed(&rest[..n]);
        rest = &rest[n..];
        assert!(decoder.buffered() <= decoder.max_buffered());
        assert_eq!(decoder.buffer_capacity(), capacity, "buffer reallocated");
        frames.extend(std::iter::from_fn(|| decoder.poll()));
    }
    (frames, *decoder.rejects(), decoder)
}

fn decode(bytes: &[u8]) -> (Vec<Frame>, RejectCounts, Decoder) {
    decode_chunked(bytes, &[])
}

/// Distinct good frames totalling more than one maximal frame, appended
/// after a disturbance so that any candidate frame the disturbance started
/// is completed (and rejected) and everything after it is decided.
fn fillers() -> Vec<Frame> {
    let n = MAX_FRAME_LEN / 22 + 2;
    (0..n as u32)
        .map(|seq| Frame {
            robot_id: 0x0102,
            seq,
            robot_time_ms: seq * 80,
            message: Message::Heartbeat,
        })
        .collect()
}

fn encode_all(frames: &[Frame]) -> Vec<u8> {
    let mut out = Vec::new();
    for f in frames {
        encode(f, &mut out).unwrap();
    }
    out
}

fn flip_bit(bytes: &mut [u8], bit: usize) {
    bytes[bit / 8] ^= 1 << (bit % 8);
}

/// Something between good frames in a test stream.
#[derive(Debug, Clone)]
enum Item {
    Good(Frame),
    /// Bytes without 0xEB.
    Garbage(Vec<u8>),
    /// A frame with a bit of its sync flipped.
    BadSync(Vec<u8>),
    /// A frame with a bit after its sync flipped.
    BadBody(Vec<u8>),
}

fn arb_item() -> impl Strategy<Value = Item> {
    let no_eb = |b: &[u8]| !b.contains(&0xEB);
    prop_oneof![
        arb_frame().prop_map(Item::Good),
        proptest::collection::vec(any::<u8>().prop_filter("not 0xEB", |b| *b != 0xEB), 1..64)
            .prop_map(Item::Garbage),
        (arb_frame(), 0..16usize)
            .prop_map(|(f, bit)| {
                let mut b = f.to_bytes().unwrap();
                flip_bit(&mut b, bit);
                b
            })
            .prop_filter("no 0xEB after the sync", move |b| no_eb(&b[1..]))
            .prop_map(Item::BadSync),
        (arb_frame(), any::<Index>())
            .prop_map(|(f, i)| {
                let mut b = f.to_bytes().unwrap();
                let bit = 16 + i.index(b.len() * 8 - 16);
                flip_bit(&mut b, bit);
                b
            })
            .prop_filter("no 0xEB after the sync", move |b| no_eb(&b[2..]))
            .prop_map(Item::BadBody),
    ]
}

// ---------------------------------------------------------------- properties

proptest! {
    // 256 cases each by default; PROPTEST_CASES overrides it.
    #[test]
    fn prop_roundtrip_every_variant(frame in arb_frame()) {
        let bytes = frame.to_bytes().unwrap();
        prop_assert!(bytes.len() <= MAX_FRAME_LEN);
        prop_assert_eq!(&bytes[..2], &SYNC);
        prop_assert_eq!(bytes[4], frame.message.message_type() as u8);
        let (frames, rejects, decoder) = decode(&bytes);
        prop_assert_eq!(frames, vec![frame]);
        prop_assert_eq!(rejects, RejectCounts::default());
        prop_assert_eq!(decoder.bytes_accepted(), bytes.len() as u64);
    }

    #[test]
    fn prop_arbitrary_bytes_in_arbitrary_chunks_never_panic_and_stay_bounded(
        bytes in sync_rich_bytes(4096),
        chunks in proptest::collection::vec(1..300usize, 1..20),
    ) {
        let (frames, rejects, decoder) = decode_chunked(&bytes, &chunks);
        prop_assert_eq!(
            decoder.bytes_accepted() + rejects.bytes_discarded + decoder.buffered() as u64,
            bytes.len() as u64
        );
        // Chunking invariance.
        let (frames1, rejects1, decoder1) = decode(&bytes);
        prop_assert_eq!(frames, frames1);
        prop_assert_eq!(rejects, rejects1);
        prop_assert_eq!(decoder.buffered(), decoder1.buffered());
        // Giving up on the tail leaves nothing behind.
        let mut decoder = decoder;
        decoder.expire_partial();
        prop_assert_eq!(decoder.buffered(), 0);
        prop_assert_eq!(
            decoder.bytes_accepted() + decoder.rejects().bytes_discarded,
            bytes.len() as u64
        );
    }

    #[test]
    fn prop_chunking_invariance_on_mixed_streams(
        items in proptest::collection::vec(arb_item(), 1..12),
        chunks in proptest::collection::vec(1..64usize, 1..20),
    ) {
        let mut bytes = Vec::new();
        for item in &items {
            match item {
                Item::Good(f) => encode(f, &mut bytes).unwrap(),
                Item::Garbage(b) | Item::BadSync(b) | Item::BadBody(b) => bytes.extend(b),
            }
        }
        let (frames, rejects, decoder) = decode_chunked(&bytes, &chunks);
        let (frames1, rejects1, decoder1) = decode(&bytes);
        prop_assert_eq!(frames, frames1);
        prop_assert_eq!(rejects, rejects1);
        prop_assert_eq!(decoder.buffered(), decoder1.buffered());
    }

    #[test]
    fn prop_reject_counts_add_up(items in proptest::collection::vec(arb_item(), 1..12)) {
        let mut bytes = Vec::new();
        let mut good = Vec::new();
        let mut expected = RejectCounts::default();
        let mut in_bad_run = false;
        for item in &items {
            match item {
                Item::Good(f) => {
                    encode(f, &mut bytes).unwrap();
                    good.push(f.clone());
                    in_bad_run = false;
                }
                // Garbage, and a frame whose sync is broken, are a garbage
                // run: one Framing reject unless it continues a bad stretch.
                Item::Garbage(b) | Item::BadSync(b) => {
                    if in_bad_run {
                        expected.bytes_discarded += b.len() as u64;
                    } else {
                        expected.record(evobot_proto::reject::RejectReason::Framing, b.len());
                    }
                    in_bad_run = true;
                    bytes.extend(b);
                }
                Item::BadBody(b) => {
                    expected.record(evobot_proto::reject::RejectReason::Crc, b.len());
                    in_bad_run = true;
                    bytes.extend(b);
                }
            }
        }
        let (frames, rejects, decoder) = decode(&bytes);
        prop_assert_eq!(frames, good);
        prop_assert_eq!(rejects, expected);
        prop_assert_eq!(decoder.buffered(), 0);
        prop_assert_eq!(decoder.bytes_accepted() + rejects.bytes_discarded, bytes.len() as u64);
    }

    #[test]
    fn prop_single_bit_flip_is_never_accepted(frame in arb_frame(), bit in any::<Index>()) {
        let mut bytes = frame.to_bytes().unwrap();
        let bit = bit.index(bytes.len() * 8);
        flip_bit(&mut bytes, bit);
        let after = fillers();
        bytes.extend(encode_all(&after));
        let (frames, rejects, _) = decode(&bytes);
        // Neither the frame nor anything else made of its bytes comes out;
        // the frames after it all do.
        prop_assert_eq!(frames, after);
        prop_assert!(rejects.total() >= 1);
        prop_assert_eq!(rejects.parse, 0);
    }

    #[test]
    fn prop_burst_up_to_16_bits_is_never_accepted(
        frame in arb_frame(),
        start in any::<Index>(),
        len in 1..=16usize,
        pattern in any::<u16>(),
        msb_first in any::<bool>(),
    ) {
        let mut bytes = frame.to_bytes().unwrap();
        let nbits = bytes.len() * 8;
        let first = start.index(nbits - len + 1);
        // A burst: first and last bits flipped, any in between.
        let mask = u32::from(pattern) | 1 | (1 << (len - 1));
        for k in 0..len {
            if mask & (1 << k) != 0 {
                let b = first + k;
                // LSB-first is UART order (and both CRCs'); MSB-first too.
                let bit = if msb_first { (b / 8) * 8 + 7 - b % 8 } else { b };
                flip_bit(&mut bytes, bit);
            }
        }
        let after = fillers();
        bytes.extend(encode_all(&after));
        let (frames, rejects, _) = decode(&bytes);
        prop_assert_eq!(frames, after);
        prop_assert!(rejects.total() >= 1);
    }

    #[test]
    fn prop_valid_frames_after_garbage_are_decoded(
        garbage in sync_rich_bytes(600),
        frames in proptest::collection::vec(arb_frame(), 1..5),
        chunks in proptest::collection::vec(1..100usize, 1..10),
    ) {
        let mut bytes = garbage.clone();
        let mut want = frames;
        want.extend(fillers());
        bytes.extend(encode_all(&want));
        let (got, rejects, _) = decode_chunked(&bytes, &chunks);
        prop_assert_eq!(got, want);
        prop_assert_eq!(rejects.bytes_discarded, garbage.len() as u64);
        prop_assert_eq!(rejects.total() == 0, garbage.is_empty());
    }

    #[test]
    fn prop_valid_frames_after_truncated_frame_are_decoded(
        cut in arb_frame(),
        keep in any::<Index>(),
        frames in proptest::collection::vec(arb_frame(), 1..4),
    ) {
        let full = cut.to_bytes().unwrap();
        let kept = 1 + keep.index(full.len() - 1);
        let mut bytes = full[..kept].to_vec();
        let mut want = frames;
        want.extend(fillers());
        bytes.extend(encode_all(&want));
        // The next bytes may happen to be the missing ones (a CRC ending in
        // 0xEB, cut before it): then nothing was truncated.
        prop_assume!(bytes[..full.len()] != full[..]);
        let (got, rejects, _) = decode(&bytes);
        prop_assert_eq!(got, want);
        prop_assert!(rejects.total() >= 1);
        prop_assert_eq!(rejects.parse, 0);
        prop_assert_eq!(rejects.bytes_discarded, kept as u64);
    }

    #[test]
    fn prop_expire_partial_frees_a_stuck_frame(cut in arb_frame(), keep in any::<Index>(), next in arb_frame()) {
        let full = cut.to_bytes().unwrap();
        let kept = 1 + keep.index(full.len() - 1);
        let mut bytes = full[..kept].to_vec();
        encode(&next, &mut bytes).unwrap();
        prop_assume!(bytes.get(..full.len()) != Some(&full[..]));
        let mut decoder = Decoder::new(Limits::default());
        decoder.feed(&bytes);
        decoder.expire_partial();
        let got: Vec<Frame> = std::iter::from_fn(|| decoder.poll()).collect();
        prop_assert_eq!(got, vec![next]);
        prop_assert_eq!(decoder.buffered(), 0);
    }

    #[test]
    fn prop_seq_in_order_across_wrap(start in any::<u32>(), n in 1..300u32) {
        let mut t = SeqTracker::new();
        prop_assert_eq!(t.observe(start), SeqStatus::First);
        for k in 1..n {
            prop_assert_eq!(t.observe(start.wrapping_add(k)), SeqStatus::InOrder);
        }
        prop_assert_eq!(t.stats().lost, 0);
        prop_assert_eq!(t.stats().received, u64::from(n));
    }

    #[test]
    fn prop_seq_gaps_sum_to_lost(start in any::<u32>(), steps in proptest::collection::vec(1..=1_000u32, 1..50)) {
        let mut t = SeqTracker::new();
        t.observe(start);
        let mut seq = start;
        let mut lost = 0u64;
        for step in steps {
            seq = seq.wrapping_add(step);
            let want = if step == 1 { SeqStatus::InOrder } else { SeqStatus::Gap(step - 1) };
            prop_assert_eq!(t.observe(seq), want);
            lost += u64::from(step - 1);
        }
        prop_assert_eq!(t.stats().lost, lost);
    }

    #[test]
    fn prop_seq_tracker_matches_model(
        start in prop_oneof![any::<u32>(), (u32::MAX - 200)..=u32::MAX],
        deltas in proptest::collection::vec(-70i64..=70, 1..200),
    ) {
        // The model works on unwrapped numbers and a set of all seen.
        let mut t = SeqTracker::new();
        let mut newest: Option<i64> = None;
        let mut first = 0i64;
        let mut seen = HashSet::new();
        let (mut lost, mut late, mut dup, mut stale) = (0u64, 0u64, 0u64, 0u64);
        let mut current = i64::from(start);
        for d in deltas {
            let u = current + d;
            let wire = u as u32; // wraps
            let want = match newest {
                None => {
                    newest = Some(u);
                    first = u;
                    seen.insert(u);
                    SeqStatus::First
                }
                Some(n) if u > n => {
                    newest = Some(u);
                    seen.insert(u);
                    lost += (u - n - 1) as u64;
                    if u == n + 1 { SeqStatus::InOrder } else { SeqStatus::Gap((u - n - 1) as u32) }
                }
                Some(n) => {
                    let known = (n - first + 1).min(64);
                    if n - u >= known {
                        stale += 1;
                        SeqStatus::Stale
                    } else if !seen.insert(u) {
                        dup += 1;
                        SeqStatus::Duplicate
                    } else {
                        late += 1;
                        lost -= 1;
                        SeqStatus::Late
                    }
                }
            };
            prop_assert_eq!(t.observe(wire), want, "u = {}", u);
            current = newest.unwrap();
        }
        let s = t.stats();
        prop_assert_eq!((s.lost, s.late, s.duplicates, s.stale), (lost, late, dup, stale));
    }

    #[test]
    fn prop_detect_v2_frames(noise in proptest::collection::vec(any::<u8>(), 0..40), frame in arb_frame()) {
        let mut bytes = noise;
        encode(&frame, &mut bytes).unwrap();
        prop_assert_eq!(detect(&bytes), Detected::V2);
    }

    #[test]
    fn prop_detect_legacy_lines(line in "[ -~]{1,80}", lf_cr in any::<bool>(), nibbles in any::<[u8; 4]>()) {
        let mut bytes = line.into_bytes();
        bytes.extend_from_slice(if lf_cr { b"\n\r" } else { b"\r\n" });
        bytes.extend(nibbles.iter().map(|n| n & 0x0F));
        prop_assert_eq!(detect(&bytes), Detected::Legacy);
    }

    #[test]
    fn prop_detect_never_v2_on_legacy_bytes(bytes in proptest::collection::vec(0u8..0x80, 0..200)) {
        prop_assert_ne!(detect(&bytes), Detected::V2);
    }
}
