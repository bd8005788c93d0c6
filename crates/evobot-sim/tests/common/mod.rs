//! Helpers shared by the swarm tests (`swarm_props.rs`, `swarm_lean.rs`,
//! `swarm_golden.rs`): the crowded arena, random commands, the overlap
//! check, the 1-versus-2-thread trace and the golden digests. Each test
//! binary uses part of them.
#![allow(dead_code)]

use evobot_sim::evobot::arena::{Arena, Obstacle};
use evobot_sim::evobot::kinematics::Pose;
use evobot_sim::geometry::{Circle, Rect, Vec2};
use evobot_sim::swarm::scenario::{self, IrReflex};
use evobot_sim::swarm::{IrSampling, Swarm, SwarmParams};
use proptest::prelude::*;
use rand::RngExt;
use rl_core::seed::Seed;

/// A crowded arena of side `side` mm with a box and a disc, `n` robots
/// scattered from `seed` (a crowded arena may take fewer: the properties
/// hold for any count).
pub fn crowd(params: SwarmParams, n: usize, side: f64, seed: u64) -> Swarm {
    let arena = Arena::new(side, side)
        .unwrap()
        .with_obstacle(Obstacle::Box(Rect::new(
            side * 0.3,
            side * 0.3,
            side * 0.4,
            side * 0.6,
        )))
        .unwrap()
        .with_obstacle(Obstacle::Disc(Circle::new(side * 0.7, side * 0.7, 80.0)))
        .unwrap();
    let mut s = Swarm::new(params, arena, Seed::root(seed)).unwrap();
    let _ = s.scatter(n, &mut Seed::root(seed).child("place").rng());
    s
}

/// Every seventh robot (rotating with `step`) gets random tread speeds in
/// +-200 mm/s.
pub fn command(s: &mut Swarm, rng: &mut impl rand::Rng, step: usize) {
    for i in 0..s.len() {
        if (step + i) % 7 == 0 {
            let l = rng.random_range(-200..=200);
            let r = rng.random_range(-200..=200);
            s.set_wheel_speeds(i, l, r).unwrap();
        }
    }
}

/// Every pose is finite, every body in the free space, and no two bodies
/// overlap. Touching is allowed: the simulator's test is `dx^2 + dy^2 >=
/// (2r)^2` (`hypot` may round a touching pair's distance a hair below 2r).
pub fn assert_no_overlap(s: &Swarm) -> Result<(), TestCaseError> {
    let r = s.params().robot.body_radius_mm;
    let poses = s.poses();
    for (i, a) in poses.iter().enumerate() {
        prop_assert!(a.is_finite());
        prop_assert!(
            s.arena().body_is_free(Vec2::new(a.x, a.y), r),
            "robot {} left the free space: {:?}",
            i,
            a
        );
        for (j, b) in poses.iter().enumerate().skip(i + 1) {
            let (dx, dy) = (a.x - b.x, a.y - b.y);
            let d2 = dx * dx + dy * dy;
            prop_assert!(
                d2 >= 4.0 * r * r,
                "robots {} and {} overlap: {} mm",
                i,
                j,
                d2.sqrt()
            );
        }
    }
    Ok(())
}

/// The odometry bounds of a noise-free step (`params` should have no slip
/// noise and the obstacle stop off), 30 steps of a crowd of `n` in a 1.2 m
/// arena: the body never moves further than its treads drove (a step's
/// chord is at most the mean tread travel), the heading turns by the
/// treads' difference over the wheelbase (eq. A.1, blocked or not: the
/// body is a disc), and the encoders are the floor of 10.6 counts per mm
/// of travel.
pub fn check_odometry(params: SwarmParams, n: usize, seed: u64) -> Result<(), TestCaseError> {
    let mut s = crowd(params, n, 1200.0, seed);
    prop_assume!(!s.is_empty());
    let mut rng = Seed::root(seed).child("commands").rng();
    for k in 0..30 {
        command(&mut s, &mut rng, k);
        let before: Vec<(Pose, [f64; 2])> = (0..s.len())
            .map(|i| (s.pose(i).unwrap(), s.wheel_travel_mm(i).unwrap()))
            .collect();
        s.step(0.05).unwrap();
        for (i, (p0, w0)) in before.iter().enumerate() {
            let p1 = s.pose(i).unwrap();
            let w1 = s.wheel_travel_mm(i).unwrap();
            let mean = ((w1[0] - w0[0]) + (w1[1] - w0[1])) / 2.0;
            let chord = Vec2::new(p0.x, p0.y).distance(Vec2::new(p1.x, p1.y));
            prop_assert!(
                chord <= mean.abs() + 1e-9,
                "robot {}: chord {} travel {}",
                i,
                chord,
                mean
            );
            let turn = ((w1[1] - w0[1]) - (w1[0] - w0[0])) / s.params().robot.wheelbase_mm;
            prop_assert!((p1.theta - p0.theta - turn).abs() < 1e-9);
            let e = s.encoder_counts(i).unwrap();
            prop_assert_eq!(e[0], (w1[0] * 10.6).floor() as i32);
            prop_assert_eq!(e[1], (w1[1] * 10.6).floor() as i32);
        }
    }
    Ok(())
}

/// 1000 robots (more than the 256 stepped on the calling thread, so every
/// parallel phase is split) for 30 steps on 1 and on 2 threads: the same
/// poses, packets and IR readings bit for bit (the debug form prints every
/// f64 exactly; NaN would compare unequal with ==), and another seed gives
/// another swarm.
pub fn assert_thread_count_invariance(params: SwarmParams) {
    let (a, pa) = trace(params, 1, 5, 1000, 30);
    let (b, pb) = trace(params, 2, 5, 1000, 30);
    assert_eq!(a.len(), 30 * 1000);
    assert!(a == b, "poses differ between 1 and 2 threads");
    assert!(pa.contains("SwarmReading"));
    assert!(pa == pb, "packets or IR differ between 1 and 2 threads");
    let (c, _) = trace(params, 2, 6, 1000, 3);
    assert!(c[..3000] != a[..3000]);
}

/// Runs a crowd of `n` robots in a 6 m arena (IR every step) for `steps`
/// on a pool of `threads`: every pose's bits, and the exact text of every
/// packet and IR reading (the debug form prints every f64 exactly).
pub fn trace(
    params: SwarmParams,
    threads: usize,
    seed: u64,
    n: usize,
    steps: usize,
) -> (Vec<[u64; 3]>, String) {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| {
        let params = SwarmParams {
            ir_sampling: IrSampling::EveryStep,
            ..params
        };
        let mut s = crowd(params, n, 6000.0, seed);
        let mut rng = Seed::root(seed).child("commands").rng();
        let mut poses = Vec::new();
        let mut rest = String::new();
        for k in 0..steps {
            command(&mut s, &mut rng, k);
            s.step(0.05).unwrap();
            poses.extend(
                s.poses()
                    .iter()
                    .map(|p| [p.x.to_bits(), p.y.to_bits(), p.theta.to_bits()]),
            );
            rest.push_str(&format!("{:?}", s.packets()));
            for i in 0..s.len() {
                rest.push_str(&format!("{:?}", s.ir_mm(i).unwrap()));
            }
        }
        (poses, rest)
    })
}

// ---- golden traces ----

/// The FNV-1a offset basis.
const FNV_START: u64 = 0xcbf2_9ce4_8422_2325;

/// FNV-1a over the exact (shortest round-trip) text of every value.
fn fnv(h: &mut u64, s: &str) {
    for b in s.bytes() {
        *h ^= u64::from(b);
        *h = h.wrapping_mul(0x100_0000_01b3);
    }
}

/// Folds every pose, packet, encoder count, IR reading and blocked flag
/// into `h`.
fn digest(s: &Swarm, h: &mut u64) {
    fnv(h, &format!("{:?}", s.poses()));
    fnv(h, &format!("{:?}", s.packets()));
    for i in 0..s.len() {
        let e = s.encoder_counts(i).unwrap();
        let ir = s.ir_mm(i).unwrap();
        fnv(h, &format!("{e:?}{ir:?}{}", s.is_blocked(i).unwrap()));
    }
}

/// The benchmark's swarm and controller ([`scenario`], seed 12) for
/// `steps` of 50 ms: the digest of every step.
pub fn bench_like(params: SwarmParams, n: usize, steps: usize) -> u64 {
    let mut s = scenario::open_arena_swarm(params, n, 12).unwrap();
    let reflex = IrReflex::default();
    let mut h = FNV_START;
    for _ in 0..steps {
        reflex.command(&mut s).unwrap();
        s.step(0.05).unwrap();
        digest(&s, &mut h);
    }
    h
}

/// A crowd pushing in every direction around a box and a disc, with the
/// obstacle stop off so that bodies press on each other, steps of 50 and
/// 31 ms: the digest of every step.
pub fn pushing_crowd(mut params: SwarmParams, seed: u64, n: usize, steps: usize) -> u64 {
    let side = 2500.0;
    params.robot.obstacle_stop.enabled = false;
    let arena = Arena::new(side, side)
        .unwrap()
        .with_obstacle(Obstacle::Box(Rect::new(750.0, 750.0, 1000.0, 1500.0)))
        .unwrap()
        .with_obstacle(Obstacle::Disc(Circle::new(1750.0, 1750.0, 80.0)))
        .unwrap();
    let mut s = Swarm::new(params, arena, Seed::root(seed)).unwrap();
    let _ = s.scatter(n, &mut Seed::root(seed).child("place").rng());
    let mut rng = Seed::root(seed).child("commands").rng();
    let mut h = FNV_START;
    for step in 0..steps {
        for i in 0..s.len() {
            if (step + i) % 5 == 0 {
                let l = rng.random_range(-250..=250);
                let r = rng.random_range(-250..=250);
                s.set_wheel_speeds(i, l, r).unwrap();
            }
        }
        s.step(if step % 3 == 0 { 0.05 } else { 0.031 }).unwrap();
        digest(&s, &mut h);
    }
    h
}

/// The five golden runs for `params` (its fidelity; the sampling is set
/// per run): the benchmark's 1000-robot swarm with IR every step and at
/// packets, 40 robots, and two pushing crowds.
pub fn golden_runs(params: SwarmParams) -> [u64; 5] {
    let with = |ir_sampling| SwarmParams {
        ir_sampling,
        ..params
    };
    [
        bench_like(with(IrSampling::EveryStep), 1000, 60),
        bench_like(with(IrSampling::AtPackets), 1000, 60),
        bench_like(with(IrSampling::EveryStep), 40, 100),
        pushing_crowd(params, 1, 400, 120),
        pushing_crowd(params, 2, 150, 120),
    ]
}
