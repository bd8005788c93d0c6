//! The mountain cars: the classic one against episodes recorded from
//! Gymnasium (`fixtures/mountain_car_v0.json`, written by
//! `fixtures/record_gymnasium.py`; episode 3 reaches the goal on the last
//! step of the 200-step limit, where Gymnasium reports terminated and
//! truncated both), and the ch. 4 variant.

use evobot_sim::mountain_car::{
    ACTIONS, CarGoal, CarState, GYM_REWARDS, MountainCar, MountainCarVariant,
    MountainCarVariantParams, NO_PUSH, PUSH_LEFT, PUSH_RIGHT, VARIANT_REWARDS, height, slope,
};
use rl_core::gym::SingleTask;
use rl_core::prelude::*;
use serde::Deserialize;

#[derive(Deserialize)]
struct Fixture {
    env_id: String,
    gymnasium_version: String,
    episodes: Vec<Episode>,
}

#[derive(Deserialize)]
struct Episode {
    reset_seed: u64,
    initial: Snapshot,
    steps: Vec<RecordedStep>,
}

#[derive(Deserialize)]
struct Snapshot {
    obs_bits: [u32; 2],
    state_bits: [u64; 2],
}

#[derive(Deserialize)]
struct RecordedStep {
    action: usize,
    obs_bits: [u32; 2],
    state_bits: [u64; 2],
    reward: f64,
    terminated: bool,
    truncated: bool,
}

fn fixture() -> Fixture {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/fixtures/mountain_car_v0.json");
    let text = std::fs::read_to_string(path).expect("fixture present");
    serde_json::from_str(&text).expect("fixture parses")
}

fn state_of(bits: [u64; 2]) -> CarState {
    CarState::new(f64::from_bits(bits[0]), f64::from_bits(bits[1]))
}

fn obs_bits(car: &MountainCar) -> [u32; 2] {
    car.observation().map(f32::to_bits)
}

/// The status whose Gymnasium flags are `(terminated, truncated)`.
fn status_of(terminated: bool, truncated: bool) -> EpisodeStatus {
    match (terminated, truncated) {
        (false, false) => EpisodeStatus::Running,
        (true, false) => EpisodeStatus::Terminated,
        (false, true) => EpisodeStatus::Truncated,
        (true, true) => EpisodeStatus::TerminatedAtLimit,
    }
}

/// Replays every recorded episode: reset to the recorded float64 state,
/// apply the recorded actions, and compare the float64 state and the
/// float32 observation after every step bit for bit, plus reward,
/// termination and truncation. The Rust car runs on its own from the
/// initial state: the recorded states are only compared, never fed back.
#[test]
fn classic_car_matches_gymnasium_bit_for_bit() {
    let fx = fixture();
    assert_eq!(fx.env_id, "MountainCar-v0");
    assert!(!fx.gymnasium_version.is_empty());
    assert_eq!(fx.episodes.len(), 4);
    let task = MountainCar::task();
    let mut rng = Seed::root(0).rng();
    let (mut n_steps, mut saw_edge, mut saw_terminated, mut saw_truncated, mut saw_both) =
        (0, false, false, false, false);
    for (e, ep) in fx.episodes.iter().enumerate() {
        let start = state_of(ep.initial.state_bits);
        let car = MountainCar::new().with_start(start).unwrap();
        let mut env = TimeLimit::new(car, MountainCar::MAX_EPISODE_STEPS).unwrap();
        let s0 = env.reset(&mut rng);
        assert_eq!(s0, start);
        assert_eq!(
            obs_bits(env.inner()),
            ep.initial.obs_bits,
            "episode {e} reset"
        );
        let mut prev = s0;
        for (t, rec) in ep.steps.iter().enumerate() {
            let step = env.step(rec.action, &mut rng).unwrap();
            let got = [step.state.position.to_bits(), step.state.velocity.to_bits()];
            assert_eq!(
                got,
                rec.state_bits,
                "episode {e} (reset seed {}) step {t}: state {:?} vs {:?}",
                ep.reset_seed,
                step.state,
                state_of(rec.state_bits)
            );
            assert_eq!(
                obs_bits(env.inner()),
                rec.obs_bits,
                "episode {e} step {t}: observation"
            );
            let reward = task.reward(&Transition {
                state: &prev,
                action: rec.action,
                next_state: &step.state,
                events: step.events,
            });
            assert_eq!(reward, rec.reward);
            // Gymnasium reports both flags when the goal is reached on the
            // last step of the limit: `TerminatedAtLimit`.
            let expected = status_of(rec.terminated, rec.truncated);
            assert_eq!(step.status, expected, "episode {e} step {t}");
            assert_eq!(
                (step.status.is_terminated(), step.status.is_truncated()),
                (rec.terminated, rec.truncated),
                "episode {e} step {t}: flags"
            );
            assert_eq!(task.is_goal(&step.state), rec.terminated);
            saw_edge |= step.state.position == MountainCar::MIN_POSITION;
            saw_terminated |= rec.terminated && !rec.truncated;
            saw_truncated |= rec.truncated && !rec.terminated;
            saw_both |= rec.terminated && rec.truncated;
            prev = step.state;
            n_steps += 1;
        }
        assert!(matches!(
            env.step(NO_PUSH, &mut rng),
            Err(RlError::EpisodeOver)
        ));
    }
    // The fixture exercises the time limit, the goal, both at once and the
    // left edge.
    assert!(saw_edge && saw_terminated && saw_truncated && saw_both);
    assert!(n_steps > 300, "{n_steps} steps");
}

/// The same episodes through `rl_core::gym::SingleTask` over the 200-step
/// `TimeLimit`, Gymnasium's `(observation, reward, terminated, truncated)`
/// shape: every value matches the recording bit for bit, including the
/// episode that reaches the goal on the last allowed step, where Gymnasium
/// reports both flags.
#[test]
fn single_task_flags_match_gymnasium_bit_for_bit() {
    let fx = fixture();
    let mut rng = Seed::root(0).rng();
    let mut saw_both = false;
    for (e, ep) in fx.episodes.iter().enumerate() {
        let start = state_of(ep.initial.state_bits);
        let car = MountainCar::new().with_start(start).unwrap();
        let env = TimeLimit::new(car, MountainCar::MAX_EPISODE_STEPS).unwrap();
        let mut gym = SingleTask::new(env, MountainCar::task());
        assert_eq!(gym.reset(&mut rng), start);
        for (t, rec) in ep.steps.iter().enumerate() {
            let out = gym.step(rec.action, &mut rng).unwrap();
            let got = [
                out.observation.position.to_bits(),
                out.observation.velocity.to_bits(),
            ];
            assert_eq!(got, rec.state_bits, "episode {e} step {t}: state");
            assert_eq!(
                obs_bits(gym.env().inner()),
                rec.obs_bits,
                "episode {e} step {t}: observation"
            );
            assert_eq!(
                out.reward.to_bits(),
                rec.reward.to_bits(),
                "episode {e} step {t}: reward"
            );
            assert_eq!(
                (out.terminated, out.truncated),
                (rec.terminated, rec.truncated),
                "episode {e} step {t}: (terminated, truncated)"
            );
            saw_both |= out.terminated && out.truncated;
            // Gymnasium's episode ends exactly when either flag is set.
            assert_eq!(
                out.terminated || out.truncated,
                t + 1 == ep.steps.len(),
                "episode {e} step {t}: end of episode"
            );
        }
        assert!(matches!(
            gym.step(NO_PUSH, &mut rng),
            Err(RlError::EpisodeOver)
        ));
    }
    assert!(saw_both, "no episode reaches the goal on its last step");
}

#[test]
fn classic_reset_is_gymnasiums_interval_and_deterministic() {
    let mut a = MountainCar::v0().unwrap();
    let mut b = MountainCar::v0().unwrap();
    let (mut ra, mut rb) = (Seed::root(9).rng(), Seed::root(9).rng());
    for _ in 0..1000 {
        let s = a.reset(&mut ra);
        assert!((-0.6..-0.4).contains(&s.position));
        assert_eq!(s.velocity, 0.0);
        assert_eq!(s, b.reset(&mut rb));
        for t in 0..5 {
            assert_eq!(
                a.step(t % 3, &mut ra).unwrap(),
                b.step(t % 3, &mut rb).unwrap()
            );
        }
    }
}

#[test]
fn classic_edges_goal_and_errors() {
    let mut rng = Seed::root(0).rng();
    let mut car = MountainCar::new();
    // Stepping before a reset is an error; so is a bad action.
    assert!(matches!(
        car.step(NO_PUSH, &mut rng),
        Err(RlError::EpisodeOver)
    ));
    car.set_state(CarState::new(-1.19, -0.05)).unwrap();
    assert!(matches!(
        car.step(3, &mut rng),
        Err(RlError::InvalidAction {
            action: 3,
            num_actions: 3
        })
    ));
    // The left edge: position clipped, velocity zeroed.
    let s = car.step(PUSH_LEFT, &mut rng).unwrap().state;
    assert_eq!(s, CarState::new(-1.2, 0.0));
    // Speeds are clipped at 0.07.
    car.set_state(CarState::new(-0.5, 0.0699)).unwrap();
    assert_eq!(car.step(PUSH_RIGHT, &mut rng).unwrap().state.velocity, 0.07);
    // The goal needs a non-negative velocity.
    car.set_state(CarState::new(0.55, -0.01)).unwrap();
    let step = car.step(PUSH_LEFT, &mut rng).unwrap();
    assert_eq!(step.status, EpisodeStatus::Running);
    assert!(!MountainCar::is_goal(&step.state));
    car.set_state(CarState::new(0.45, 0.06)).unwrap();
    assert_eq!(
        car.step(PUSH_RIGHT, &mut rng).unwrap().status,
        EpisodeStatus::Terminated
    );
    assert!(car.set_state(CarState::new(f64::NAN, 0.0)).is_err());
    assert!(
        MountainCar::new()
            .with_start(CarState::new(0.0, f64::INFINITY))
            .is_err()
    );
    assert_eq!(MountainCar::task().rewards, GYM_REWARDS);
    assert_eq!(car.num_actions(), ACTIONS);
}

#[test]
fn variant_profile_has_t_higher_and_steeper_with_a_trough_between() {
    let p = MountainCarVariantParams::thesis();
    let trough = MountainCarVariantParams::trough();
    assert!(p.point_t < trough && trough < p.point_b);
    // The summits and the trough are stationary points of the profile.
    for x in [p.point_t, trough, p.point_b] {
        assert!(slope(x).abs() < 1e-12, "slope at {x}: {}", slope(x));
    }
    let (ht, h0, hb) = (height(p.point_t), height(trough), height(p.point_b));
    assert!(ht > hb && hb > h0);
    // Average slopes leading up to T and B from the trough.
    let to_t = (ht - h0) / (trough - p.point_t);
    let to_b = (hb - h0) / (p.point_b - trough);
    assert!(to_t > to_b, "{to_t} vs {to_b}");
    // The trough is the lowest point of the range, the summits the highest
    // on their sides.
    for i in 0..=1000 {
        let x = p.min_position + (p.max_position - p.min_position) * i as f64 / 1000.0;
        assert!(height(x) >= h0 - 1e-12 && height(x) <= ht + 1e-12);
        if x > trough {
            assert!(height(x) <= hb + 1e-12);
        }
    }
    assert_eq!((p.min_position, p.max_position), (p.point_t, p.point_b));
    p.validate().unwrap();
}

#[test]
fn variant_is_under_powered_but_pumping_escapes() {
    let mut rng = Seed::root(0).rng();
    let trough = MountainCarVariantParams::trough();
    for a in [PUSH_LEFT, NO_PUSH, PUSH_RIGHT] {
        let mut car = MountainCarVariant::thesis()
            .with_start(CarState::new(trough, 0.0))
            .unwrap();
        let (b, t) = (car.point_b_task(), car.point_t_task());
        car.reset(&mut rng);
        for _ in 0..2000 {
            let s = car.step(a, &mut rng).unwrap().state;
            assert!(
                !b.is_goal(&s) && !t.is_goal(&s),
                "constant action {a} escaped"
            );
        }
    }
    // Pushing with the motion reaches a summit; B first when starting left.
    let pump = |s: &CarState| {
        if s.velocity > 0.0 {
            PUSH_RIGHT
        } else {
            PUSH_LEFT
        }
    };
    let mut car = MountainCarVariant::thesis()
        .with_start(CarState::new(trough, 0.0))
        .unwrap();
    let (b, t) = (car.point_b_task(), car.point_t_task());
    let mut s = car.reset(&mut rng);
    let mut n = 0;
    while !b.is_goal(&s) && !t.is_goal(&s) {
        s = car.step(pump(&s), &mut rng).unwrap().state;
        n += 1;
        assert!(n < 200);
    }
    assert!(b.is_goal(&s), "reached {s:?}");
    assert_eq!(s.position, car.params().point_b);
    assert!(s.velocity <= 0.0);
}

#[test]
fn variant_summits_stop_the_car_and_can_be_held() {
    let mut rng = Seed::root(0).rng();
    let mut car = MountainCarVariant::thesis();
    let p = *car.params();
    let t = car.point_t_task();
    // Arriving at T fast: stopped on the summit.
    car.set_state(CarState::new(p.point_t + 0.01, -0.05))
        .unwrap();
    let s = car.step(PUSH_LEFT, &mut rng).unwrap().state;
    assert_eq!(s, CarState::new(p.point_t, 0.0));
    assert!(t.is_goal(&s));
    // Pushing outwards holds the car on the summit, scoring +100 each step.
    for _ in 0..50 {
        let step = car.step(PUSH_LEFT, &mut rng).unwrap();
        assert_eq!(step.state.position, p.point_t);
        assert_eq!(step.status, EpisodeStatus::Running);
        let r = t.reward(&Transition {
            state: &s,
            action: PUSH_LEFT,
            next_state: &step.state,
            events: step.events,
        });
        assert_eq!(r, 100.0);
    }
    // Pushing back in leaves the summit.
    let s = car.step(PUSH_RIGHT, &mut rng).unwrap().state;
    assert!(s.position > p.point_t && !t.is_goal(&s));
    // Same at B.
    car.set_state(CarState::new(p.point_b - 0.01, 0.05))
        .unwrap();
    let s = car.step(PUSH_RIGHT, &mut rng).unwrap().state;
    assert_eq!(s, CarState::new(p.point_b, 0.0));
    assert!(car.point_b_task().is_goal(&s));
    // Velocities stay within the bound.
    car.set_state(CarState::new(1.5, -0.07)).unwrap();
    let s = car.step(PUSH_LEFT, &mut rng).unwrap().state;
    assert!(s.velocity >= -0.07);
}

#[test]
fn variant_tasks_features_resets_and_errors() {
    let mut car = MountainCarVariant::thesis();
    let p = *car.params();
    let mut rng = Seed::root(4).rng();
    let mut other = MountainCarVariant::thesis();
    let mut rng2 = Seed::root(4).rng();
    for _ in 0..500 {
        let s = car.reset(&mut rng);
        assert!((p.start_low..p.start_high).contains(&s.position) && s.velocity == 0.0);
        assert_eq!(s, other.reset(&mut rng2));
    }
    // Rewards: +100 at the task's point, -1 otherwise.
    let (b, t) = (car.point_b_task(), car.point_t_task());
    let at_b = CarState::new(p.point_b, 0.0);
    let mid = CarState::new(1.0, 0.0);
    let tr = Transition {
        state: &mid,
        action: NO_PUSH,
        next_state: &at_b,
        events: Events::NONE,
    };
    assert_eq!((b.reward(&tr), t.reward(&tr)), (100.0, -1.0));
    assert_eq!(b.rewards, VARIANT_REWARDS);
    // Features: 120 x 100 cells, one active.
    let grid = car.features();
    assert_eq!(grid.dim(), 12_000);
    let mut seen = std::collections::BTreeSet::new();
    for i in 0..120 {
        for j in 0..100 {
            let s = CarState::new(
                p.min_position + (i as f64 + 0.5) * (p.max_position - p.min_position) / 120.0,
                -0.07 + (j as f64 + 0.5) * 0.14 / 100.0,
            );
            assert_eq!(grid.cell(&s).unwrap(), (i, j));
            let x = grid.features(&s).unwrap();
            assert_eq!(x.len(), 1);
            seen.insert(x.indices()[0]);
        }
    }
    assert_eq!(seen.len(), 12_000);
    assert!(grid.features(&CarState::new(f64::NAN, 0.0)).is_err());
    // Errors.
    assert!(matches!(
        car.step(3, &mut rng),
        Err(RlError::InvalidAction { action: 3, .. })
    ));
    assert!(
        car.set_state(CarState::new(p.max_position + 0.1, 0.0))
            .is_err()
    );
    assert!(car.set_state(CarState::new(1.0, 0.08)).is_err());
    assert!(car.set_state(CarState::new(1.0, f64::NAN)).is_err());
    for bad in [
        MountainCarVariantParams { gravity: -1.0, ..p },
        MountainCarVariantParams { force: 0.0, ..p },
        MountainCarVariantParams {
            max_position: p.min_position,
            ..p
        },
        MountainCarVariantParams {
            start_low: 0.0,
            ..p
        },
        MountainCarVariantParams {
            start_high: 3.0,
            ..p
        },
        MountainCarVariantParams {
            position_bins: 0,
            ..p
        },
        MountainCarVariantParams {
            max_speed: f64::NAN,
            ..p
        },
    ] {
        assert!(MountainCarVariant::new(bad).is_err(), "{bad:?}");
    }
    // A goal box also works as a plain predicate.
    assert!(CarGoal::at_most(0.5, VARIANT_REWARDS).contains(&CarState::new(0.5, 1.0)));
}
