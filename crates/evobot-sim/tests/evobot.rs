//! The simulated EvoBot: eq. A.1 kinematics, the firmware's speed loop,
//! timer and obstacle stop, the sensors, determinism and parameter checks.

use evobot_sim::evobot::arena::{Arena, Obstacle};
use evobot_sim::evobot::firmware::{LEFT, RIGHT};
use evobot_sim::evobot::ir::{IR_MAX_MM, IrParams, ir_mm};
use evobot_sim::evobot::kinematics::{Pose, integrate, wrap_degrees};
use evobot_sim::evobot::reckon::FlowCalibration;
use evobot_sim::evobot::{EvoBotError, EvoBotParams, Readings, VirtualEvoBot};
use evobot_sim::geometry::Circle;
use proptest::prelude::*;
use rl_core::ParamError;
use rl_core::seed::Seed;
use std::f64::consts::PI;

const SIDE: f64 = Arena::THESIS_SIDE_MM;

fn bot_at(params: EvoBotParams, pose: Pose) -> VirtualEvoBot {
    VirtualEvoBot::new(params, Arena::thesis(), pose).expect("valid robot")
}

/// A robot in a 10 m arena, far from every wall.
fn roomy(params: EvoBotParams) -> VirtualEvoBot {
    let arena = Arena::new(10_000.0, 10_000.0).unwrap();
    VirtualEvoBot::new(params, arena, Pose::new(5_000.0, 5_000.0, 0.0)).unwrap()
}

/// Facing +x with the centre IR sensor `d` mm from the east wall.
fn facing_wall(params: EvoBotParams, d: f64) -> VirtualEvoBot {
    let x = SIDE - params.ir.mount_radius_mm - d;
    bot_at(params, Pose::new(x, SIDE / 2.0, 0.0))
}

fn heading_change(a: Pose, b: Pose) -> f64 {
    b.theta - a.theta
}

// ---- kinematics (eq. A.1) ------------------------------------------------

#[test]
fn straight_line_at_equal_speeds_covers_v_t() {
    let p = integrate(Pose::new(10.0, 20.0, 0.7), 120.0, 120.0, 98.0, 2.5);
    assert!((p.x - (10.0 + 300.0 * 0.7f64.cos())).abs() < 1e-9);
    assert!((p.y - (20.0 + 300.0 * 0.7f64.sin())).abs() < 1e-9);
    assert_eq!(p.theta, 0.7);

    // The whole robot, noise-free: identical motors keep it straight, and
    // without slip the body covers exactly the treads' travel.
    let mut bot = roomy(EvoBotParams::noiseless());
    let mut rng = Seed::root(0).rng();
    let start = bot.pose();
    bot.set_wheel_speeds(100, 100, 0);
    bot.advance(3000, &mut rng);
    let end = bot.pose();
    let travel = bot.wheel_travel_mm();
    assert_eq!(travel[LEFT], travel[RIGHT]);
    assert_eq!(end.theta, start.theta);
    assert!((end.x - start.x - travel[LEFT]).abs() < 1e-6);
    assert!((end.y - start.y).abs() < 1e-9);
    // About 100 mm/s once the loop has settled.
    assert!((250.0..300.0).contains(&travel[LEFT]), "{travel:?}");
}

#[test]
fn spin_at_opposite_speeds_turns_by_2vt_over_l() {
    let (v, t, l) = (80.0, 1.5, 98.0);
    let p = integrate(Pose::new(0.0, 0.0, 0.0), v, -v, l, t);
    assert!((p.theta - 2.0 * v * t / l).abs() < 1e-12);
    assert!(p.x.abs() < 1e-12 && p.y.abs() < 1e-12);

    let mut bot = roomy(EvoBotParams::noiseless());
    let mut rng = Seed::root(0).rng();
    let start = bot.pose();
    bot.set_wheel_speeds(-80, 80, 0);
    bot.advance(2000, &mut rng);
    let end = bot.pose();
    let [tl, tr] = bot.wheel_travel_mm();
    // Eq. A.1 summed over the substeps: the rotation is the treads'
    // travel difference over l. The encoders' floor is not symmetric in
    // sign, so the two speed loops differ by a count now and then and the
    // centre wanders, by a fraction of a millimetre.
    assert!((heading_change(start, end) - (tr - tl) / 98.0).abs() < 1e-9);
    let moved = (end.x - start.x).hypot(end.y - start.y);
    assert!(moved < 0.5, "{moved} {tl} {tr}");
    assert!(heading_change(start, end) > 2.0);
}

/// Eq. A.1 integrated with fine RK4 steps.
fn rk4(p: Pose, vr: f64, vl: f64, l: f64, t: f64) -> Pose {
    let n = 4000;
    let h = t / f64::from(n);
    let f = |th: f64| {
        let v = (vr + vl) / 2.0;
        (v * th.cos(), v * th.sin(), (vr - vl) / l)
    };
    let (mut x, mut y, mut th) = (p.x, p.y, p.theta);
    for _ in 0..n {
        let k1 = f(th);
        let k2 = f(th + h / 2.0 * k1.2);
        let k3 = f(th + h / 2.0 * k2.2);
        let k4 = f(th + h * k3.2);
        x += h / 6.0 * (k1.0 + 2.0 * k2.0 + 2.0 * k3.0 + k4.0);
        y += h / 6.0 * (k1.1 + 2.0 * k2.1 + 2.0 * k3.1 + k4.1);
        th += h / 6.0 * (k1.2 + 2.0 * k2.2 + 2.0 * k3.2 + k4.2);
    }
    Pose::new(x, y, th)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn prop_exact_integration_matches_eq_a1(
        vr in -180.0f64..180.0, vl in -180.0f64..180.0,
        theta in -PI..PI, l in 50.0f64..150.0, t in 0.0f64..3.0,
    ) {
        let p0 = Pose::new(3.0, -4.0, theta);
        let a = integrate(p0, vr, vl, l, t);
        let b = rk4(p0, vr, vl, l, t);
        prop_assert!((a.x - b.x).abs() < 1e-6, "{a:?} {b:?}");
        prop_assert!((a.y - b.y).abs() < 1e-6, "{a:?} {b:?}");
        prop_assert!((a.theta - b.theta).abs() < 1e-9);
    }

    #[test]
    fn prop_integration_composes_over_steps(
        vr in -180.0f64..180.0, vl in -180.0f64..180.0,
        theta in -PI..PI, t1 in 0.0f64..2.0, t2 in 0.0f64..2.0,
    ) {
        let p0 = Pose::new(0.0, 0.0, theta);
        let once = integrate(p0, vr, vl, 98.0, t1 + t2);
        let twice = integrate(integrate(p0, vr, vl, 98.0, t1), vr, vl, 98.0, t2);
        prop_assert!((once.x - twice.x).abs() < 1e-9);
        prop_assert!((once.y - twice.y).abs() < 1e-9);
        prop_assert!((once.theta - twice.theta).abs() < 1e-12);
    }
}

// ---- speed loop and encoders ---------------------------------------------

/// Mean tread speeds (mm/s) measured from the encoders between 2 s and
/// 4 s after the set-point.
fn settled_speed(bot: &mut VirtualEvoBot, rng: &mut rl_core::seed::RlRng) -> [f64; 2] {
    bot.advance(2000, rng);
    let c0 = bot.encoder_counts();
    bot.advance(2000, rng);
    let c1 = bot.encoder_counts();
    let cpm = bot.params().encoder_counts_per_mm;
    [LEFT, RIGHT].map(|s| f64::from(c1[s] - c0[s]) / cpm / 2.0)
}

#[test]
fn speed_loop_converges_to_the_set_point_within_3_mm_s() {
    for sp in [30, 60, 100, 150, 170, -60, -150] {
        for seed in 0..3 {
            let mut bot = roomy(EvoBotParams::default());
            let mut rng = Seed::root(seed).rng();
            bot.set_wheel_speeds(sp, sp, 0);
            let v = settled_speed(&mut bot, &mut rng);
            for s in v {
                // The firmware truncates errors toward zero, so it settles
                // up to ~2.5 mm/s short of the set-point.
                assert!(
                    (s - f64::from(sp)).abs() <= 3.0,
                    "set-point {sp}, seed {seed}: {v:?}"
                );
            }
        }
    }
}

/// The public sensor log of a real EvoBot (EvoBot_Downloads,
/// `Sensor_logs/3/data1_Evobot_01_...14_38.csv`) starts a 50 mm/s drive with
/// motor outputs 33, 37/35, 32/33, 32 ... and settles near 48.5 mm/s: the
/// default motor (dead band 7 %, tau 20 ms) reproduces that.
#[test]
fn the_speed_loop_reproduces_the_logged_start_up() {
    let mut bot = roomy(EvoBotParams::noiseless());
    let mut rng = Seed::root(0).rng();
    bot.set_wheel_speeds(50, 50, 0);
    let mut outputs = Vec::new();
    for _ in 0..6 {
        bot.advance(50, &mut rng);
        outputs.push(bot.motor_outputs()[LEFT]);
    }
    assert_eq!(outputs, [20, 33, 37, 35, 33, 32]);
    let v = settled_speed(&mut bot, &mut rng);
    assert!((47.0..=50.0).contains(&v[LEFT]), "{v:?}");
}

#[test]
fn set_points_above_top_speed_saturate_at_full_output_and_180_mm_s() {
    let mut bot = roomy(EvoBotParams::default());
    let mut rng = Seed::root(3).rng();
    bot.set_wheel_speeds(400, -1_000_000, 0);
    let v = settled_speed(&mut bot, &mut rng);
    assert_eq!(bot.motor_outputs(), [100, -100]);
    assert!((v[LEFT] - 180.0).abs() < 4.0, "{v:?}");
    assert!((v[RIGHT] + 180.0).abs() < 4.0, "{v:?}");
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(32))]

    #[test]
    fn prop_motor_outputs_stay_within_100(
        l in -100_000i32..100_000, r in -100_000i32..100_000, seed in 0u64..1000,
    ) {
        let mut bot = roomy(EvoBotParams::default());
        let mut rng = Seed::root(seed).rng();
        bot.set_wheel_speeds(l, r, 0);
        for _ in 0..40 {
            bot.advance(25, &mut rng);
            let [ol, or] = bot.motor_outputs();
            prop_assert!(ol.abs() <= 100 && or.abs() <= 100);
        }
    }
}

#[test]
fn encoders_count_10_6_per_mm_of_travel() {
    let mut bot = roomy(EvoBotParams::noiseless());
    let mut rng = Seed::root(0).rng();
    let start = bot.pose();
    bot.set_wheel_speeds(120, 120, 0);
    bot.advance(4000, &mut rng);
    let counts = bot.encoder_counts();
    let travel = bot.wheel_travel_mm();
    for s in [LEFT, RIGHT] {
        assert_eq!(counts[s], (travel[s] * 10.6).floor() as i32);
    }
    // Without slip the body's distance is the treads' travel.
    let distance = bot.pose().x - start.x;
    assert!((f64::from(counts[LEFT]) / distance - 10.6).abs() < 0.01);
    // Backwards counts down.
    bot.set_wheel_speeds(-120, -120, 0);
    bot.advance(8000, &mut rng);
    assert!(bot.encoder_counts()[LEFT] < 0);
}

#[test]
fn motor_scale_limits_the_top_speed() {
    let mut full = roomy(EvoBotParams::noiseless());
    let mut half = roomy(EvoBotParams::noiseless());
    assert!(!half.set_motor_scale(0, 50));
    assert!(!half.set_motor_scale(50, 101));
    assert_eq!(half.speed_loop().scale(), [1.0, 1.0]);
    assert!(half.set_motor_scale(50, 50));
    let mut rng = Seed::root(0).rng();
    for bot in [&mut full, &mut half] {
        bot.set_wheel_speeds(60, 60, 0);
        let v = settled_speed(bot, &mut rng);
        assert!((v[LEFT] - 60.0).abs() <= 3.0, "{v:?}");
    }
    // The loop makes up for the scale with a larger output ...
    assert!(half.motor_outputs()[LEFT] > full.motor_outputs()[LEFT] + 20);
    // ... until the output saturates: 180 (0.5 - 0.07) / 0.93 mm/s.
    half.set_wheel_speeds(170, 170, 0);
    let v = settled_speed(&mut half, &mut rng);
    assert_eq!(half.motor_outputs(), [100, 100]);
    assert!((v[LEFT] - 180.0 * 0.43 / 0.93).abs() < 1.0, "{v:?}");
}

// ---- commands: timer, stop, s --------------------------------------------

#[test]
fn stop_timer_stops_the_motors_after_stop_after_ms() {
    let mut bot = roomy(EvoBotParams::noiseless());
    let mut rng = Seed::root(0).rng();
    bot.set_wheel_speeds(100, 100, 520);
    assert_eq!(bot.stop_deadline_ms(), Some(520));
    bot.advance(519, &mut rng);
    assert_eq!(bot.set_points(), [100, 100]);
    assert!(bot.motor_outputs()[LEFT] > 0);
    bot.advance(1, &mut rng);
    assert_eq!(bot.set_points(), [0, 0]);
    assert_eq!(bot.motor_outputs(), [0, 0]);
    assert_eq!(bot.speed_loop().integrators(), [0, 0]);
    assert_eq!(bot.stop_deadline_ms(), None);
    // The treads coast down and stay still.
    bot.advance(3000, &mut rng);
    assert!(bot.wheel_speeds_mm_s()[LEFT].abs() < 1e-6);
}

#[test]
fn zero_stop_time_runs_on() {
    let mut bot = roomy(EvoBotParams::default());
    let mut rng = Seed::root(1).rng();
    bot.set_wheel_speeds(80, 80, 0);
    bot.advance(10_000, &mut rng);
    assert_eq!(bot.set_points(), [80, 80]);
    assert!(bot.wheel_speeds_mm_s()[RIGHT] > 60.0);
    assert_eq!(bot.stop_deadline_ms(), None);
}

#[test]
fn a_zero_stop_time_keeps_and_a_new_one_restarts_a_running_timer() {
    let mut bot = roomy(EvoBotParams::noiseless());
    let mut rng = Seed::root(0).rng();
    bot.set_wheel_speeds(100, 100, 500);
    bot.advance(200, &mut rng);
    // moveMotors(.., 0) does not touch the running timer.
    bot.set_wheel_speeds(60, 60, 0);
    bot.advance(300, &mut rng);
    assert_eq!(bot.set_points(), [0, 0]);
    // A positive time restarts it from now.
    bot.set_wheel_speeds(100, 100, 500);
    bot.advance(300, &mut rng);
    bot.set_wheel_speeds(100, 100, 500);
    bot.advance(499, &mut rng);
    assert_eq!(bot.set_points(), [100, 100]);
    bot.advance(1, &mut rng);
    assert_eq!(bot.set_points(), [0, 0]);
}

#[test]
fn the_s_command_only_zeroes_outputs_until_the_next_tick() {
    let mut bot = roomy(EvoBotParams::noiseless());
    let mut rng = Seed::root(0).rng();
    bot.set_wheel_speeds(100, 100, 0);
    bot.advance(1000, &mut rng); // the 1000 ms tick has just run
    let before = bot.speed_loop().integrators();
    bot.stop_outputs();
    assert_eq!(bot.motor_outputs(), [0, 0]);
    assert_eq!(bot.speed_loop().integrators(), before);
    bot.advance(49, &mut rng);
    assert_eq!(bot.motor_outputs(), [0, 0]);
    bot.advance(1, &mut rng);
    assert!(bot.motor_outputs()[LEFT] > 0, "the loop drives again");
    // `stop` (stopMotors) lasts.
    bot.stop();
    bot.advance(500, &mut rng);
    assert_eq!(bot.set_points(), [0, 0]);
    assert!(bot.motor_outputs()[LEFT] <= 0);
}

// ---- IR --------------------------------------------------------------------

#[test]
fn ir_reads_a_wall_at_known_distance_as_170_over_x() {
    let mut rng = Seed::root(0).rng();
    for d in [180.0, 200.0, 270.0, 400.0, 555.5, 700.0, 708.0] {
        let mut bot = facing_wall(EvoBotParams::noiseless(), d);
        let truth = bot.ir_distances_mm()[1];
        assert!((truth - d).abs() < 1e-6);
        let r = bot.sample(&mut rng);
        assert_eq!(r.ir_centre_mm, ir_mm(170.0 / d));
        assert!((f64::from(r.ir_centre_mm) - d).abs() <= 1.0, "{d}: {r:?}");
        // The side sensors agree with their own distances.
        let dist = bot.ir_distances_mm();
        let p = bot.params().ir;
        assert_eq!(r.ir_left_mm, ir_mm(p.normalised(dist[0])));
        assert_eq!(r.ir_right_mm, ir_mm(p.normalised(dist[2])));
    }
}

#[test]
fn ir_beyond_708_mm_reads_minus_one() {
    let mut rng = Seed::root(0).rng();
    for d in [710.0, 800.0, 1200.0] {
        let mut bot = facing_wall(EvoBotParams::noiseless(), d);
        assert_eq!(bot.sample(&mut rng).ir_centre_mm, -1);
    }
    assert_eq!(IR_MAX_MM, 708);
    assert_eq!(ir_mm(170.0 / 708.0), 708);
}

#[test]
fn ir_sensors_look_at_plus_72_0_and_minus_72_degrees() {
    // In the south-west corner facing +y: the left sensor (+72 degrees)
    // sees the west wall, the right one (-72) the far east wall.
    let params = EvoBotParams::noiseless();
    let bot = bot_at(params, Pose::new(200.0, 200.0, PI / 2.0));
    let d = bot.ir_distances_mm();
    let a = 18f64.to_radians(); // 90 - 72
    let sensor_x = 200.0 - 60.0 * a.cos();
    assert!((d[0] - sensor_x / a.cos()).abs() < 1e-6, "{d:?}");
    assert!((d[1] - (SIDE - 260.0)).abs() < 1e-6);
    assert!(d[2] > d[0]);
}

fn legal_ir(r: i32) -> bool {
    r == -1 || (170..=708).contains(&r)
}

fn all_finite(r: &Readings) -> bool {
    [
        r.current_ma,
        r.voltage_v,
        r.imu_dx_mm,
        r.imu_dy_mm,
        r.yaw_deg,
        r.flow_dx_mm,
        r.flow_dy_mm,
        r.flow_dyaw_deg,
    ]
    .iter()
    .all(|v| v.is_finite())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(128))]

    #[test]
    fn prop_readings_are_never_nan_and_ir_is_legal(
        x in 60.0f64..=1740.0, y in 60.0f64..=1740.0, theta in -10.0f64..10.0,
        noise in 0.0f64..0.5, seed in 0u64..10_000,
        post in (0.0f64..1800.0, 0.0f64..1800.0, 1.0f64..200.0),
    ) {
        let mut params = EvoBotParams::default();
        params.ir.noise_sd = noise;
        let arena = Arena::thesis()
            .with_obstacle(Obstacle::Disc(Circle::new(post.0, post.1, post.2)))
            .unwrap();
        let pose = Pose::new(x, y, theta);
        prop_assume!(arena.body_is_free(evobot_sim::geometry::Vec2::new(x, y), 60.0));
        let mut bot = VirtualEvoBot::new(params, arena, pose).unwrap();
        let mut rng = Seed::root(seed).rng();
        for d in bot.ir_distances_mm() {
            prop_assert!(d.is_finite() && d >= 0.0);
        }
        bot.set_wheel_speeds(150, 90, 0);
        for _ in 0..5 {
            let r = bot.sample(&mut rng);
            prop_assert!(r.ir_mm().iter().all(|&v| legal_ir(v)), "{r:?}");
            prop_assert!(all_finite(&r), "{r:?}");
            prop_assert!((-180.0..=180.0).contains(&r.yaw_deg));
            prop_assert!(r.motor_left.abs() <= 100 && r.motor_right.abs() <= 100);
            let five = bot.ir_all(&mut rng);
            prop_assert!(five.iter().all(|&v| legal_ir(v)));
            bot.advance(97, &mut rng);
        }
    }

    #[test]
    fn prop_ir_reading_of_any_distance_is_legal(
        d in prop_oneof![0.0f64..2000.0, Just(0.0), Just(f64::INFINITY), Just(f64::NAN)],
        noise in 0.0f64..2.0, seed in 0u64..1000,
    ) {
        let p = IrParams { noise_sd: noise, ..IrParams::default() };
        let r = p.read(d, &mut Seed::root(seed).rng());
        prop_assert!(legal_ir(r), "{d} -> {r}");
    }
}

// ---- obstacle stop, blocking, slip -------------------------------------------

/// Drives forward at 100 mm/s from `d` mm, polling packets every 96 ms.
/// Returns the centre IR of the packet after which the set-points dropped.
fn approach(seed: u64, d: f64) -> (VirtualEvoBot, i32) {
    let mut bot = facing_wall(EvoBotParams::default(), d);
    let mut rng = Seed::root(seed).rng();
    bot.set_wheel_speeds(100, 100, 0);
    let mut trigger = None;
    for _ in 0..80 {
        bot.advance(96, &mut rng);
        let r = bot.sample(&mut rng);
        assert!(!bot.is_blocked());
        if trigger.is_none() && bot.set_points() == [0, 0] {
            trigger = Some(r.ir_centre_mm);
        }
    }
    (bot, trigger.expect("the robot stopped"))
}

#[test]
fn obstacle_stop_halts_forward_drive_at_270_mm() {
    for seed in 0..5 {
        let (bot, ir_c) = approach(seed, 600.0);
        assert!(ir_c > 0 && ir_c <= 270, "seed {seed}: {ir_c}");
        // The loop brakes the treads; the body ends short of the wall.
        let d = bot.ir_distances_mm()[1];
        assert!((180.0..=290.0).contains(&d), "seed {seed}: {d}");
        assert!(bot.wheel_speeds_mm_s()[LEFT].abs() < 1.0);
        // Every packet raises the flag again while the wall is in range,
        // so a new forward command is cancelled as soon as both outputs
        // turn positive.
        assert!(bot.obstacle_flag());
    }
    let (mut bot, _) = approach(9, 600.0);
    let mut rng = Seed::root(9).rng();
    bot.set_wheel_speeds(100, 100, 0);
    bot.advance(100, &mut rng);
    assert_eq!(bot.set_points(), [0, 0]);
}

#[test]
fn obstacle_stop_spares_reverse_drive_and_spins() {
    let mut rng = Seed::root(4).rng();
    let mut back = facing_wall(EvoBotParams::default(), 200.0);
    back.set_wheel_speeds(-100, -100, 0);
    let mut spin = facing_wall(EvoBotParams::default(), 200.0);
    spin.set_wheel_speeds(100, -100, 0);
    for _ in 0..20 {
        back.advance(96, &mut rng);
        back.sample(&mut rng);
        spin.advance(96, &mut rng);
        spin.sample(&mut rng);
    }
    assert_eq!(back.set_points(), [-100, -100]);
    assert!(back.ir_distances_mm()[1] > 350.0);
    assert_eq!(spin.set_points(), [100, -100]);
}

#[test]
fn without_packets_the_robot_pushes_into_the_wall_and_the_treads_slip() {
    let mut bot = facing_wall(EvoBotParams::default(), 300.0);
    let mut rng = Seed::root(5).rng();
    bot.set_wheel_speeds(100, 100, 0);
    bot.advance(5000, &mut rng);
    assert!(bot.is_blocked());
    // Pressed against the wall: the centre sensor is inside its near fold.
    assert!(bot.ir_distances_mm()[1] < 1.0);
    assert!((bot.pose().x - (SIDE - 60.0)).abs() < 1e-3);
    // Stuck signature (thesis A.3.1): the encoders say ~100 mm/s, the flow
    // says 0, far beyond the server's 0.04 m/s mismatch threshold.
    bot.reset_odometry();
    let c0 = bot.encoder_counts();
    bot.advance(1000, &mut rng);
    let r = bot.sample(&mut rng);
    let enc_v = f64::from(r.encoder_left - c0[LEFT]) / 10.6;
    assert!(enc_v > 90.0, "{enc_v}");
    assert!(r.flow_dy_mm.abs() < 1.0, "{r:?}");
    // Touching the wall the centre IR reads -1, so the firmware's stop
    // never fires: the real robot behaves the same way.
    assert_eq!(bot.set_points(), [100, 100]);
}

#[test]
fn a_disc_obstacle_blocks_the_body() {
    let arena = Arena::thesis()
        .with_obstacle(Obstacle::Disc(Circle::new(1200.0, 900.0, 50.0)))
        .unwrap();
    let mut bot = VirtualEvoBot::new(
        EvoBotParams::noiseless(),
        arena,
        Pose::new(900.0, 900.0, 0.0),
    )
    .unwrap();
    let mut rng = Seed::root(0).rng();
    bot.set_wheel_speeds(150, 150, 0);
    bot.advance(5000, &mut rng);
    assert!(bot.is_blocked());
    assert!(
        (bot.pose().x - (1200.0 - 110.0)).abs() < 1e-3,
        "{:?}",
        bot.pose()
    );
}

// ---- dead reckoning and packets ----------------------------------------------

#[test]
fn packet_increments_reset_at_each_sample_and_sum_to_the_path() {
    let mut bot = roomy(EvoBotParams::noiseless());
    let mut rng = Seed::root(0).rng();
    let start = bot.pose();
    bot.set_wheel_speeds(120, 120, 0);
    let (mut flow, mut imu) = (0.0, 0.0);
    for _ in 0..40 {
        bot.advance(96, &mut rng);
        let r = bot.sample(&mut rng);
        // One packet's worth: at most the top speed x 96 ms.
        assert!(r.flow_dy_mm <= 180.0 * 0.096, "{r:?}");
        assert_eq!(r.imu_dx_mm, r.imu_dy_mm); // the firmware's IMU_X = IMU_Y
        assert!(r.flow_dx_mm.abs() < 1e-9 && r.flow_dyaw_deg.abs() < 1e-9);
        flow += r.flow_dy_mm;
        imu += r.imu_dy_mm;
    }
    let path = bot.pose().x - start.x;
    assert!((flow - path).abs() < 0.2, "{flow} vs {path}");
    assert!((imu - path).abs() < 1e-6, "{imu} vs {path}");
    // Encoders are cumulative: the last packet holds the whole path.
    let r = bot.sample(&mut rng);
    assert!((f64::from(r.encoder_left) / 10.6 - path).abs() < 0.2);
    assert_eq!((r.flow_dy_mm, r.imu_dy_mm), (0.0, 0.0));
}

#[test]
fn reset_odometry_zeroes_increments_but_not_encoders_or_yaw() {
    let mut bot = roomy(EvoBotParams::noiseless());
    let mut rng = Seed::root(0).rng();
    bot.set_wheel_speeds(60, 120, 0);
    bot.advance(1500, &mut rng);
    bot.set_wheel_speeds(0, 0, 1);
    bot.advance(500, &mut rng);
    let yaw = bot.yaw_deg(&mut rng);
    let enc = bot.encoder_counts();
    bot.reset_odometry();
    let r = bot.sample(&mut rng);
    assert_eq!(
        (r.flow_dx_mm, r.flow_dy_mm, r.flow_dyaw_deg),
        (0.0, 0.0, 0.0)
    );
    assert_eq!((r.imu_dx_mm, r.imu_dy_mm), (0.0, 0.0));
    assert_eq!([r.encoder_left, r.encoder_right], enc);
    assert_eq!(r.yaw_deg, yaw);
    assert!(yaw > 10.0, "turned left: {yaw}");
}

#[test]
fn flow_and_yaw_follow_a_left_turn() {
    let mut bot = roomy(EvoBotParams::noiseless());
    let mut rng = Seed::root(0).rng();
    let start = bot.pose();
    bot.set_wheel_speeds(50, 100, 0);
    bot.advance(3000, &mut rng);
    let r = bot.sample(&mut rng);
    let turned = heading_change(start, bot.pose()).to_degrees();
    assert!(turned > 30.0);
    assert!((r.yaw_deg - wrap_degrees(turned)).abs() < 1e-9);
    // Flow yaw agrees to the sensors' pixel resolution.
    assert!(
        (r.flow_dyaw_deg - turned).abs() < 1.0,
        "{} vs {turned}",
        r.flow_dyaw_deg
    );
    // Turning left moves the robot left of its start heading: flow x < 0.
    assert!(r.flow_dx_mm < -5.0 && r.flow_dy_mm > 50.0, "{r:?}");
}

#[test]
fn yaw_is_counter_clockwise_and_wrapped_to_180() {
    let mut bot = roomy(EvoBotParams::default());
    let mut rng = Seed::root(2).rng();
    bot.set_wheel_speeds(-100, 100, 0);
    let mut last = bot.yaw_deg(&mut rng);
    let mut wrapped = false;
    for _ in 0..100 {
        bot.advance(50, &mut rng);
        let y = bot.yaw_deg(&mut rng);
        assert!((-180.0..=180.0).contains(&y));
        if y < last - 180.0 {
            wrapped = true;
        }
        last = y;
    }
    assert!(wrapped);
    assert!(heading_change(Pose::new(0.0, 0.0, 0.0), bot.pose()) > 2.0 * PI);
}

#[test]
fn one_shot_readings_match_the_firmware_answers() {
    let mut bot = facing_wall(EvoBotParams::noiseless(), 400.0);
    let mut rng = Seed::root(0).rng();
    let five = bot.ir_all(&mut rng);
    assert_eq!(five[3..], [-1, -1]);
    let imu = bot.imu(&mut rng);
    assert_eq!(imu.ypr_rad[0], bot.yaw_deg(&mut rng).to_radians());
    assert_eq!(imu.acc, [0.0; 3]);
    let c = bot.current_ma(&mut rng);
    let r = bot.sample(&mut rng);
    assert_eq!(five[..3], r.ir_mm());
    assert_eq!(c, r.current_ma);
    assert_eq!(bot.voltage_v(&mut rng), r.voltage_v);
    // `O` reports per-sensor travel and resets, like `reckon.reset()`.
    bot.set_wheel_speeds(-100, -100, 0);
    bot.advance(1000, &mut rng);
    let o = bot.flow_sensors(&mut rng);
    assert!(o.dy_left_mm < -50.0 && (o.dy_left_mm - o.dy_right_mm).abs() < 0.2);
    assert_eq!(bot.flow_sensors(&mut rng).dy_left_mm, 0.0);
    // Braking after the reverse run shows in the accelerometer.
    bot.stop();
    bot.advance(10, &mut rng);
    assert!(bot.imu(&mut rng).acc[1] > 0.5);
}

#[test]
fn flow_calibration_errors_show_as_a_flow_yaw_bias() {
    let mut bot = roomy(EvoBotParams::noiseless());
    let mut rng = Seed::root(0).rng();
    let cal = bot.reckon().calibration();
    assert!(!bot.set_flow_calibration(FlowCalibration {
        sensor_distance_mm: -1.0,
        ..cal
    }));
    assert!(bot.set_flow_calibration(FlowCalibration {
        px_per_mm: [11.0, 10.0],
        ..cal
    }));
    bot.set_wheel_speeds(100, 100, 0);
    bot.advance(2000, &mut rng);
    let r = bot.sample(&mut rng);
    // Straight ahead, yet the flow turns (the real logs show such biases).
    assert!(r.flow_dyaw_deg > 5.0, "{r:?}");
    assert_eq!(r.yaw_deg, 0.0);
}

#[test]
fn current_follows_the_outputs_and_the_battery_drains() {
    let mut bot = roomy(EvoBotParams::noiseless());
    let mut rng = Seed::root(0).rng();
    let idle = bot.current_ma(&mut rng);
    let fresh = bot.voltage_v(&mut rng);
    assert_eq!(idle, 155.0);
    bot.set_wheel_speeds(150, -150, 0);
    bot.advance(60_000, &mut rng);
    let [l, r] = bot.motor_outputs();
    let driving = bot.current_ma(&mut rng);
    assert!((driving - (155.0 + 0.9 * f64::from(l.abs() + r.abs()))).abs() < 1e-9);
    assert!(bot.battery().used_mah() > 4.0);
    bot.stop();
    bot.advance(1000, &mut rng);
    assert!(bot.voltage_v(&mut rng) < fresh);
}

// ---- determinism ---------------------------------------------------------------

fn script(seed: u64, params: EvoBotParams) -> Vec<Readings> {
    let mut bot = bot_at(params, Pose::new(600.0, 700.0, 0.4));
    let mut rng = Seed::root(seed).rng();
    let mut out = Vec::new();
    bot.set_wheel_speeds(120, 80, 0);
    for k in 0..60 {
        if k == 20 {
            bot.set_wheel_speeds(-100, 100, 700);
        }
        if k == 35 {
            bot.set_wheel_speeds(150, 150, 0);
        }
        bot.advance(93 + (k % 7), &mut rng);
        out.push(bot.sample(&mut rng));
    }
    out
}

#[test]
fn same_seed_gives_identical_readings() {
    let a = script(11, EvoBotParams::default());
    let b = script(11, EvoBotParams::default());
    assert_eq!(a, b);
    assert_ne!(a, script(12, EvoBotParams::default()));
}

fn run_in_chunks(params: EvoBotParams, chunks: &[u32], seed: u64) -> (Pose, [i32; 2], Readings) {
    let mut bot = bot_at(params, Pose::new(900.0, 900.0, 1.0));
    let mut rng = Seed::root(seed).rng();
    bot.set_wheel_speeds(130, 70, 900);
    for &c in chunks {
        bot.advance(c, &mut rng);
    }
    let enc = bot.encoder_counts();
    (bot.pose(), enc, bot.sample(&mut rng))
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]

    #[test]
    fn prop_advance_is_split_invariant(
        chunks in prop::collection::vec(0u32..150, 1..30),
        seed in 0u64..1000,
        substep in prop::sample::select(vec![1u32, 2, 5, 10]),
    ) {
        let params = EvoBotParams { substep_ms: substep, ..EvoBotParams::default() };
        let total: u32 = chunks.iter().sum();
        let split = run_in_chunks(params, &chunks, seed);
        let once = run_in_chunks(params, &[total], seed);
        prop_assert_eq!(split, once);
    }
}

#[test]
fn advancing_100_ms_once_equals_10_ms_ten_times() {
    let once = run_in_chunks(EvoBotParams::default(), &[100], 9);
    let tens = run_in_chunks(EvoBotParams::default(), &[10; 10], 9);
    assert_eq!(once, tens);
}

// ---- parameters ----------------------------------------------------------------

#[test]
fn bad_parameters_are_typed_errors() {
    let arena = Arena::thesis();
    let ok = Pose::new(900.0, 900.0, 0.0);
    let build = |p: EvoBotParams| VirtualEvoBot::new(p, arena.clone(), ok).map(|_| ());
    let d = EvoBotParams::default();

    let e = build(EvoBotParams {
        wheelbase_mm: f64::NAN,
        ..d
    })
    .unwrap_err();
    assert!(
        matches!(
            e,
            EvoBotError::Param(ParamError::NotFinite {
                name: "wheelbase",
                ..
            })
        ),
        "{e}"
    );
    let e = build(EvoBotParams {
        body_radius_mm: -1.0,
        ..d
    })
    .unwrap_err();
    assert!(
        matches!(e, EvoBotError::Param(ParamError::OutOfRange { .. })),
        "{e}"
    );
    let e = build(EvoBotParams { substep_ms: 3, ..d }).unwrap_err();
    assert!(matches!(
        e,
        EvoBotError::Param(ParamError::OutOfRange {
            name: "substep ms",
            ..
        })
    ));
    let mut p = d;
    p.substep_ms = 10;
    p.obstacle_stop.check_period_ms = 25;
    assert!(matches!(
        build(p).unwrap_err(),
        EvoBotError::OffGrid { period_ms: 25, .. }
    ));
    let mut p = d;
    p.motors[RIGHT].deadband = 1.0;
    assert!(matches!(build(p).unwrap_err(), EvoBotError::Param(_)));
    let mut p = d;
    p.speed_loop.period_ms = 0;
    assert!(matches!(
        build(p).unwrap_err(),
        EvoBotError::Param(ParamError::Zero { .. })
    ));
    let mut p = d;
    p.ir.noise_sd = -0.1;
    assert!(build(p).is_err());
    let mut p = d;
    p.ir.mount_radius_mm = 61.0; // outside the 60 mm body
    assert!(build(p).is_err());
    let mut p = d;
    p.flow.px_per_mm = [10.0, 0.0];
    assert!(build(p).is_err());
    let mut p = d;
    p.imu.yaw_drift_deg_per_s = f64::INFINITY;
    assert!(build(p).is_err());
    let mut p = d;
    p.power.empty_v = 4.5;
    assert!(build(p).is_err());
    let mut p = d;
    p.slip_sd = f64::NAN;
    assert!(build(p).is_err());

    // Poses: not finite, or overlapping a wall.
    let e = VirtualEvoBot::new(d, arena.clone(), Pose::new(f64::NAN, 0.0, 0.0)).unwrap_err();
    assert!(matches!(
        e,
        EvoBotError::Param(ParamError::NotFinite { name: "pose", .. })
    ));
    let e = VirtualEvoBot::new(d, arena.clone(), Pose::new(30.0, 900.0, 0.0)).unwrap_err();
    assert!(matches!(e, EvoBotError::Blocked { .. }));
    let mut bot = VirtualEvoBot::thesis();
    assert!(bot.place(Pose::new(1790.0, 900.0, 0.0)).is_err());
    assert!(bot.place(Pose::new(1000.0, 900.0, 2.0)).is_ok());
    assert_eq!(bot.pose(), Pose::new(1000.0, 900.0, 2.0));
    // The defaults and the noiseless variant are valid.
    d.check().unwrap();
    EvoBotParams::noiseless().check().unwrap();
}
