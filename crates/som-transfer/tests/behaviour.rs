//! Deterministic checks of growth, geometry, analysis and crafted files.

use rl_core::persist;
use rl_core::seed::Seed;
use som_transfer::{
    Distance, GrowthKind, GsomGrowth, KnowledgeBase, SmallMap, Som, SomError, SomParams,
};

fn orthogonal(k: usize, dim: usize) -> Vec<Vec<f64>> {
    (0..k)
        .map(|i| {
            (0..dim)
                .map(|j| if j % k == i { 1.0 } else { 0.0 })
                .collect()
        })
        .collect()
}

fn short(iterations: usize) -> SomParams {
    let mut p = SomParams::author();
    p.iterations = iterations;
    p.sigma_decay = som_transfer::Decay::Exponential {
        tau: iterations as f64 / 50f64.ln(),
    };
    p.kappa_decay = som_transfer::Decay::Exponential {
        tau: iterations as f64,
    };
    p
}

#[test]
fn square_growth_fires_for_diverse_tasks_and_not_for_one() {
    let mut rng = Seed::root(1).rng();
    let mut som = Som::random(2, 2, 10, short(100), &mut rng).unwrap();
    let report = som.train(&orthogonal(5, 10), &mut rng).unwrap();
    assert!(report.growth_events > 0 && som.len() > 4, "{report:?}");
    assert!(som.is_full_square().is_some());
    assert_eq!(som.len(), (2 + report.growth_events).pow(2));
    let mut som = Som::random(2, 2, 10, short(100), &mut rng).unwrap();
    let report = som.train(&[vec![1.0; 10]], &mut rng).unwrap();
    assert_eq!((report.growth_events, som.len()), (0, 4));
}

#[test]
fn square_growth_initialises_new_nodes_from_old_neighbours() {
    let w = vec![1.0, 2.0, 3.0, 4.0]; // 2 x 2, dim 1: (0,0)=1 (0,1)=2 (1,0)=3 (1,1)=4
    let mut som = Som::from_weights(2, 2, 1, w, SomParams::author()).unwrap();
    som.errors_mut().copy_from_slice(&[0.1, 0.2, 0.3, 0.4]);
    som.grow_square(0.0).unwrap();
    let at = |r, c| som.node(som.node_at((r, c)).unwrap())[0];
    assert_eq!(
        [at(0, 0), at(0, 1), at(1, 0), at(1, 1)],
        [1.0, 2.0, 3.0, 4.0]
    );
    assert_eq!(at(0, 2), 3.0); // mean of (0,1), (1,1)
    assert_eq!(at(1, 2), 3.0); // mean of (0,1), (1,1)
    assert_eq!(at(2, 0), 3.5); // mean of (1,0), (1,1)
    assert_eq!(at(2, 1), 3.5);
    assert_eq!(at(2, 2), 4.0); // only (1,1)
    assert_eq!(som.errors()[som.node_at((1, 1)).unwrap()], 0.4);
    assert_eq!(som.errors()[som.node_at((2, 2)).unwrap()], 0.0);
    // Only a full square can grow square.
    let mut rect = Som::from_weights(1, 2, 1, vec![0.0, 1.0], SomParams::author()).unwrap();
    assert!(matches!(
        rect.grow_square(0.0),
        Err(SomError::NotSquare { nodes: 2 })
    ));
}

#[test]
fn gsom_growth_spreads_a_map_over_distant_inputs() {
    let mut p = short(40);
    p.distance = Distance::Euclidean;
    p.growth = GrowthKind::Gsom(GsomGrowth::new(0.5, 0.5).unwrap());
    p.max_nodes = 100;
    let mut rng = Seed::root(2).rng();
    let mut som = Som::random(2, 2, 2, p, &mut rng).unwrap();
    let inputs: Vec<Vec<f64>> = (0..25)
        .map(|i| vec![(i % 5) as f64 * 3.0, (i / 5) as f64 * 3.0])
        .collect();
    let qe_before = som.quantization_error(&inputs).unwrap();
    let report = som.train(&inputs, &mut rng).unwrap();
    assert!(som.len() > 4 && report.growth_events > 0, "{report:?}");
    assert!(som.quantization_error(&inputs).unwrap() < qe_before / 2.0);
}

#[test]
fn max_nodes_caps_growth() {
    let mut p = short(100);
    p.max_nodes = 9;
    let mut rng = Seed::root(3).rng();
    let mut som = Som::random(2, 2, 10, p, &mut rng).unwrap();
    som.train(&orthogonal(10, 10), &mut rng).unwrap();
    assert_eq!(som.len(), 9);
}

#[test]
fn batch_bmus_equal_single_best_matches() {
    let mut rng = Seed::root(4).rng();
    let mut som = Som::random(3, 3, 6, short(30), &mut rng).unwrap();
    let inputs = orthogonal(6, 6);
    som.train(&inputs, &mut rng).unwrap();
    let batch = som.bmus(&inputs).unwrap();
    for (x, b) in inputs.iter().zip(&batch) {
        assert_eq!(som.best_match(x).unwrap().0, *b);
    }
    let labels = som.most_similar_task(&inputs).unwrap();
    assert_eq!(labels.len(), som.len());
    assert_eq!(
        som.nodes_per_task(&inputs).unwrap().iter().sum::<usize>(),
        som.len()
    );
    assert!(som.topographic_error(&inputs).unwrap() <= 1.0);
    assert!(matches!(
        som.bmus(&[vec![1.0; 5]]),
        Err(SomError::Dimension(_))
    ));
    assert!(matches!(
        som.bmus(&[vec![f64::NAN; 6]]),
        Err(SomError::NonFinite { .. })
    ));
    assert!(matches!(som.bmus::<Vec<f64>>(&[]), Err(SomError::NoInputs)));
}

#[test]
fn thesis_text_preset_trains_and_differs_from_the_author_preset() {
    let inputs = orthogonal(4, 8);
    let mut a = Som::from_weights(2, 2, 8, vec![0.5; 32], SomParams::author()).unwrap();
    let mut t = a.clone();
    let mut p = SomParams::thesis_text(0.1).unwrap();
    p.iterations = 200;
    t.set_params(p).unwrap();
    let mut pa = *a.params();
    pa.iterations = 200;
    a.set_params(pa).unwrap();
    a.train(&inputs, &mut Seed::root(5).rng()).unwrap();
    t.train(&inputs, &mut Seed::root(5).rng()).unwrap();
    assert_ne!(a.weights(), t.weights());
    assert!(t.weights().iter().all(|w| w.is_finite()));
}

#[test]
fn crafted_maps_are_rejected_on_load() {
    let som = Som::from_weights(1, 2, 2, vec![1.0, 0.0, 0.0, 1.0], SomParams::author()).unwrap();
    let json = serde_json::to_string(&som).unwrap();
    let dup = json.replacen("[0,1]", "[0,0]", 1);
    assert_ne!(dup, json);
    assert!(serde_json::from_str::<Som>(&dup).is_err());
    let nan_sigma = json.replacen("\"sigma0\":50.0", "\"sigma0\":-1.0", 1);
    assert_ne!(nan_sigma, json);
    assert!(serde_json::from_str::<Som>(&nan_sigma).is_err());
    assert_eq!(serde_json::from_str::<Som>(&json).unwrap(), som);
    // The derived index is claimed from the load's allocation budget.
    let bytes = persist::to_bytes(&som).unwrap();
    assert!(persist::from_bytes_with_budget::<Som>(&bytes, 0).is_err());
    assert!(persist::from_bytes_with_budget::<Som>(&bytes, 1 << 20).is_ok());
    // A knowledge base is not a map.
    let mut rng = Seed::root(6).rng();
    let kb = KnowledgeBase::new(2, 2, SomParams::author(), SmallMap::Keep, &mut rng).unwrap();
    let kb_bytes = persist::to_bytes(&kb).unwrap();
    assert!(persist::from_bytes::<Som>(&kb_bytes).is_err());
}

#[test]
fn input_span_training_equals_direct_training() {
    use rand::RngExt;
    use som_transfer::Algorithm;
    let mut rng = Seed::root(8).rng();
    let dim = 40;
    let inputs: Vec<Vec<f64>> = (0..7)
        .map(|_| (0..dim).map(|_| rng.random_range(-1.0..1.0)).collect())
        .collect();
    for (schedule, growth) in [
        (som_transfer::Schedule::Passes, GrowthKind::author_square()),
        (som_transfer::Schedule::Samples, GrowthKind::Off),
    ] {
        let mut p = short(60);
        p.schedule = schedule;
        p.growth = growth;
        let base = Som::random(2, 2, dim, p, &mut Seed::root(9).rng()).unwrap();
        let run = |algorithm| {
            let mut som = base.clone();
            let mut q = p;
            q.algorithm = algorithm;
            som.set_params(q).unwrap();
            let report = som.train(&inputs, &mut Seed::root(10).rng()).unwrap();
            (som, report)
        };
        let (direct, rd) = run(Algorithm::Direct);
        let (span, rs) = run(Algorithm::InputSpan);
        let (scaled, rc) = run(Algorithm::InputSpanScaled);
        // The scaled rows change no step's arithmetic, only the rebuilt
        // weights' rounding.
        assert_eq!(rs.total_error, rc.total_error);
        assert_eq!(rs.growth_events, rc.growth_events);
        let worst = span
            .weights()
            .iter()
            .zip(scaled.weights())
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(worst < 1e-12, "scaled rows: {worst:e}");
        assert_eq!(rd.growth_events, rs.growth_events);
        assert_eq!(direct.len(), span.len());
        if growth != GrowthKind::Off {
            assert!(rd.growth_events > 0, "the comparison covers growth");
        }
        let worst = direct
            .weights()
            .iter()
            .zip(span.weights())
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(worst < 1e-9, "{schedule:?}: {worst:e}");
        let e = (rd.total_error - rs.total_error).abs();
        assert!(e < 1e-8 * rd.total_error.max(1.0), "{e}");
    }
}

#[test]
fn an_update_can_lower_an_old_tasks_best_similarity() {
    // "Every stored task keeps a node at least as similar as before" does
    // not hold even without growth: the update pulls every node towards the
    // new task (sigma starts at 50, wider than the map). The invariant that
    // does hold (nodes stay in the convex hull of the old nodes and the new
    // task) is a property test.
    let mut p = short(100);
    p.growth = GrowthKind::Off;
    let mut rng = Seed::root(11).rng();
    let mut kb = KnowledgeBase::new(4, 2, p, SmallMap::Keep, &mut rng).unwrap();
    let a = [1.0, 0.0, 0.0, 0.0];
    kb.add_task(&a, &mut rng).unwrap();
    let before = kb.most_similar_node(&a).unwrap().1;
    let report = kb.add_task(&[0.0, 1.0, 0.0, 0.0], &mut rng).unwrap();
    assert_eq!(report.growth_events, 0);
    let after = kb.most_similar_node(&a).unwrap().1;
    assert!(after < before, "{after} >= {before}");
}

/// MiniSom's step written plainly: winner by `|x - w|^2` (first index on
/// ties), then every node moved by `kappa h`.
fn plain_euclidean_training(
    rows: usize,
    cols: usize,
    dim: usize,
    w: &mut [f64],
    data: &[Vec<f64>],
    p: &SomParams,
    order: &[usize],
) {
    let t_total = order.len();
    for (t, &i) in order.iter().enumerate() {
        let x = &data[i];
        let sigma = p.sigma_decay.at(p.sigma0, t, t_total);
        let kappa = p.kappa_decay.at(p.kappa0, t, t_total);
        let mut best = (0, f64::INFINITY);
        for j in 0..rows * cols {
            let d: f64 = w[j * dim..(j + 1) * dim]
                .iter()
                .zip(x)
                .map(|(a, b)| (a - b) * (a - b))
                .sum();
            if d < best.1 {
                best = (j, d);
            }
        }
        let (wr, wc) = ((best.0 / cols) as i64, (best.0 % cols) as i64);
        let d2s = 2.0 * sigma * sigma;
        let g = |k: i64| (-((k * k) as f64) / d2s).exp();
        for j in 0..rows * cols {
            let (r, c) = ((j / cols) as i64, (j % cols) as i64);
            let coef = g((r - wr).abs()) * g((c - wc).abs()) * kappa;
            for (wv, xv) in w[j * dim..(j + 1) * dim].iter_mut().zip(x) {
                *wv += coef * (xv - *wv);
            }
        }
    }
}

#[test]
fn euclidean_training_equals_the_plain_full_update_bit_for_bit() {
    // A narrow neighbourhood on a wide map, so most nodes get steps too
    // small to change any bit, which the map skips; the weights must still
    // be exactly those of the full update (the winners agree here: random
    // data have no near-ties).
    use rand::RngExt;
    let mut rng = Seed::root(21).rng();
    let (rows, cols, dim) = (12, 9, 13);
    let data: Vec<Vec<f64>> = (0..40)
        .map(|_| (0..dim).map(|_| rng.random_range(0.5..2.0)).collect())
        .collect();
    let w0: Vec<f64> = (0..rows * cols * dim)
        .map(|_| rng.random_range(0.5..2.0))
        .collect();
    let p = SomParams::minisom(0.8, 0.5, 600).unwrap();
    let order: Vec<usize> = (0..600).map(|_| rng.random_range(0..data.len())).collect();
    let mut som = Som::from_weights(rows, cols, dim, w0.clone(), p).unwrap();
    som.train_in_order(&data, &order, &mut Seed::root(0).rng())
        .unwrap();
    let mut plain = w0.clone();
    plain_euclidean_training(rows, cols, dim, &mut plain, &data, &p, &order);
    assert_eq!(som.weights(), &plain[..]);
    assert_ne!(&plain[..], &w0[..]);
}

#[test]
fn the_fast_node_look_up_equals_the_naive_scan() {
    use rand::RngExt;
    let mut rng = Seed::root(31).rng();
    let dim = 57;
    let mut kb = KnowledgeBase::new(dim, 3, short(30), SmallMap::Keep, &mut rng).unwrap();
    for _ in 0..3 {
        let t: Vec<f64> = (0..dim).map(|_| rng.random_range(-1.0..1.0)).collect();
        kb.add_task(&t, &mut rng).unwrap();
    }
    for _ in 0..50 {
        let x: Vec<f64> = (0..dim).map(|_| rng.random_range(-1.0..1.0)).collect();
        let (node, cos) = kb.most_similar_node(&x).unwrap();
        let naive: Vec<f64> = (0..kb.som().len())
            .map(|i| kb.som().similarity(i, &x).unwrap())
            .collect();
        let best = naive.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        assert!((cos - best).abs() < 1e-12, "{cos} vs {best}");
        assert!((naive[node] - best).abs() < 1e-12);
    }
    assert!(kb.most_similar_node(&[1.0; 3]).is_err());
    assert!(kb.most_similar_node(&vec![f64::NAN; dim]).is_err());
}
