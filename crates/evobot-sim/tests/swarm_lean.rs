//! The reduced-fidelity swarm model, [`Fidelity::Lean`] (issue 12): its
//! invariants (no overlap after any step, every body in the free space),
//! determinism for 1 and 2 threads, its pinned golden traces, what it keeps
//! of the firmware model (encoders, slip cue, IR, obstacle stop, packets)
//! and how close its motion is to the firmware model's.

mod common;

use common::{assert_no_overlap, command, crowd};
use evobot_sim::evobot::arena::Arena;
use evobot_sim::evobot::kinematics::Pose;
use evobot_sim::swarm::{
    Fidelity, IrSampling, LeanParams, Swarm, SwarmError, SwarmParams, SwarmReading,
};
use proptest::prelude::*;
use rl_core::ParamError;
use rl_core::seed::Seed;

fn lean(mut p: SwarmParams) -> SwarmParams {
    p.fidelity = Fidelity::lean();
    p
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]

    /// No two bodies overlap and every body stays in the free space after
    /// every step, for crowds pushing (obstacle stop off) or not, any step
    /// length up to 0.5 s (turns beyond the polynomial's range too), and
    /// ideal or lagged speed tracking.
    #[test]
    fn prop_lean_no_overlap_inside_the_free_space_after_any_step(
        seed in 0u64..1_000_000,
        n in 2usize..80,
        side in 700.0f64..2500.0,
        dt in 0.01f64..0.5,
        push in any::<bool>(),
        ideal in any::<bool>(),
        every_step in any::<bool>(),
    ) {
        let mut params = SwarmParams::default();
        params.robot.obstacle_stop.enabled = !push;
        params.fidelity = Fidelity::Lean(LeanParams {
            speed_time_constant_ms: if ideal { 0.0 } else { 100.0 },
        });
        if every_step {
            params.ir_sampling = IrSampling::EveryStep;
        }
        let mut s = crowd(params, n, side, seed);
        prop_assume!(s.len() >= 2);
        assert_no_overlap(&s)?;
        let mut rng = Seed::root(seed).child("commands").rng();
        for k in 0..40 {
            command(&mut s, &mut rng, k);
            s.step(dt).unwrap();
            assert_no_overlap(&s)?;
        }
    }

    /// Lean's kinematics: the chord is at most the mean tread travel, the
    /// heading turns by the treads' difference over the wheelbase (eq.
    /// A.1, blocked or not), and the encoders are the floor of 10.6 counts
    /// per mm of the treads' travel (no slip noise in Lean).
    #[test]
    fn prop_lean_odometry_bounds_hold(seed in 0u64..1_000_000, n in 1usize..30) {
        let mut params = lean(SwarmParams::default());
        params.robot.obstacle_stop.enabled = false;
        common::check_odometry(params, n, seed)?;
    }
}

/// [`common::trace`] of a Lean swarm.
fn trace(threads: usize, seed: u64, n: usize, steps: usize) -> (Vec<[u64; 3]>, String) {
    common::trace(lean(SwarmParams::default()), threads, seed, n, steps)
}

#[test]
fn lean_one_and_two_threads_give_the_same_swarm_bit_for_bit() {
    common::assert_thread_count_invariance(lean(SwarmParams::default()));
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(4))]

    #[test]
    fn prop_lean_same_seed_same_swarm_for_1_and_2_threads(seed in 0u64..1_000_000, n in 260usize..600) {
        let (a, pa) = trace(1, seed, n, 8);
        let (b, pb) = trace(2, seed, n, 8);
        prop_assert!(a == b);
        prop_assert!(pa == pb);
    }
}

/// The default time constant is the firmware model's closed speed loop's
/// 63 % rise time (a step of the set-point from rest, noise-free), within
/// 20 %: a Lean robot gets up to speed about as fast.
#[test]
fn lean_tracking_matches_the_speed_loop() {
    for target in [60, 100, 150] {
        let mut p = SwarmParams::noiseless();
        p.robot.obstacle_stop.enabled = false;
        let mut s = Swarm::new(p, Arena::new(20_000.0, 20_000.0).unwrap(), Seed::root(1)).unwrap();
        s.add_robot(Pose::new(10_000.0, 10_000.0, 0.0)).unwrap();
        s.set_wheel_speeds(0, target, target).unwrap();
        let dt = 0.002;
        let mut last = 0.0;
        let mut rise = None;
        for k in 1..=1000 {
            s.step(dt).unwrap();
            let w = s.wheel_travel_mm(0).unwrap()[0];
            let v = (w - last) / dt;
            last = w;
            if rise.is_none() && v >= 0.632 * f64::from(target) {
                rise = Some(k as f64 * dt * 1000.0);
            }
        }
        let rise = rise.expect("the loop reaches its set-point");
        let tau = LeanParams::default().speed_time_constant_ms;
        assert!(
            (rise - tau).abs() <= 0.2 * tau,
            "{target} mm/s: firmware rise {rise} ms, lean tau {tau} ms"
        );
    }
}

/// Lean and firmware robots, same command, noise-free, no contact: after
/// 3 s their poses agree to a few mm (the speed loop's transient and its
/// integer outputs are what differ), and the Lean robot's motor outputs are
/// the firmware loop's steady ones to within its integer dither.
#[test]
fn a_lean_robot_drives_like_the_firmware_robot() {
    let start = Pose::new(1000.0, 1000.0, 0.3);
    let mut poses = Vec::new();
    let mut outputs = Vec::new();
    for fidelity in [Fidelity::Firmware, Fidelity::lean()] {
        let mut p = SwarmParams::noiseless();
        p.robot.obstacle_stop.enabled = false;
        p.fidelity = fidelity;
        let mut s = Swarm::new(p, Arena::new(3000.0, 3000.0).unwrap(), Seed::root(1)).unwrap();
        s.add_robot(start).unwrap();
        s.set_wheel_speeds(0, 120, 80).unwrap();
        for _ in 0..60 {
            s.step(0.05).unwrap();
        }
        poses.push(s.pose(0).unwrap());
        outputs.push(s.motor_outputs(0).unwrap());
    }
    let (a, b) = (poses[0], poses[1]);
    let gap = ((a.x - b.x).powi(2) + (a.y - b.y).powi(2)).sqrt();
    println!(
        "firmware {a:?} lean {b:?}: {gap} mm, {} rad apart; outputs {outputs:?}",
        a.theta - b.theta
    );
    assert!(gap < 10.0, "firmware {a:?} lean {b:?}");
    // The firmware robot turns 1.26 rad, 3 % more than the set-points
    // give without any lag (its loop overshoots); Lean 1.18 rad, the
    // set-points less its 100 ms lag.
    assert!((a.theta - b.theta).abs() < 0.1, "firmware {a:?} lean {b:?}");
    let moved = ((b.x - start.x).powi(2) + (b.y - start.y).powi(2)).sqrt();
    assert!(moved > 200.0 && b.theta < start.theta - 1.0, "{moved}");
    for side in 0..2 {
        assert!(
            (outputs[0][side] - outputs[1][side]).abs() <= 2,
            "{outputs:?}"
        );
    }
}

/// A long run of a spinning Lean robot: the heading vector (seen through
/// the IR ray directions) keeps following the pose's exact heading, so a
/// wall straight ahead is read the same as by the firmware model.
#[test]
fn a_spinning_lean_robot_keeps_its_heading() {
    let mut p = lean(SwarmParams::noiseless());
    p.robot.obstacle_stop.enabled = false;
    p.ir_sampling = IrSampling::EveryStep;
    let mut s = Swarm::new(p, Arena::new(3000.0, 3000.0).unwrap(), Seed::root(3)).unwrap();
    s.add_robot(Pose::new(1500.0, 1500.0, 0.1)).unwrap();
    s.set_wheel_speeds(0, -97, 103).unwrap();
    for _ in 0..20_000 {
        s.step(0.05).unwrap();
    }
    // Stop and read: the IR of the firmware model from the same pose.
    s.stop(0).unwrap();
    for _ in 0..20 {
        s.step(0.05).unwrap();
    }
    let pose = s.pose(0).unwrap();
    assert!(pose.theta.abs() > 100.0, "it spun: {pose:?}");
    let mut f = Swarm::new(
        SwarmParams {
            fidelity: Fidelity::Firmware,
            ..s.params().to_owned()
        },
        s.arena().clone(),
        Seed::root(3),
    )
    .unwrap();
    f.add_robot(pose).unwrap();
    assert_eq!(s.ir_all(0).unwrap(), f.ir_all(0).unwrap());
    let turns = 8;
    // And from poses facing walls at several headings (a reading exists).
    for k in 0..turns {
        let theta = pose.theta + f64::from(k) * std::f64::consts::TAU / f64::from(turns);
        let mut a = Swarm::new(*s.params(), s.arena().clone(), Seed::root(4)).unwrap();
        let mut b = Swarm::new(*f.params(), f.arena().clone(), Seed::root(4)).unwrap();
        a.add_robot(Pose::new(300.0, 300.0, theta)).unwrap();
        b.add_robot(Pose::new(300.0, 300.0, theta)).unwrap();
        assert_eq!(
            a.ir_all(0).unwrap(),
            b.ir_all(0).unwrap(),
            "heading {theta}"
        );
    }
}

/// Pushing a robot against a wall: the treads turn (encoders count), the
/// body stands (blocked, optical flow near zero), as in the firmware model.
#[test]
fn a_blocked_lean_robot_counts_encoders_but_its_flow_stays_still() {
    let mut p = lean(SwarmParams::noiseless());
    p.robot.obstacle_stop.enabled = false;
    let mut s = Swarm::new(p, Arena::new(2000.0, 2000.0).unwrap(), Seed::root(2)).unwrap();
    s.add_robot(Pose::new(1800.0, 1000.0, 0.0)).unwrap();
    s.set_wheel_speeds(0, 100, 100).unwrap();
    let mut packets: Vec<SwarmReading> = Vec::new();
    for _ in 0..80 {
        s.step(0.05).unwrap();
        packets.extend_from_slice(s.packets());
    }
    let pose = s.pose(0).unwrap();
    assert!(pose.x <= 1940.0 && pose.x > 1939.9, "{pose:?}");
    assert!(s.is_blocked(0).unwrap());
    let e = s.encoder_counts(0).unwrap();
    assert!(e[0] > 3500 && e[1] > 3500, "{e:?}");
    let last = packets.last().expect("packets");
    assert_eq!(last.readings.flow_dy_mm, 0.0);
    // The side sensors see the wall; the centre one, pressed against it,
    // is inside the sensor's fold and reads none (as the firmware model).
    assert!(last.readings.ir_left_mm > 0 && last.readings.ir_right_mm > 0);
    assert!(last.readings.encoder_left > 3500);
    assert!(last.readings.motor_left > 0 && last.readings.current_ma > 0.0);
    // Flow summed over the packets is the distance driven before contact.
    let flow: f64 = packets.iter().map(|q| q.readings.flow_dy_mm).sum();
    assert!((flow - 140.0).abs() < 2.0, "{flow}");
}

/// The firmware's obstacle stop works in Lean: a robot driving at
/// another stops short of it on its IR reading.
#[test]
fn the_obstacle_stop_halts_a_lean_robot() {
    let mut s = Swarm::new(
        lean(SwarmParams::noiseless()),
        Arena::thesis(),
        Seed::root(1),
    )
    .unwrap();
    s.add_robot(Pose::new(500.0, 900.0, 0.0)).unwrap();
    s.add_robot(Pose::new(1100.0, 900.0, 0.0)).unwrap();
    s.set_wheel_speeds(0, 100, 100).unwrap();
    for _ in 0..200 {
        s.step(0.05).unwrap();
    }
    let gap = s.pose(1).unwrap().x - s.pose(0).unwrap().x;
    assert!(gap > 120.0 && gap < 400.0, "{gap}");
    assert_eq!(s.motor_outputs(0).unwrap(), [0, 0]);
    assert!(!s.is_blocked(0).unwrap());
}

/// Packets keep each robot's own schedule (50-100 ms on its clock) and
/// every field's noise.
#[test]
fn lean_packets_come_every_50_to_100_ms_with_noise() {
    let mut s = Swarm::new(lean(SwarmParams::default()), Arena::thesis(), Seed::root(9)).unwrap();
    s.scatter(20, &mut Seed::root(9).child("place").rng())
        .unwrap();
    for i in 0..s.len() {
        s.set_wheel_speeds(i, 80, 90).unwrap();
    }
    let mut last = vec![None; s.len()];
    let mut count = 0;
    let mut noisy = false;
    for _ in 0..200 {
        s.step(0.01).unwrap();
        for q in s.packets() {
            if let Some(t) = last[q.robot] {
                let gap = q.world_time_ms - t;
                assert!((49.0..=111.0).contains(&gap), "{gap}");
            }
            last[q.robot] = Some(q.world_time_ms);
            noisy |= q.readings.current_ma.fract() != 0.0 && q.gyro_z_deg_s != 0.0;
            count += 1;
        }
    }
    assert!(count > 20 * 20, "{count}");
    assert!(noisy);
}

#[test]
fn bad_lean_parameters_get_typed_errors() {
    for v in [-1.0, f64::NAN, f64::INFINITY] {
        let p = SwarmParams {
            fidelity: Fidelity::Lean(LeanParams {
                speed_time_constant_ms: v,
            }),
            ..SwarmParams::default()
        };
        let e = Swarm::new(p, Arena::thesis(), Seed::root(0));
        assert!(
            matches!(
                e,
                Err(SwarmError::Param(
                    ParamError::OutOfRange { .. } | ParamError::NotFinite { .. }
                ))
            ),
            "{v}: {e:?}"
        );
    }
    // And Lean is off unless asked for; it survives serde.
    assert_eq!(SwarmParams::default().fidelity, Fidelity::Firmware);
    let p = lean(SwarmParams::default());
    let back: SwarmParams = serde_json::from_str(&serde_json::to_string(&p).unwrap()).unwrap();
    assert_eq!(back, p);
}

/// The Lean step must keep giving, bit for bit, the trajectories, counts,
/// IR readings and packets of its first version. Like
/// `tests/swarm_golden.rs` it is pinned to x86-64 Linux with glibc's libm
/// (Lean still calls `exp` once per step and `sin_cos` at packets), so
/// it is ignored by default: run it with `--ignored` after changing the
/// step.
#[test]
#[ignore = "pinned to x86-64 glibc libm; run after changing the Lean step"]
fn the_lean_step_gives_its_golden_trace() {
    let got = common::golden_runs(lean(SwarmParams::default()));
    println!("{got:#x?}");
    assert_eq!(got, LEAN_GOLDEN);
}

/// Taken from the first version of the Lean step (2026-12-15).
const LEAN_GOLDEN: [u64; 5] = [
    0xecd0_387a_8c7f_0991,
    0x3694_0532_6405_fe85,
    0x71e8_f785_2d10_f8c8,
    0xb3a1_e4cc_b997_3072,
    0x0742_a2a3_ffb5_917d,
];
