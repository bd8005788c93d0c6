//! Trains one epoch of a MiniSom-style Euclidean job (a fixed 25 x 15
//! map, Gaussian neighbourhood, constant sigma and learning rate within
//! the epoch, random input order) on one thread and split between two
//! (`Som::train_threads`), prints both wall times, and checks that the two
//! maps are the same bit for bit (weights and errors) and that the
//! generators end in the same state. Exits non-zero if a check fails.
//!
//! ```text
//! cargo run --release -p som-transfer --example epoch_threads -- [SAMPLES]
//! ```
//!
//! The default, 2000 samples of 300 features, runs in well under a second;
//! 16000 is the public benchmark job of docs/performance.md.

use rand::RngExt;
use rl_core::seed::Seed;
use som_transfer::{Decay, Schedule, Som, SomParams};
use std::process::ExitCode;
use std::time::Instant;

fn run() -> Result<(), Box<dyn std::error::Error>> {
    let samples: usize = match std::env::args().nth(1) {
        Some(a) => a.parse()?,
        None => 2000,
    };
    let (rows, cols, dim) = (25, 15, 300);
    let mut rng = Seed::root(7).child("epoch-example").rng();
    let data: Vec<Vec<f64>> = (0..samples)
        .map(|_| (0..dim).map(|_| rng.random::<f64>()).collect())
        .collect();
    let w0: Vec<f64> = (0..rows * cols * dim)
        .map(|_| rng.random::<f64>())
        .collect();
    let mut p = SomParams::minisom(1.0, 0.5, 1)?;
    p.schedule = Schedule::Passes;
    p.sigma_decay = Decay::Constant;
    p.kappa_decay = Decay::Constant;
    let base = Som::from_weights(rows, cols, dim, w0, p)?;

    let mut one = base.clone();
    let mut r1 = Seed::root(2).rng();
    let t = Instant::now();
    let report = one.train(&data, &mut r1)?;
    let serial = t.elapsed();

    let mut two = base;
    let mut r2 = Seed::root(2).rng();
    let t = Instant::now();
    two.train_threads(&data, 2, &mut r2)?;
    let split = t.elapsed();

    println!(
        "{samples} samples x {dim} features, {rows} x {cols} map: 1 thread {:.1} ms, 2 threads {:.1} ms \
         ({:.2}x); mean squared winner distance {:.4}",
        serial.as_secs_f64() * 1e3,
        split.as_secs_f64() * 1e3,
        serial.as_secs_f64() / split.as_secs_f64(),
        report.total_error / report.steps as f64,
    );
    let bits = |s: &Som| -> Vec<u64> {
        s.weights()
            .iter()
            .chain(s.errors())
            .map(|v| v.to_bits())
            .collect()
    };
    if bits(&one) != bits(&two) {
        return Err("the two-thread map differs from the one-thread map".into());
    }
    if r1.random::<u64>() != r2.random::<u64>() {
        return Err("the generators end in different states".into());
    }
    println!("the same map bit for bit, and the generators end in the same state");
    Ok(())
}

fn main() -> ExitCode {
    match run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("epoch_threads: {e}");
            ExitCode::FAILURE
        }
    }
}
