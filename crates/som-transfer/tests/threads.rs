//! `Som::train_threads` and `Som::train_in_order_threads`: the nodes split
//! between threads give the serial run's weights, errors and report bit
//! for bit, for any thread count, and leave the generator where the serial
//! run leaves it; maps the split does not apply to train as before.

use proptest::prelude::*;
use rand::RngExt;
use rl_core::seed::Seed;
use som_transfer::{Decay, Schedule, Som, SomError, SomParams};

fn bits(som: &Som) -> (Vec<u64>, Vec<u64>) {
    (
        som.weights().iter().map(|w| w.to_bits()).collect(),
        som.errors().iter().map(|e| e.to_bits()).collect(),
    )
}

fn data(seed: u64, m: usize, dim: usize) -> Vec<Vec<f64>> {
    let mut rng = Seed::root(seed).child("data").rng();
    (0..m)
        .map(|_| (0..dim).map(|_| rng.random::<f64>() * 4.0 - 2.0).collect())
        .collect()
}

/// Serial and split runs of the same map on the same data and seed: the
/// maps, the reports and the generators' next draws.
fn both(
    base: &Som,
    inputs: &[Vec<f64>],
    threads: usize,
    order: Option<&[usize]>,
) -> ((Som, u64), (Som, u64)) {
    let run = |t: usize| {
        let mut som = base.clone();
        let mut rng = Seed::root(9).child("train").rng();
        let report = match (order, t) {
            (None, 0) => som.train(inputs, &mut rng),
            (None, t) => som.train_threads(inputs, t, &mut rng),
            (Some(o), 0) => som.train_in_order(inputs, o, &mut rng),
            (Some(o), t) => som.train_in_order_threads(inputs, o, t, &mut rng),
        }
        .unwrap();
        assert_eq!(report.nodes_after, som.len());
        assert_eq!(report.total_error.to_bits(), som.total_error().to_bits());
        (som, rng.random::<u64>())
    };
    (run(0), run(threads))
}

fn minisom_map(rows: usize, cols: usize, dim: usize, schedule: Schedule, cutoff: f64) -> Som {
    let mut p = SomParams::minisom(1.5, 0.5, 3).unwrap();
    p.schedule = schedule;
    p.cutoff = cutoff;
    let mut rng = Seed::root(4).child("map").rng();
    let w: Vec<f64> = (0..rows * cols * dim)
        .map(|_| rng.random::<f64>() * 2.0 - 1.0)
        .collect();
    Som::from_weights(rows, cols, dim, w, p).unwrap()
}

#[test]
fn split_runs_equal_the_serial_run_bit_for_bit() {
    // 9 x 7 = 63 nodes: contiguous parts of unequal size for 2, 4 and 5
    // threads, and more threads than the 64-thread cap; a dimension that
    // is not a multiple of the 8 accumulator lanes.
    for (schedule, cutoff) in [
        (Schedule::Passes, 0.0),
        (Schedule::Samples, 0.0),
        (Schedule::Passes, 1e-9),
    ] {
        let base = minisom_map(9, 7, 13, schedule, cutoff);
        let inputs = data(1, 60, 13);
        for threads in [1, 2, 3, 4, 5, 64] {
            let ((a, ra), (b, rb)) = both(&base, &inputs, threads, None);
            assert!(
                bits(&a) == bits(&b),
                "{schedule:?} {cutoff} {threads} threads"
            );
            assert_eq!(ra, rb, "the generator ends elsewhere ({threads} threads)");
            // Training moved the map: the comparison is not vacuous.
            assert!(bits(&a) != bits(&base));
        }
    }
}

#[test]
fn split_runs_in_a_fixed_order_equal_the_serial_run() {
    let base = minisom_map(6, 9, 9, Schedule::Samples, 0.0);
    let inputs = data(2, 30, 9);
    let order: Vec<usize> = (0..500).map(|t| (t * 7) % inputs.len()).collect();
    for threads in [2, 3, 5] {
        let ((a, ra), (b, rb)) = both(&base, &inputs, threads, Some(&order));
        assert!(bits(&a) == bits(&b), "{threads} threads");
        assert_eq!(ra, rb);
    }
}

/// Ties: identical nodes score the same for every input, and the winner
/// must be the lowest of them in node order whichever thread holds it:
/// with the first 16 nodes far away, the tie is among nodes 16-47, which
/// two or three threads share.
#[test]
fn ties_go_to_the_lowest_node_across_parts() {
    let mut p = SomParams::minisom(0.3, 0.5, 40).unwrap();
    p.sigma_decay = Decay::Constant;
    let (rows, cols, dim) = (6, 8, 3);
    let w: Vec<f64> = (0..rows * cols * dim)
        .map(|k| if k < 16 * dim { 50.0 } else { 0.25 })
        .collect();
    let base = Som::from_weights(rows, cols, dim, w, p).unwrap();
    let inputs = data(3, 10, dim);
    for threads in [2, 3] {
        let ((a, _), (b, _)) = both(&base, &inputs, threads, None);
        assert!(bits(&a) == bits(&b), "{threads} threads");
    }
}

#[test]
fn maps_the_split_does_not_apply_to_train_as_before() {
    let inputs = data(4, 8, 6);
    let mut rng = Seed::root(5).rng();
    // Cosine (the knowledge base's distance), with square growth.
    let cosine = Som::random(
        3,
        3,
        6,
        SomParams::author().with_iterations(20).unwrap(),
        &mut rng,
    )
    .unwrap();
    // Euclidean with the random tie-break (draws from the generator).
    let mut p = SomParams::minisom(1.0, 0.5, 30).unwrap();
    p.tie_break = som_transfer::TieBreak::Random;
    let random_ties = Som::from_weights(4, 5, 6, vec![0.5; 4 * 5 * 6], p).unwrap();
    // Euclidean with square growth.
    let mut p = SomParams::minisom(1.0, 0.5, 30).unwrap();
    p.growth = som_transfer::GrowthKind::author_square();
    let growing = Som::random(2, 2, 6, p, &mut rng).unwrap();
    for base in [cosine, random_ties, growing] {
        let ((a, ra), (b, rb)) = both(&base, &inputs, 2, None);
        assert!(bits(&a) == bits(&b));
        assert_eq!(ra, rb);
        assert!(bits(&a) != bits(&base));
    }
}

#[test]
fn bad_arguments_are_typed_errors() {
    let base = minisom_map(3, 3, 4, Schedule::Passes, 0.0);
    let inputs = data(6, 5, 4);
    let mut rng = Seed::root(1).rng();
    let mut som = base.clone();
    assert!(matches!(
        som.train_threads(&inputs, 0, &mut rng),
        Err(SomError::Param(_))
    ));
    assert!(matches!(
        som.train_in_order_threads(&inputs, &[0, 9], 2, &mut rng),
        Err(SomError::BadIndex { index: 9, len: 5 })
    ));
    let short = vec![vec![1.0; 3]];
    assert!(som.train_threads(&short, 2, &mut rng).is_err());
    let nan = vec![vec![f64::NAN; 4]];
    assert!(matches!(
        som.train_threads(&nan, 2, &mut rng),
        Err(SomError::NonFinite { .. })
    ));
    // Nothing moved on a rejected call.
    assert!(som == base);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]

    /// Any map shape, dimension, data, schedule and thread count: the
    /// split run is the serial run.
    #[test]
    fn prop_split_equals_serial(
        rows in 1usize..12,
        cols in 2usize..10,
        dim in 1usize..20,
        m in 1usize..25,
        threads in 1usize..6,
        passes in any::<bool>(),
        seed in any::<u64>(),
    ) {
        let schedule = if passes { Schedule::Passes } else { Schedule::Samples };
        let base = minisom_map(rows, cols, dim, schedule, 0.0);
        let inputs = data(seed, m, dim);
        let ((a, ra), (b, rb)) = both(&base, &inputs, threads, None);
        prop_assert!(bits(&a) == bits(&b));
        prop_assert_eq!(ra, rb);
    }
}
