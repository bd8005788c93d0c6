//! Training speed beside MiniSom (`benches/minisom_peer.py` runs the same
//! maps, data sizes, distances and iteration counts in MiniSom).
//!
//! - `kb_8x8_cosine/train_1000`: an 8 x 8 map over 1836-dimensional weight
//!   vectors (204 features x 9 actions), cosine distance, Gaussian
//!   neighbourhood, MiniSom's decay, 1000 single-sample iterations over 65
//!   inputs (a knowledge-base update: 64 nodes plus a new task), with the
//!   square growth rule checked after every iteration (capped at 64 nodes,
//!   so both sides train the same map). `train_1000` uses
//!   `Algorithm::Auto` (here the input-span form: 65 inputs span the
//!   nodes' moves), `train_1000_direct` forces the per-step weight update.
//! - `epoch_25x15_euclidean/one_epoch`: one epoch (16,000 draws) of the
//!   public SOM benchmark job, 16,000 samples x 300 features, a 25 x 15
//!   map, Euclidean distance, sigma and learning rate constant within the
//!   epoch (as MiniSom's `use_epochs=True`).
//! - `epoch_25x15_euclidean/one_epoch_2_threads`: the same epoch with the
//!   nodes split between two threads (`Som::train_threads`: the same
//!   weights bit for bit).
//! - `epoch_25x15_euclidean/one_epoch_cutoff_1e-12`: the same with nodes
//!   whose neighbourhood value is below 1e-12 skipped (a speed option;
//!   MiniSom has none).
//! - `lookup_8x8_cosine`: the node look-up of SOM-advised exploration
//!   (Algorithm 7: the node most similar to the target's current weights,
//!   eq. 5.1) on an 8 x 8 knowledge base of 1836-dimensional nodes:
//!   `most_similar_node` (one dot product per node with the cached norms)
//!   beside the naive scan of rl-core's cosine per node (`naive_scan`,
//!   what `most_similar_node` did before); the peer times MiniSom's
//!   `winner(x)` with cosine activation on the same map shape.
//! - `f5_9_addition/nodes_N`: one knowledge-base addition as F5.9's
//!   author reading runs it (`SomParams::author()` with 300 passes, square
//!   growth with G_T 0.3 capped at the map's size): a map of N random
//!   576-dimensional nodes (64 features x 9 actions) plus one task, 300
//!   passes of N + 1 steps. N = 9 and 16 are the sizes F5.9's maps reach;
//!   64 shows how the input-span step grows with N. No peer (MiniSom has
//!   no knowledge base); compared against older builds of this crate.

use criterion::{Criterion, criterion_group, criterion_main};
use rand::RngExt;
use rl_core::seed::Seed;
use som_transfer::{
    Algorithm, Decay, Distance, GrowthKind, KnowledgeBase, Schedule, SmallMap, Som, SomParams,
};
use std::hint::black_box;
use std::time::Duration;

fn kb(c: &mut Criterion) {
    let mut rng = Seed::root(7).child("kb").rng();
    let dim = 204 * 9;
    let inputs: Vec<Vec<f64>> = (0..65)
        .map(|_| (0..dim).map(|_| rng.random_range(-1.0..1.0)).collect())
        .collect();
    let w0: Vec<f64> = (0..64 * dim).map(|_| rng.random::<f64>()).collect();
    let mut p = SomParams::minisom(1.0, 0.5, 1000).unwrap();
    p.distance = Distance::Cosine;
    p.growth = GrowthKind::author_square();
    p.max_nodes = 64;
    let mut g = c.benchmark_group("kb_8x8_cosine");
    g.sample_size(20).measurement_time(Duration::from_secs(8));
    for (name, algorithm) in [
        ("train_1000", Algorithm::Auto),
        ("train_1000_direct", Algorithm::Direct),
    ] {
        let mut q = p;
        q.algorithm = algorithm;
        let base = Som::from_weights(8, 8, dim, w0.clone(), q).unwrap();
        g.bench_function(name, |b| {
            b.iter_batched(
                || (base.clone(), Seed::root(1).rng()),
                |(mut som, mut rng)| {
                    som.train(black_box(&inputs), &mut rng).unwrap();
                    som
                },
                criterion::BatchSize::LargeInput,
            )
        });
    }
    g.finish();
}

fn epoch(c: &mut Criterion) {
    let mut rng = Seed::root(7).child("epoch").rng();
    let data: Vec<Vec<f64>> = (0..16_000)
        .map(|_| (0..300).map(|_| rng.random::<f64>()).collect())
        .collect();
    let w0: Vec<f64> = (0..25 * 15 * 300).map(|_| rng.random::<f64>()).collect();
    let mut p = SomParams::minisom(1.0, 0.5, 1).unwrap();
    p.schedule = Schedule::Passes;
    p.sigma_decay = Decay::Constant;
    p.kappa_decay = Decay::Constant;
    let base = Som::from_weights(25, 15, 300, w0, p).unwrap();
    let mut g = c.benchmark_group("epoch_25x15_euclidean");
    g.sample_size(10).measurement_time(Duration::from_secs(10));
    for (name, cutoff, threads) in [
        ("one_epoch", 0.0, 1),
        ("one_epoch_2_threads", 0.0, 2),
        ("one_epoch_cutoff_1e-12", 1e-12, 1),
    ] {
        let mut som0 = base.clone();
        let mut q = p;
        q.cutoff = cutoff;
        som0.set_params(q).unwrap();
        g.bench_function(name, |b| {
            b.iter_batched(
                || (som0.clone(), Seed::root(2).rng()),
                |(mut som, mut rng)| {
                    if threads == 1 {
                        som.train(black_box(&data), &mut rng).unwrap();
                    } else {
                        som.train_threads(black_box(&data), threads, &mut rng)
                            .unwrap();
                    }
                    som
                },
                criterion::BatchSize::LargeInput,
            )
        });
    }
    g.finish();
}

fn lookup(c: &mut Criterion) {
    let mut rng = Seed::root(7).child("lookup").rng();
    let dim = 204 * 9;
    let kb = KnowledgeBase::new(dim, 8, SomParams::author(), SmallMap::Keep, &mut rng).unwrap();
    let target: Vec<f64> = (0..dim).map(|_| rng.random_range(-1.0..1.0)).collect();
    let mut g = c.benchmark_group("lookup_8x8_cosine");
    g.bench_function("most_similar_node", |b| {
        b.iter(|| kb.most_similar_node(black_box(&target)).unwrap())
    });
    g.bench_function("naive_scan", |b| {
        b.iter(|| {
            let som = kb.som();
            let x = black_box(&target);
            (0..som.len())
                .map(|i| (i, som.similarity(i, x).unwrap()))
                .fold(
                    (0, f64::NEG_INFINITY),
                    |b, (i, s)| if s > b.1 { (i, s) } else { b },
                )
        })
    });
    g.finish();
}

fn f5_9_addition(c: &mut Criterion) {
    let dim = 64 * 9;
    let mut g = c.benchmark_group("f5_9_addition");
    g.sample_size(10).measurement_time(Duration::from_secs(6));
    for side in [3usize, 4, 8] {
        let n = side * side;
        let mut rng = Seed::root(11).child("f5_9").rng();
        let task: Vec<f64> = (0..dim).map(|_| rng.random_range(-1.0..1.0)).collect();
        let w0: Vec<f64> = (0..n * dim).map(|_| rng.random_range(-1.0..1.0)).collect();
        let mut p = SomParams::author();
        p.iterations = 300;
        p.max_nodes = n;
        let mut kb = KnowledgeBase::new(dim, 2, p, SmallMap::Reinitialise, &mut rng).unwrap();
        // One addition first, so the map's nodes are among the inputs of
        // the next (`tasks_added > 0`); then the map of N nodes.
        p.max_nodes = 4;
        kb.som_mut().set_params(p).unwrap();
        kb.add_task(&task, &mut rng).unwrap();
        p.max_nodes = n;
        *kb.som_mut() = Som::from_weights(side, side, dim, w0, p).unwrap();
        g.bench_function(format!("nodes_{n}"), |b| {
            b.iter_batched(
                || (kb.clone(), Seed::root(1).rng()),
                |(mut kb, mut rng)| {
                    kb.add_task(black_box(&task), &mut rng).unwrap();
                    kb
                },
                criterion::BatchSize::LargeInput,
            )
        });
    }
    g.finish();
}

criterion_group!(benches, kb, epoch, lookup, f5_9_addition);
criterion_main!(benches);
