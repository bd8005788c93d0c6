//! Parity with MiniSom (fixture written by `fixtures/minisom_parity.py`
//! with MiniSom itself): growth off, Euclidean distance, Gaussian
//! neighbourhood, MiniSom's asymptotic decay, fixed initial weights and a
//! fixed input order. After 1000 steps our weights equal MiniSom's to 1e-9.

use rl_core::seed::Seed;
use serde::Deserialize;
use som_transfer::{Som, SomParams, UScaling};

#[derive(Deserialize)]
struct Fixture {
    minisom_version: String,
    rows: usize,
    cols: usize,
    dim: usize,
    sigma: f64,
    learning_rate: f64,
    iterations: usize,
    data: Vec<Vec<f64>>,
    initial_weights: Vec<f64>,
    final_weights: Vec<f64>,
    quantization_error: f64,
    topographic_error: f64,
    distance_map_sum: Vec<f64>,
    distance_map_mean: Vec<f64>,
}

fn fixture() -> Fixture {
    let text = include_str!("../fixtures/minisom_parity.json");
    serde_json::from_str(text).expect("fixture parses")
}

fn trained(f: &Fixture) -> Som {
    let params = SomParams::minisom(f.sigma, f.learning_rate, f.iterations).unwrap();
    let mut som = Som::from_weights(f.rows, f.cols, f.dim, f.initial_weights.clone(), params)
        .expect("valid map");
    let order: Vec<usize> = (0..f.iterations).map(|t| t % f.data.len()).collect();
    let mut rng = Seed::root(0).rng();
    let report = som.train_in_order(&f.data, &order, &mut rng).unwrap();
    assert_eq!(report.steps, 1000);
    assert_eq!(report.growth_events, 0);
    som
}

#[test]
fn weights_equal_minisom_after_1000_steps() {
    let f = fixture();
    assert!(!f.minisom_version.is_empty());
    let som = trained(&f);
    assert_eq!(som.weights().len(), f.final_weights.len());
    let worst = som
        .weights()
        .iter()
        .zip(&f.final_weights)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    eprintln!("max |ours - MiniSom| = {worst:e}");
    assert!(worst < 1e-9, "max |ours - MiniSom| = {worst:e}");
    // Training moved the weights far from where they started, so the
    // comparison is not vacuous.
    let moved = som
        .weights()
        .iter()
        .zip(&f.initial_weights)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(moved > 0.1, "moved {moved}");
}

#[test]
fn analysis_equals_minisom() {
    let f = fixture();
    let som = trained(&f);
    let qe = som.quantization_error(&f.data).unwrap();
    assert!(
        (qe - f.quantization_error).abs() < 1e-9,
        "{qe} vs {}",
        f.quantization_error
    );
    let te = som.topographic_error(&f.data).unwrap();
    assert!(
        (te - f.topographic_error).abs() < 1e-12,
        "{te} vs {}",
        f.topographic_error
    );
    for (scaling, expected) in [
        (UScaling::Sum, &f.distance_map_sum),
        (UScaling::Mean, &f.distance_map_mean),
    ] {
        let u = som.u_matrix(scaling);
        for (a, b) in u.iter().zip(expected) {
            assert!((a - b).abs() < 1e-9, "{scaling:?}: {a} vs {b}");
        }
    }
}

#[test]
fn a_wrong_neighbourhood_breaks_parity() {
    // The check is sharp: the thesis's exp(-d / 2 sigma^2) instead of
    // MiniSom's exp(-d^2 / 2 sigma^2) lands far outside 1e-9.
    let f = fixture();
    let mut params = SomParams::minisom(f.sigma, f.learning_rate, f.iterations).unwrap();
    params.neighbourhood = som_transfer::Neighbourhood::GaussianLinear;
    let mut som =
        Som::from_weights(f.rows, f.cols, f.dim, f.initial_weights.clone(), params).unwrap();
    let order: Vec<usize> = (0..f.iterations).map(|t| t % f.data.len()).collect();
    som.train_in_order(&f.data, &order, &mut Seed::root(0).rng())
        .unwrap();
    let worst = som
        .weights()
        .iter()
        .zip(&f.final_weights)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(worst > 1e-3, "{worst}");
}
