//! Every frame a faulty link breaks is counted by the server, and none is
//! accepted: a virtual robot, its fault injector and a server session wired
//! together without sockets, in simulated time, so each run is exact and
//! repeatable.

use std::time::Duration;

use evobot_proto::fleet::{Fleet, Protocol};
use evobot_proto::robot::{FaultInjector, FaultRates, VirtualFirmware, VirtualRobotConfig};
use evobot_proto::session::{Session, SessionConfig, SessionEvent};
use proptest::prelude::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

struct Run {
    fleet: Fleet,
    firmware: evobot_proto::robot::FirmwareCounts,
    faults: evobot_proto::robot::FaultCounts,
}

/// Run one robot against one server session for `seconds` of simulated
/// time, 1 ms at a time, faults on the uplink.
fn run(protocol: Protocol, rates: FaultRates, seed: u64, seconds: u64) -> Run {
    let mut fw = VirtualFirmware::new(VirtualRobotConfig {
        protocol,
        robot_id: 9,
        seed,
        loop_ms: 5,
        ..VirtualRobotConfig::default()
    })
    .unwrap();
    let mut faults = FaultInjector::new(rates, ChaCha8Rng::seed_from_u64(seed ^ 1)).unwrap();
    let mut session = Session::new(SessionConfig::default(), 500, "sim", Duration::ZERO);
    let mut fleet = Fleet::default();
    let mut robot = None;
    let mut delayed: Vec<(Duration, Vec<u8>)> = Vec::new();
    let mut down = Vec::new();
    for ms in 0..seconds * 1000 {
        let now = Duration::from_millis(ms);
        fw.advance_to(now);
        let mut up = Vec::new();
        while let Some(frame) = fw.poll_transmit() {
            for (at, bytes) in faults.apply(frame, now) {
                if at <= now {
                    up.extend_from_slice(&bytes);
                } else {
                    delayed.push((at, bytes));
                }
            }
        }
        delayed.retain(|(at, bytes)| {
            if *at <= now {
                up.extend_from_slice(bytes);
                false
            } else {
                true
            }
        });
        session.receive(&up, now);
        session.tick(now);
        if ms % 1000 == 500 {
            // Before the robot is identified there is nothing to command.
            let _ = session.send_command(
                evobot_proto::message::Command::SetWheelSpeeds {
                    left_mm_s: 60,
                    right_mm_s: -60,
                    stop_after_ms: 300,
                },
                now,
            );
        }
        while let Some(ev) = session.poll_event() {
            match ev {
                SessionEvent::Identified {
                    robot_id,
                    protocol,
                    name,
                } => {
                    robot = Some(robot_id);
                    fleet.apply(
                        robot_id,
                        evobot_proto::fleet::FleetEvent::Connected { protocol, name },
                        now,
                    );
                }
                SessionEvent::Fleet(e) => fleet.apply(robot.expect("identified first"), e, now),
                SessionEvent::TimedOut | SessionEvent::Closed => {
                    panic!("the link ended at {now:?}")
                }
            }
        }
        down.clear();
        while session.poll_transmit(&mut down) {}
        fw.receive(&down, now);
    }
    Run {
        fleet,
        firmware: fw.counts(),
        faults: faults.counts(),
    }
}

#[test]
fn a_clean_link_delivers_every_frame() {
    for protocol in [Protocol::V2, Protocol::Legacy] {
        let r = run(protocol, FaultRates::none(), 3, 20);
        let id = if protocol == Protocol::V2 { 9 } else { 500 };
        let c = r.fleet.robot(id).unwrap().counters;
        assert_eq!(c.sensor_packets, r.firmware.sensor_frames, "{protocol:?}");
        assert_eq!(
            c.lost + c.rejected.crc + c.rejected.parse + c.rejected.length,
            0
        );
        assert_eq!(c.commands_acked, c.commands_sent, "{protocol:?} {c:?}");
    }
}

proptest! {
    // Each case simulates 10 s of robot time: 16 cases by default,
    // PROPTEST_CASES (cargo xtask proptest) overrides.
    #![proptest_config(ProptestConfig::with_cases(
        std::env::var("PROPTEST_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(16)
    ))]

    /// v2: the frames counted lost by sequence gaps are exactly the broken
    /// ones (those before the first and after the last intact frame are
    /// invisible to any receiver); duplicates and late frames are counted;
    /// every sensor packet accepted was sent.
    #[test]
    fn prop_v2_counts_every_broken_frame_and_accepts_none(
        seed in any::<u64>(),
        corrupt in 0.0..0.1f64,
        drop in 0.0..0.1f64,
        duplicate in 0.0..0.05f64,
        truncate in 0.0..0.05f64,
    ) {
        let rates = FaultRates { corrupt, drop, duplicate, truncate, max_flipped_bits: 16, ..FaultRates::none() };
        let r = run(Protocol::V2, rates, seed, 10);
        let c = r.fleet.robot(9).unwrap().counters;
        let f = r.faults;
        prop_assert_eq!(c.lost, f.broken() - f.leading_broken - f.trailing_broken, "{:?} {:?}", c, f);
        prop_assert_eq!(c.duplicates, f.duplicated);
        prop_assert!(c.sensor_packets <= r.firmware.sensor_frames);
        if f.corrupted + f.truncated > f.leading_broken + f.trailing_broken {
            prop_assert!(c.rejected.total() > 0);
        }
    }

    /// Legacy has no sequence numbers, so a dropped line is invisible; but a
    /// corrupted or cut one is always rejected, never accepted.
    #[test]
    fn prop_legacy_rejects_every_damaged_frame(
        seed in any::<u64>(),
        corrupt in 0.0..0.1f64,
        truncate in 0.0..0.05f64,
    ) {
        let rates = FaultRates { corrupt, truncate, max_flipped_bits: 16, ..FaultRates::none() };
        let r = run(Protocol::Legacy, rates, seed, 10);
        let c = r.fleet.robot(500).unwrap().counters;
        let f = r.faults;
        // The injector also saw the boot banner, which is not a frame: at
        // most one damaged chunk was not a frame.
        let accepted = c.sensor_packets + c.replies;
        let intact = r.firmware.frames + 1 - (f.corrupted + f.truncated);
        prop_assert!(accepted <= intact, "{:?} {:?} {:?}", c, f, r.firmware);
        // Damage leaves rejects behind (adjacent damaged frames may merge
        // into one garbage run, so there can be fewer rejects than frames).
        if f.corrupted + f.truncated > 1 {
            prop_assert!(c.rejected.total() > 0);
        }
    }
}
