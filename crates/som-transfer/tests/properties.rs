//! Property tests of the map, its growth rules, the online update and
//! save/load. Expensive properties run 16 cases by default;
//! PROPTEST_CASES (`cargo xtask proptest`) overrides.

use proptest::prelude::*;
use rl_core::persist;
use rl_core::seed::Seed;
use rl_core::similarity::cosine_similarity;
use som_transfer::{
    Distance, Growth, GrowthKind, GsomGrowth, KnowledgeBase, NewNodeError, SmallMap, Som, SomError,
    SomParams, SquareGrowth,
};
use std::cell::RefCell;

fn cases(default: u32) -> u32 {
    std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

fn vectors(n: usize, dim: usize) -> impl Strategy<Value = Vec<Vec<f64>>> {
    prop::collection::vec(prop::collection::vec(-2.0f64..2.0, dim), 1..=n)
}

fn quick(iterations: usize, growth: GrowthKind) -> SomParams {
    let mut p = SomParams::author();
    p.iterations = iterations;
    p.sigma_decay = som_transfer::Decay::Exponential {
        tau: iterations as f64 / 50f64.ln(),
    };
    p.kappa_decay = som_transfer::Decay::Exponential {
        tau: iterations as f64,
    };
    p.growth = growth;
    p.max_nodes = 400;
    p
}

/// Records, for every iteration, `(N before, E before, E after, N after)`,
/// and applies square growth.
struct Recorder {
    rule: SquareGrowth,
    log: RefCell<Vec<(usize, f64, f64, usize)>>,
}

impl Growth for Recorder {
    fn after_iteration(&self, som: &mut Som, before: f64) -> Result<bool, SomError> {
        let (n, after) = (som.len(), som.total_error());
        let grew = self.rule.after_iteration(som, before)?;
        self.log.borrow_mut().push((n, before, after, som.len()));
        Ok(grew)
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(cases(256)))]

    #[test]
    fn prop_cosine_is_bounded_symmetric_and_matches_the_map(
        a in prop::collection::vec(-1e3f64..1e3, 1..40),
        scale in prop::sample::select(vec![1e-200, 1e-3, 1.0, 1e200]),
    ) {
        let b: Vec<f64> = a.iter().rev().map(|x| x * scale + 0.5).collect();
        let ab = cosine_similarity(&a, &b).unwrap();
        let ba = cosine_similarity(&b, &a).unwrap();
        prop_assert!((-1.0..=1.0).contains(&ab));
        prop_assert_eq!(ab, ba);
        // The map's fast cosine agrees with rl-core's (eq. 5.1).
        let som = Som::from_weights(1, 1, a.len(), b.clone(), SomParams::author()).unwrap();
        let (_, fast) = som.best_match(&a).unwrap();
        prop_assert!((fast - ab).abs() < 1e-12, "{} vs {}", fast, ab);
    }

    #[test]
    fn prop_bad_parameters_are_typed_errors(
        bad in prop::sample::select(vec![f64::NAN, f64::INFINITY, -1.0, 0.0, -0.0]),
        field in 0usize..5,
    ) {
        let mut p = SomParams::author();
        match field {
            0 => p.sigma0 = bad,
            1 => p.kappa0 = bad,
            2 => p.sigma_decay = som_transfer::Decay::Exponential { tau: bad },
            3 => p.kappa_decay = som_transfer::Decay::Exponential { tau: bad },
            _ => prop_assert!(SquareGrowth::new(bad, NewNodeError::Zero).is_err()),
        }
        if field < 4 {
            prop_assert!(matches!(p.check(), Err(SomError::Param(_))));
            let mut rng = Seed::root(0).rng();
            prop_assert!(matches!(Som::random(2, 2, 3, p, &mut rng), Err(SomError::Param(_))));
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(cases(16)))]

    #[test]
    fn prop_square_map_stays_square_and_grows_only_when_eq_5_3_fires(
        inputs in vectors(12, 6),
        gt in 0.01f64..0.5,
        seed in any::<u64>(),
    ) {
        let rule = SquareGrowth::new(gt, NewNodeError::Zero).unwrap();
        let mut som = Som::random(2, 2, 6, quick(20, GrowthKind::Square(rule)), &mut Seed::root(seed).rng()).unwrap();
        let rec = Recorder { rule, log: RefCell::new(Vec::new()) };
        som.train_with(&inputs, &rec, &mut Seed::root(seed).child("train").rng()).unwrap();
        prop_assert!(som.is_full_square().is_some());
        for &(n, before, after, n_after) in rec.log.borrow().iter() {
            let fires = (after - before) / n as f64 > gt;
            let s = n.isqrt() + 1;
            prop_assert_eq!(n_after, if fires { s * s } else { n });
        }
    }

    #[test]
    fn prop_gsom_grows_from_the_boundary_into_a_connected_map(
        inputs in vectors(10, 4),
        gt in 0.5f64..4.0,
        seed in any::<u64>(),
    ) {
        let mut p = quick(10, GrowthKind::Gsom(GsomGrowth::new(gt, 0.5).unwrap()));
        p.distance = Distance::Euclidean;
        p.max_nodes = 60;
        let mut som = Som::random(2, 2, 4, p, &mut Seed::root(seed).rng()).unwrap();
        som.train(&inputs, &mut Seed::root(seed).child("t").rng()).unwrap();
        prop_assert!(som.len() >= 4 && som.len() <= 60);
        // Every node after the first four is a 4-neighbour of an earlier one.
        for i in 4..som.len() {
            let (r, c) = som.coord(i);
            let parent = (0..i).any(|k| {
                let (a, b) = som.coord(k);
                (a - r).abs() + (b - c).abs() == 1
            });
            prop_assert!(parent, "node {} at {:?} is detached", i, (r, c));
        }
        prop_assert!(som.weights().iter().all(|w| w.is_finite()));
    }

    #[test]
    fn prop_online_update_keeps_nodes_and_stays_in_the_convex_hull(
        tasks in vectors(5, 5),
        seed in any::<u64>(),
    ) {
        // The real invariant: every update w += c (x - w) has c in [0, 1]
        // and x among the old nodes and the new task, and new nodes are
        // means of old ones, so after an update every node lies in the
        // convex hull of the old nodes and the new task (checked on its
        // bounding box); and no node is ever dropped.
        let mut rng = Seed::root(seed).rng();
        let mut kb = KnowledgeBase::new(5, 2, quick(15, GrowthKind::author_square()), SmallMap::Keep, &mut rng).unwrap();
        for t in &tasks {
            let before = kb.som().clone();
            kb.add_task(t, &mut rng).unwrap();
            let after = kb.som();
            prop_assert!(after.len() >= before.len());
            for (k, &tk) in t.iter().enumerate() {
                let mut lo = tk;
                let mut hi = tk;
                for i in 0..before.len() {
                    lo = lo.min(before.node(i)[k]);
                    hi = hi.max(before.node(i)[k]);
                }
                for i in 0..after.len() {
                    let w = after.node(i)[k];
                    prop_assert!(w >= lo - 1e-12 && w <= hi + 1e-12, "{} outside [{}, {}]", w, lo, hi);
                }
            }
        }
        prop_assert_eq!(kb.tasks_added(), tasks.len() as u64);
    }

    #[test]
    fn prop_save_load_round_trips_and_catches_corruption(
        inputs in vectors(6, 3),
        gsom in any::<bool>(),
        seed in any::<u64>(),
        flip in any::<prop::sample::Index>(),
    ) {
        let growth = if gsom { GrowthKind::Gsom(GsomGrowth::new(0.3, 0.5).unwrap()) } else { GrowthKind::author_square() };
        let mut rng = Seed::root(seed).rng();
        let mut kb = KnowledgeBase::new(3, 2, quick(8, growth), SmallMap::Reinitialise, &mut rng).unwrap();
        for x in &inputs {
            kb.add_task(x, &mut rng).unwrap();
        }
        let bytes = persist::to_bytes(&kb).unwrap();
        let back: KnowledgeBase = persist::from_bytes(&bytes).unwrap();
        prop_assert_eq!(&back, &kb);
        let som_bytes = persist::to_bytes(kb.som()).unwrap();
        prop_assert_eq!(&persist::from_bytes::<Som>(&som_bytes).unwrap(), kb.som());
        let mut bad = bytes.clone();
        let i = flip.index(bad.len());
        bad[i] ^= 0x01;
        prop_assert!(persist::from_bytes::<KnowledgeBase>(&bad).is_err());
    }

    #[test]
    fn prop_training_is_deterministic_per_seed(inputs in vectors(6, 4), seed in any::<u64>()) {
        let run = || {
            let mut rng = Seed::root(seed).rng();
            let mut som = Som::random(2, 2, 4, quick(12, GrowthKind::author_square()), &mut rng).unwrap();
            som.train(&inputs, &mut rng).unwrap();
            som
        };
        prop_assert_eq!(run(), run());
    }
}
