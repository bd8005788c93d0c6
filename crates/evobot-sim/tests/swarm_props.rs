//! Invariants of the swarm simulator (issue 12), as property tests: no two
//! bodies overlap and none leaves the arena after any step; the odometry
//! and energy bounds of the model; the same seed gives the same swarm bit
//! for bit on 1 and 2 threads.

mod common;

use common::{assert_no_overlap, command, crowd};
use evobot_sim::evobot::arena::Obstacle;
use evobot_sim::geometry::{Circle, Vec2};
use evobot_sim::swarm::{IrSampling, SwarmParams};
use proptest::prelude::*;
use rl_core::seed::Seed;

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]

    #[test]
    fn prop_no_two_robots_overlap_after_any_step(
        seed in 0u64..1_000_000,
        n in 2usize..60,
        side in 700.0f64..2500.0,
        dt in 0.01f64..0.2,
        push in any::<bool>(),
    ) {
        let mut params = SwarmParams::default();
        // Without the obstacle stop robots push into each other.
        params.robot.obstacle_stop.enabled = !push;
        let mut s = crowd(params, n, side, seed);
        prop_assume!(s.len() >= 2);
        assert_no_overlap(&s)?;
        let mut rng = Seed::root(seed).child("commands").rng();
        for k in 0..40 {
            command(&mut s, &mut rng, k);
            s.step(dt).unwrap();
            assert_no_overlap(&s)?;
            for p in s.poses() {
                prop_assert!(p.is_finite());
            }
        }
    }

    /// Noise-free: the body never moves further than its treads drove
    /// (a step's chord is at most the mean tread travel), the encoders
    /// are the floor of 10.6 counts per mm of travel, and the heading turns
    /// by the treads' difference over the wheelbase.
    #[test]
    fn prop_odometry_bounds_hold(seed in 0u64..1_000_000, n in 1usize..30) {
        let mut params = SwarmParams::noiseless();
        params.robot.obstacle_stop.enabled = false;
        common::check_odometry(params, n, seed)?;
    }

    /// The battery only drains, at least the idle draw and at most the
    /// draw of both motors at full duty.
    #[test]
    fn prop_energy_bounds_hold(seed in 0u64..1_000_000, n in 1usize..20) {
        let params = SwarmParams::default();
        let power = params.robot.power;
        let mut s = crowd(params, n, 1500.0, seed);
        prop_assume!(!s.is_empty());
        let mut rng = Seed::root(seed).child("commands").rng();
        let mut last = vec![0.0; s.len()];
        for k in 0..30 {
            command(&mut s, &mut rng, k);
            s.step(0.05).unwrap();
            let hours = s.time_s() / 3600.0;
            for (i, prev) in last.iter_mut().enumerate() {
                let used = s.used_mah(i).unwrap();
                prop_assert!(used >= *prev);
                prop_assert!(used >= power.idle_ma * hours * (1.0 - 1e-9));
                prop_assert!(used <= power.current_ma(1.0, 1.0) * hours * (1.0 + 1e-9));
                *prev = used;
            }
        }
    }
}

/// Noise-free IR readings of every robot equal a brute-force cast from
/// each sensor's mount point against the walls, the obstacles and every
/// other body (within one mm: the swarm casts robots from the centre, a
/// rounding apart).
#[test]
fn ir_readings_equal_brute_force_casts() {
    let params = SwarmParams {
        ir_sampling: IrSampling::EveryStep,
        ..SwarmParams::noiseless()
    };
    for seed in 0..4 {
        let mut s = crowd(params, 300, 3000.0, seed);
        let mut rng = Seed::root(seed).child("commands").rng();
        let mut seen_robot = 0;
        for k in 0..10 {
            command(&mut s, &mut rng, k);
            s.step(0.05).unwrap();
            let ir = params.robot.ir;
            let r = params.robot.body_radius_mm;
            for (i, p) in s.poses().iter().enumerate() {
                let got = s.ir_mm(i).unwrap();
                for (k, a) in ir.angles_deg.iter().enumerate() {
                    let d = Vec2::from_angle(p.theta + a.to_radians());
                    let o = Vec2::new(p.x, p.y).along(d, ir.mount_radius_mm);
                    let mut t = s.arena().cast_along(o, d);
                    let mut by_robot = false;
                    for (j, q) in s.poses().iter().enumerate() {
                        if j == i {
                            continue;
                        }
                        let disc = Obstacle::Disc(Circle {
                            centre: Vec2::new(q.x, q.y),
                            radius: r,
                        });
                        if let Some(h) = disc.ray_hit(o, d)
                            && h < t
                        {
                            t = h;
                            by_robot = true;
                        }
                    }
                    let want = ir.read(t, &mut Seed::root(0).rng());
                    assert!(
                        (got[k] - want).abs() <= 1,
                        "robot {i} sensor {k}: {} vs {want}",
                        got[k]
                    );
                    seen_robot += usize::from(by_robot && want > 0);
                }
            }
        }
        assert!(seen_robot > 100, "{seen_robot}");
    }
}

/// [`common::trace`] of a firmware-model swarm.
fn trace(threads: usize, seed: u64, n: usize, steps: usize) -> (Vec<[u64; 3]>, String) {
    common::trace(SwarmParams::default(), threads, seed, n, steps)
}

#[test]
fn one_and_two_threads_give_the_same_swarm_bit_for_bit() {
    common::assert_thread_count_invariance(SwarmParams::default());
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(6))]

    #[test]
    fn prop_same_seed_same_swarm_for_1_and_2_threads(seed in 0u64..1_000_000, n in 200usize..600) {
        let (a, pa) = trace(1, seed, n, 8);
        let (b, pb) = trace(2, seed, n, 8);
        prop_assert!(a == b);
        prop_assert!(pa == pb);
    }
}
