//! Property tests of the legacy codec: round trips, quantisation, robustness
//! of the stream decoder (no panic, bounded memory, chunking invariance,
//! resynchronisation) and error detection (single-bit flips, bursts of up to
//! 16 bits).

use evobot_proto::legacy::{
    CommandDecoder, Mode, UplinkDecoder, UplinkLimits, crc16, encode_command, encode_uplink,
};
use evobot_proto::message::{Command, Reply, SensorPacket, Uplink};
use evobot_proto::reject::RejectCounts;
use proptest::prelude::*;

// ---------------------------------------------------------------- strategies

/// A value on the `%.{d}f` grid: k / 10^d, |value| <= 10^9.
fn grid(decimals: u32) -> impl Strategy<Value = f64> {
    let scale = 10i64.pow(decimals);
    (-1_000_000_000 * scale..=1_000_000_000 * scale).prop_map(move |k| k as f64 / scale as f64)
}

fn sensor(
    milli: BoxedStrategy<f64>,
    tenth: BoxedStrategy<f64>,
) -> impl Strategy<Value = SensorPacket> {
    (
        any::<u64>(),
        [milli.clone(), milli],
        any::<[i32; 3]>(),
        [
            tenth.clone(),
            tenth.clone(),
            tenth.clone(),
            tenth.clone(),
            tenth.clone(),
            tenth,
        ],
        any::<[i32; 4]>(),
    )
        .prop_map(|(time_ms, cv, ir_mm, t, em)| SensorPacket {
            time_ms,
            current_ma: cv[0],
            voltage_v: cv[1],
            ir_mm,
            imu_disp: [t[0], t[1]],
            yaw_deg: t[2],
            flow_mm: [t[3], t[4]],
            flow_yaw_deg: t[5],
            encoder: [em[0], em[1]],
            motor: [em[2], em[3]],
        })
}

/// Text the decoder gives back as text: starts with a letter that is not a
/// reserved prefix, no line feed.
fn text() -> impl Strategy<Value = String> {
    "[a-hj-zA-HJ-Z][a-zA-Z0-9 .,:=]{0,40}".prop_filter("typed exact lines", |s| {
        s != "EBOTDEMO"
            && s != "End Connection"
            && !(s.len() >= 2 && &s[1..2] == ";")
            && !s.starts_with("L=")
    })
}

/// Every reply variant, float fields drawn from `milli`.
fn reply(milli: BoxedStrategy<f64>) -> impl Strategy<Value = Reply> {
    prop_oneof![
        Just(Reply::MachineMode),
        Just(Reply::EndConnection),
        Just(Reply::Connection),
        any::<[i32; 3]>().prop_map(|[l, r, t]| Reply::Motor {
            left_mm_s: l,
            right_mm_s: r,
            stop_after_ms: t
        }),
        any::<[i32; 2]>().prop_map(|[l, r]| Reply::MotorScale {
            left_pct: l,
            right_pct: r
        }),
        any::<[i32; 2]>().prop_map(|[a, b]| Reply::EncoderCalibration {
            increment_milli: a,
            wheelbase_milli: b
        }),
        any::<[i32; 3]>().prop_map(|[a, b, c]| Reply::FlowCalibration {
            left_px_per_mm_milli: a,
            right_px_per_mm_milli: b,
            distance_um: c
        }),
        prop::array::uniform6(milli.clone()).prop_map(|v| Reply::Imu {
            acc: [v[0], v[1], v[2]],
            ypr: [v[3], v[4], v[5]]
        }),
        milli.clone().prop_map(Reply::Yaw),
        prop::array::uniform4(milli.clone()).prop_map(Reply::Flow),
        any::<[i32; 5]>().prop_map(Reply::Ir),
        milli.prop_map(Reply::Current),
        text().prop_map(Reply::Text),
    ]
}

fn uplink_with(
    milli: BoxedStrategy<f64>,
    tenth: BoxedStrategy<f64>,
) -> impl Strategy<Value = Uplink> {
    prop_oneof![
        3 => sensor(milli.clone(), tenth).prop_map(Uplink::Sensor),
        2 => reply(milli).prop_map(Uplink::Reply),
    ]
}

/// Messages whose values are all on the printf grid.
fn uplink_on_grid() -> impl Strategy<Value = Uplink> {
    uplink_with(grid(3).boxed(), grid(1).boxed())
}

/// Every command with values the firmware reads and acts on.
fn command() -> impl Strategy<Value = Command> {
    let arg = -9_999_999i32..=99_999_999;
    let pos = 1i32..=99_999_999;
    prop_oneof![
        Just(Command::EnterMachineMode),
        Just(Command::LeaveMachineMode),
        Just(Command::Connect),
        Just(Command::RequestSensors),
        (arg.clone(), arg, 0u32..=99_999_999).prop_map(|(l, r, t)| Command::SetWheelSpeeds {
            left_mm_s: l,
            right_mm_s: r,
            stop_after_ms: t
        }),
        Just(Command::Stop),
        (1i32..=100, 1i32..=100).prop_map(|(l, r)| Command::MotorScale {
            left_pct: l,
            right_pct: r
        }),
        (pos.clone(), pos.clone()).prop_map(|(a, b)| Command::EncoderCalibration {
            increment_milli: a,
            wheelbase_milli: b
        }),
        (pos.clone(), pos.clone(), pos).prop_map(|(a, b, c)| Command::FlowCalibration {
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

// ------------------------------------------------------------------- helpers

fn frame(msg: &Uplink) -> Vec<u8> {
    let mut out = Vec::new();
    encode_uplink(msg, &mut out).expect("encodable");
    out
}

/// Feed `bytes` split at the given cut points (taken modulo the length).
fn decode_split(bytes: &[u8], cuts: &[usize], limits: UplinkLimits) -> (Vec<Uplink>, RejectCounts) {
    let mut dec = UplinkDecoder::new(limits);
    let mut points: Vec<usize> = cuts.iter().map(|c| c % (bytes.len() + 1)).collect();
    points.push(0);
    points.push(bytes.len());
    points.sort_unstable();
    let mut out = Vec::new();
    for w in points.windows(2) {
        dec.feed(&bytes[w[0]..w[1]]);
        assert!(dec.buffered() <= limits.max_buffered());
        out.extend(std::iter::from_fn(|| dec.poll()));
    }
    (out, *dec.rejects())
}

fn decode(bytes: &[u8]) -> (Vec<Uplink>, RejectCounts) {
    decode_split(bytes, &[], UplinkLimits::default())
}

/// A message no test damages, to flush the decoder after a damaged frame.
fn sentinel() -> Uplink {
    Uplink::Reply(Reply::Text("sentinel".into()))
}

/// Decode `damaged` followed by two sentinels: nothing but sentinels may come
/// out, at least one must (resynchronisation), and something is rejected.
fn assert_rejected(damaged: &[u8]) -> Result<(), TestCaseError> {
    let mut wire = damaged.to_vec();
    let s = frame(&sentinel());
    wire.extend_from_slice(&s);
    wire.extend_from_slice(&s);
    let (msgs, rej) = decode(&wire);
    prop_assert!(msgs.iter().all(|m| *m == sentinel()), "accepted {:?}", msgs);
    prop_assert!(!msgs.is_empty());
    prop_assert!(rej.total() >= 1);
    Ok(())
}

/// Whether some suffix of `bytes` that is not all NUL has CRC 0. Such a
/// suffix is invisible to a CRC that starts from 0 (crc(A ++ B) = crc(B)
/// exactly when crc(A) = 0), so garbage ending in one makes the next frame's
/// CRC match with the garbage in front: the one case (probability about
/// 2^-16 for random garbage) in which a frame after garbage is not found.
fn has_crc_zero_suffix(bytes: &[u8]) -> bool {
    (0..bytes.len()).any(|i| {
        let s = &bytes[i..];
        s.iter().any(|&b| b != 0) && crc16(s) == 0
    })
}

fn close(a: f64, b: f64, q: f64) -> bool {
    (a - b).abs() <= q / 2.0 + 1e-9 * a.abs().max(1.0)
}

// ---------------------------------------------------------------- properties

proptest! {
    #[test]
    fn prop_uplink_round_trips_on_the_printf_grid(msg in uplink_on_grid()) {
        let (msgs, rej) = decode(&frame(&msg));
        prop_assert_eq!(rej.total(), 0);
        prop_assert_eq!(msgs, vec![msg]);
    }

    #[test]
    fn prop_arbitrary_values_decode_within_the_quantisation(
        msg in uplink_with((-1e6..1e6f64).boxed(), (-1e6..1e6f64).boxed()),
    ) {
        let (msgs, rej) = decode(&frame(&msg));
        prop_assert_eq!(rej.total(), 0);
        prop_assert_eq!(msgs.len(), 1);
        match (&msg, &msgs[0]) {
            (Uplink::Sensor(a), Uplink::Sensor(b)) => {
                prop_assert_eq!((a.time_ms, a.ir_mm, a.encoder, a.motor), (b.time_ms, b.ir_mm, b.encoder, b.motor));
                prop_assert!(close(a.current_ma, b.current_ma, 1e-3) && close(a.voltage_v, b.voltage_v, 1e-3));
                let ta = [a.imu_disp[0], a.imu_disp[1], a.yaw_deg, a.flow_mm[0], a.flow_mm[1], a.flow_yaw_deg];
                let tb = [b.imu_disp[0], b.imu_disp[1], b.yaw_deg, b.flow_mm[0], b.flow_mm[1], b.flow_yaw_deg];
                for (x, y) in ta.iter().zip(&tb) {
                    prop_assert!(close(*x, *y, 0.1), "{} vs {}", x, y);
                }
            }
            (Uplink::Reply(Reply::Imu { acc, ypr }), Uplink::Reply(Reply::Imu { acc: a2, ypr: y2 })) => {
                for (x, y) in acc.iter().chain(ypr).zip(a2.iter().chain(y2)) {
                    prop_assert!(close(*x, *y, 1e-3));
                }
            }
            (Uplink::Reply(Reply::Flow(f)), Uplink::Reply(Reply::Flow(g))) => {
                for (x, y) in f.iter().zip(g) {
                    prop_assert!(close(*x, *y, 1e-3));
                }
            }
            (Uplink::Reply(Reply::Yaw(x)), Uplink::Reply(Reply::Yaw(y)))
            | (Uplink::Reply(Reply::Current(x)), Uplink::Reply(Reply::Current(y))) => {
                prop_assert!(close(*x, *y, 1e-3));
            }
            (a, b) => prop_assert_eq!(a, b),
        }
    }

    #[test]
    fn prop_commands_round_trip(cmds in prop::collection::vec(command(), 0..20), cuts in prop::collection::vec(any::<usize>(), 0..8)) {
        // Keep the robot in machine mode: mode switches are tested apart.
        let cmds: Vec<Command> = cmds
            .into_iter()
            .filter(|c| !matches!(c, Command::EnterMachineMode | Command::LeaveMachineMode))
            .collect();
        let mut wire = Vec::new();
        for c in &cmds {
            encode_command(c, &mut wire).unwrap();
        }
        let mut dec = CommandDecoder::with_mode(Mode::Machine);
        let mut points: Vec<usize> = cuts.iter().map(|c| c % (wire.len() + 1)).collect();
        points.extend([0, wire.len()]);
        points.sort_unstable();
        for w in points.windows(2) {
            dec.feed(&wire[w[0]..w[1]]);
        }
        let got: Vec<Command> = std::iter::from_fn(|| dec.poll()).collect();
        prop_assert_eq!(got, cmds);
        prop_assert_eq!(dec.rejects().total(), 0);
    }

    #[test]
    fn prop_mode_switches_round_trip(cmd in command()) {
        let mut wire = Vec::new();
        for c in [Command::EnterMachineMode, cmd, Command::LeaveMachineMode] {
            encode_command(&c, &mut wire).unwrap();
        }
        let mut dec = CommandDecoder::new();
        dec.feed(&wire);
        let got: Vec<Command> = std::iter::from_fn(|| dec.poll()).collect();
        let want = match cmd {
            // `&` in machine mode is ignored; `$` leaves early.
            Command::EnterMachineMode => vec![Command::EnterMachineMode, Command::LeaveMachineMode],
            Command::LeaveMachineMode => vec![Command::EnterMachineMode, Command::LeaveMachineMode],
            c => vec![Command::EnterMachineMode, c, Command::LeaveMachineMode],
        };
        prop_assert_eq!(got, want);
        prop_assert_eq!(dec.mode(), Mode::Shell);
    }

    #[test]
    fn prop_arbitrary_bytes_never_panic_and_stay_bounded(
        bytes in prop::collection::vec(any::<u8>(), 0..3000),
        cuts in prop::collection::vec(any::<usize>(), 0..20),
        max_payload in prop_oneof![Just(3usize), Just(16), Just(100), Just(512)],
    ) {
        let limits = UplinkLimits::new(max_payload).unwrap();
        let (_, rej) = decode_split(&bytes, &cuts, limits);
        prop_assert!(rej.bytes_discarded <= bytes.len() as u64);
    }

    #[test]
    fn prop_byte_soup_from_protocol_alphabet_never_panics(
        bytes in prop::collection::vec(prop::sample::select(b"&;\n\r\x00\x0a\x0d\x0f$ 0123456789.-LRt=MKkiyOIE".to_vec()), 0..3000),
        cuts in prop::collection::vec(any::<usize>(), 0..20),
        max_payload in prop_oneof![Just(3usize), Just(40), Just(512)],
    ) {
        let limits = UplinkLimits::new(max_payload).unwrap();
        let whole = decode_split(&bytes, &[], limits);
        let split = decode_split(&bytes, &cuts, limits);
        prop_assert_eq!(format!("{whole:?}"), format!("{split:?}"));
    }

    #[test]
    fn prop_chunking_invariance(
        parts in prop::collection::vec(
            prop_oneof![
                uplink_on_grid().prop_map(|m| frame(&m)),
                (uplink_on_grid(), any::<prop::sample::Index>(), any::<u8>()).prop_map(|(m, i, x)| {
                    let mut f = frame(&m);
                    let n = f.len();
                    f[i.index(n)] ^= x | 1;
                    f
                }),
                prop::collection::vec(any::<u8>(), 0..60),
                (uplink_on_grid(), any::<prop::sample::Index>()).prop_map(|(m, i)| {
                    let f = frame(&m);
                    let n = f.len();
                    f[..i.index(n)].to_vec()
                }),
            ],
            0..25,
        ),
        cuts in prop::collection::vec(any::<usize>(), 0..30),
        max_payload in prop_oneof![Just(64usize), Just(512)],
    ) {
        let bytes = parts.concat();
        let limits = UplinkLimits::new(max_payload).unwrap();
        let whole = decode_split(&bytes, &[], limits);
        let split = decode_split(&bytes, &cuts, limits);
        let mut dec = UplinkDecoder::new(limits);
        let mut single = Vec::new();
        for b in &bytes {
            dec.feed(std::slice::from_ref(b));
            single.extend(std::iter::from_fn(|| dec.poll()));
        }
        // Debug strings compare NaN-free messages exactly.
        prop_assert_eq!(format!("{whole:?}"), format!("{split:?}"));
        prop_assert_eq!(format!("{whole:?}"), format!("{:?}", (single, *dec.rejects())));
    }

    #[test]
    fn prop_valid_frame_after_arbitrary_garbage_is_decoded(
        garbage in prop::collection::vec(any::<u8>(), 0..1500),
        msg in sensor(grid(3).boxed(), grid(1).boxed()).prop_map(Uplink::Sensor),
        cuts in prop::collection::vec(any::<usize>(), 0..10),
    ) {
        let mut wire = garbage.clone();
        wire.extend_from_slice(&frame(&msg));
        let (msgs, _) = decode_split(&wire, &cuts, UplinkLimits::default());
        prop_assert!(msgs.last() == Some(&msg) || has_crc_zero_suffix(&garbage), "{:?}", msgs);
    }

    #[test]
    fn prop_any_frame_after_garbage_ending_in_a_line_feed_is_decoded(
        garbage in prop::collection::vec(any::<u8>(), 0..600),
        msg in uplink_on_grid(),
    ) {
        let mut wire = garbage.clone();
        wire.push(b'\n');
        wire.extend_from_slice(&frame(&msg));
        let (msgs, _) = decode(&wire);
        prop_assert_eq!(msgs.last(), Some(&msg));
    }

    #[test]
    fn prop_machine_mode_after_shell_output_is_decoded(
        shell in "[ -~]{0,200}",
        echo in "[ -~&&[^&]]{0,20}",
    ) {
        let mut wire = shell.into_bytes();
        wire.extend_from_slice(b"\r\n$ ");
        wire.extend_from_slice(echo.as_bytes());
        let prompt_and_echo = wire.len() - 2 - echo.len();
        wire.extend_from_slice(&frame(&Uplink::Reply(Reply::MachineMode)));
        let (msgs, _) = decode(&wire);
        prop_assert!(
            msgs.last() == Some(&Uplink::Reply(Reply::MachineMode))
                || has_crc_zero_suffix(&wire[prompt_and_echo..wire.len() - 9]),
            "{:?}", msgs
        );
    }

    #[test]
    fn prop_every_single_bit_flip_is_rejected(msg in uplink_on_grid()) {
        let good = frame(&msg);
        for bit in 0..good.len() * 8 {
            let mut bad = good.clone();
            bad[bit / 8] ^= 0x80 >> (bit % 8);
            assert_rejected(&bad)?;
        }
    }

    #[test]
    fn prop_bursts_of_up_to_16_bits_are_rejected(
        msg in uplink_on_grid(),
        start in any::<prop::sample::Index>(),
        len in 1usize..=16,
        inner in any::<u16>(),
    ) {
        let good = frame(&msg);
        // Payload and CRC nibbles: everything but the closing "\r\n".
        let bits = (good.len() - 2) * 8;
        let first = start.index(bits - len + 1);
        // A burst flips its first and last bit and any bits between.
        let mut pattern = vec![false; len];
        pattern[0] = true;
        pattern[len - 1] = true;
        for (i, p) in pattern.iter_mut().enumerate().take(len - 1).skip(1) {
            *p = inner >> i & 1 == 1;
        }
        let mut bad = good.clone();
        for (i, flip) in pattern.iter().enumerate() {
            if *flip {
                let bit = first + i;
                bad[bit / 8] ^= 0x80 >> (bit % 8);
            }
        }
        assert_rejected(&bad)?;
    }

    #[test]
    fn prop_command_decoder_never_panics_and_is_chunking_invariant(
        bytes in prop::collection::vec(prop_oneof![any::<u8>(), prop::sample::select(b"&$w;M,K;kx\r-0123456789?AsIcYO".to_vec())], 0..2000),
        cuts in prop::collection::vec(any::<usize>(), 0..20),
    ) {
        let run = |points: &[usize]| {
            let mut dec = CommandDecoder::new();
            let mut out = Vec::new();
            for w in points.windows(2) {
                dec.feed(&bytes[w[0]..w[1]]);
                out.extend(std::iter::from_fn(|| dec.poll()));
            }
            (out, *dec.rejects(), dec.shell_bytes(), dec.mode())
        };
        let mut points: Vec<usize> = cuts.iter().map(|c| c % (bytes.len() + 1)).collect();
        points.extend([0, bytes.len()]);
        points.sort_unstable();
        prop_assert_eq!(run(&[0, bytes.len()]), run(&points));
    }

    #[test]
    fn prop_timeouts_never_panic(
        ops in prop::collection::vec(prop_oneof![
            prop::collection::vec(any::<u8>(), 0..8).prop_map(Some),
            Just(None),
        ], 0..200),
    ) {
        let mut dec = CommandDecoder::with_mode(Mode::Machine);
        for op in ops {
            match op {
                Some(bytes) => dec.feed(&bytes),
                None => dec.timeout(),
            }
            while dec.poll().is_some() {}
        }
    }
}
