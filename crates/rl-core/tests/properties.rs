//! Property tests (proptest) of rl-core's invariants. Every test name starts
//! with `prop_` so `cargo xtask proptest` can run them with more cases.

use proptest::prelude::*;
use rl_core::gym::SingleTask;
use rl_core::params::Probability;
use rl_core::persist;
use rl_core::prelude::*;
use rl_core::similarity::cosine_similarity;
use rl_core::toy::SlipperyCorridor;

fn finite_f64() -> impl Strategy<Value = f64> {
    prop_oneof![
        -1e6..1e6f64,
        Just(0.0),
        Just(-0.0),
        Just(f64::MIN_POSITIVE),
        Just(f64::MAX),
        Just(f64::MIN),
        Just(5e-324),
        any::<f64>().prop_filter("finite", |x| x.is_finite()),
    ]
}

fn linear_q() -> impl Strategy<Value = LinearQ> {
    (1usize..6, 1usize..24).prop_flat_map(|(a, d)| {
        proptest::collection::vec(finite_f64(), a * d)
            .prop_map(move |w| LinearQ::from_weights(a, d, w).unwrap())
    })
}

/// Steps `gym` through `actions` (resetting after every episode) and checks
/// Gymnasium's `TimeLimit` rule on every step: `terminated` is "the task's
/// goal or a terminal state of the world", `truncated` is
/// `elapsed >= max_steps`, each regardless of the other.
fn gym_flags_match<E, T>(
    mut gym: SingleTask<E, T>,
    world_terminal: impl Fn(&usize) -> bool,
    max_steps: usize,
    actions: &[usize],
    rng: &mut RlRng,
) -> Result<(), TestCaseError>
where
    E: Environment<State = usize>,
    T: Task<usize>,
{
    gym.reset(rng);
    let mut elapsed = 0;
    for &a in actions {
        let out = gym.step(a, rng).unwrap();
        elapsed += 1;
        let terminated = gym.task().is_goal(&out.observation) || world_terminal(&out.observation);
        let truncated = elapsed >= max_steps;
        prop_assert_eq!(
            (out.terminated, out.truncated),
            (terminated, truncated),
            "step {} at cell {}",
            elapsed,
            out.observation
        );
        if out.terminated || out.truncated {
            prop_assert!(matches!(gym.step(a, rng), Err(RlError::EpisodeOver)));
            gym.reset(rng);
            elapsed = 0;
        }
    }
    Ok(())
}

proptest! {
    #[test]
    fn prop_cosine_similarity_is_bounded_and_symmetric(
        pair in (1usize..64).prop_flat_map(|n| (
            proptest::collection::vec(finite_f64(), n),
            proptest::collection::vec(finite_f64(), n),
        ))
    ) {
        let (a, b) = pair;
        let ab = cosine_similarity(&a, &b).unwrap();
        let ba = cosine_similarity(&b, &a).unwrap();
        prop_assert!((-1.0..=1.0).contains(&ab), "cos = {}", ab);
        prop_assert_eq!(ab.to_bits(), ba.to_bits());
        // A vector is maximally similar to itself unless it is zero.
        let aa = cosine_similarity(&a, &a).unwrap();
        if a.iter().any(|&x| x != 0.0) {
            prop_assert!((aa - 1.0).abs() < 1e-12, "cos(a, a) = {}", aa);
        } else {
            prop_assert_eq!(aa, 0.0);
        }
    }

    #[test]
    fn prop_save_load_round_trips_bit_exactly(q in linear_q()) {
        let bytes = persist::to_bytes(&q).unwrap();
        let back: LinearQ = persist::from_bytes(&bytes).unwrap();
        prop_assert_eq!(back.num_actions(), q.num_actions());
        prop_assert_eq!(back.dim(), q.dim());
        for (x, y) in q.weights().iter().zip(back.weights()) {
            prop_assert_eq!(x.to_bits(), y.to_bits());
        }
    }

    #[test]
    fn prop_any_corruption_of_a_saved_file_is_detected(
        q in linear_q(),
        pos in any::<prop::sample::Index>(),
        flip in 1u8..=255,
        cut in any::<prop::sample::Index>(),
        extra in proptest::collection::vec(any::<u8>(), 1..8),
    ) {
        let bytes = persist::to_bytes(&q).unwrap();
        // Any change to any one byte: CRC-32 detects every burst of <= 32 bits.
        let mut bad = bytes.clone();
        bad[pos.index(bytes.len())] ^= flip;
        prop_assert!(persist::from_bytes::<LinearQ>(&bad).is_err());
        // Any truncation.
        let n = cut.index(bytes.len());
        prop_assert!(persist::from_bytes::<LinearQ>(&bytes[..n]).is_err());
        // Any appended bytes.
        let mut long = bytes.clone();
        long.extend_from_slice(&extra);
        prop_assert!(persist::from_bytes::<LinearQ>(&long).is_err());
    }

    #[test]
    fn prop_time_limit_never_reports_terminated(
        len in 2usize..12,
        max_steps in 1usize..40,
        actions in proptest::collection::vec(0usize..2, 1..200),
        seed in any::<u64>(),
    ) {
        let mut env = TimeLimit::new(Corridor::new(len).unwrap(), max_steps).unwrap();
        let mut rng = Seed::root(seed).rng();
        env.reset(&mut rng);
        let mut t = 0;
        for a in actions {
            let step = env.step(a, &mut rng).unwrap();
            t += 1;
            prop_assert!(!step.status.is_terminated(), "{:?}", step.status);
            prop_assert_eq!(step.status.is_truncated(), t == max_steps);
            prop_assert_eq!(step.status == EpisodeStatus::Truncated, t == max_steps);
            if step.status.is_done() {
                prop_assert!(env.step(a, &mut rng).is_err());
                env.reset(&mut rng);
                t = 0;
            }
        }
    }

    #[test]
    fn prop_single_task_flags_follow_gymnasiums_time_limit(
        len in 2usize..10,
        max_steps in 1usize..30,
        slip in 0.0..0.5f64,
        world_ends in any::<bool>(),
        goal in 0usize..10,
        actions in proptest::collection::vec(0usize..2, 1..200),
        seed in any::<u64>(),
    ) {
        let mut rng = Seed::root(seed).rng();
        let task = GoalTask::new(move |s: &usize| *s == goal % len, GoalRewards::NAVIGATION);
        if world_ends {
            // The last cell is terminal in the environment itself.
            let world = SlipperyCorridor::new(len, Probability::new(slip).unwrap()).unwrap();
            let env = TimeLimit::new(world, max_steps).unwrap();
            gym_flags_match(SingleTask::new(env, task), |s| *s + 1 == len, max_steps, &actions, &mut rng)?;
        } else {
            let env = TimeLimit::new(Corridor::new(len).unwrap(), max_steps).unwrap();
            gym_flags_match(SingleTask::new(env, task), |_| false, max_steps, &actions, &mut rng)?;
        }
    }

    #[test]
    fn prop_same_seed_gives_identical_trajectories(seed in any::<u64>(), slip in 0.0..0.5f64) {
        let run = |seed: u64| {
            let mut env = TimeLimit::new(
                rl_core::toy::SlipperyCorridor::new(8, rl_core::params::Probability::new(slip).unwrap()).unwrap(),
                40,
            ).unwrap();
            let features = Tabular::new(8).unwrap();
            let mut q = LinearQ::zeros(2, 8).unwrap();
            let mut learner = QLambda::new(QLambdaParams::new(0.3, 0.9, 0.9).unwrap(), &q);
            let policy = EpsilonGreedy::new(0.3).unwrap();
            let root = Seed::root(seed);
            let (mut env_rng, mut pol_rng) = (root.child("env").rng(), root.child("policy").rng());
            let mut trace = Vec::new();
            for _ in 0..5 {
                let mut s = env.reset(&mut env_rng);
                loop {
                    let x = features.features(&s).unwrap();
                    let a = policy.select(&q.q_values(&x).unwrap(), &mut pol_rng).unwrap();
                    let step = env.step(a, &mut env_rng).unwrap();
                    let r = if step.status.is_terminated() { 1.0 } else { 0.0 };
                    let x2 = features.features(&step.state).unwrap();
                    learner.update(&mut q, &Experience { x: &x, action: a, reward: r, x_next: &x2, status: step.status }).unwrap();
                    trace.push((s, a));
                    s = step.state;
                    if step.status.is_done() { break; }
                }
            }
            (trace, q.weights().iter().map(|w| w.to_bits()).collect::<Vec<_>>())
        };
        prop_assert_eq!(run(seed), run(seed));
    }

    #[test]
    fn prop_one_hot_bins_activate_one_feature_per_dimension(
        xs in proptest::collection::vec(-100.0..100.0f64, 1..5),
        bins in 1usize..120,
    ) {
        let spec = BinSpec::new(-50.0, 50.0, bins).unwrap();
        let map = OneHotBins::new(vec![spec; xs.len()]).unwrap();
        let x = map.features(&xs).unwrap();
        prop_assert_eq!(x.len(), xs.len());
        for (d, &i) in x.indices().iter().enumerate() {
            prop_assert!((i as usize) >= d * bins && (i as usize) < (d + 1) * bins);
        }
    }

    #[test]
    fn prop_lazy_traces_equal_eagerly_decayed_traces(
        ops in proptest::collection::vec((0usize..50, 0u8..4), 1..400),
        factor in prop_oneof![0.0..=1.0f64, Just(0.81), Just(1.0), Just(0.0)],
        threshold in prop_oneof![0.0..0.5f64, Just(1e-4), Just(0.0)],
    ) {
        // Reference: a dense trace vector multiplied by the factor every
        // step and zeroed below the threshold, as eq. 2.8 reads.
        let mut dense = vec![0.0f64; 50];
        let mut e = rl_core::traces::SparseTraces::new(50, factor, threshold).unwrap();
        let mut w = vec![0.0f64; 50];
        let mut w_ref = vec![0.0f64; 50];
        for (i, op) in ops {
            match op {
                0 => { e.clear(); dense.fill(0.0); }
                1 | 2 => { e.replace(i).unwrap(); dense[i] = 1.0; }
                _ => {
                    e.apply(&mut w, 0.5).unwrap();
                    for (wr, d) in w_ref.iter_mut().zip(&dense) { if *d != 0.0 { *wr += 0.5 * d; } }
                    e.advance();
                    for d in dense.iter_mut() {
                        *d *= factor;
                        if *d == 0.0 || d.abs() < threshold { *d = 0.0; }
                    }
                }
            }
            for (j, d) in dense.iter().enumerate() {
                prop_assert_eq!(e.get(j).to_bits(), d.to_bits(), "weight {}", j);
            }
            prop_assert_eq!(e.len(), dense.iter().filter(|&&d| d != 0.0).count());
            prop_assert!(e.iter().all(|(_, v)| v > 0.0 && v <= 1.0));
        }
        for (a, b) in w.iter().zip(&w_ref) {
            prop_assert_eq!(a.to_bits(), b.to_bits());
        }
        // Round-trips through the checked deserialiser.
        let cfg = bincode::config::standard();
        let bytes = bincode::serde::encode_to_vec(&e, cfg).unwrap();
        let (back, _): (rl_core::traces::SparseTraces, usize) = bincode::serde::decode_from_slice(&bytes, cfg).unwrap();
        prop_assert_eq!(back, e);
    }
}
