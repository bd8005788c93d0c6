//! Prioritized replay at capacity 10^6 (DESIGN.md section 7: to be compared
//! with cpprb's PrioritizedReplayBuffer on this machine).
//!
//! - `per_1e6/sample_update_32`: one stratified batch of 32 (with
//!   importance weights) plus the priority update of those 32 slots, per
//!   iteration; the buffer is full (10^6 transitions, alpha 1, beta 0.4).
//! - `per_1e6/sample_32` and `per_1e6/update_32`: the two halves.
//! - `per_1e6/replay_32`: `Replay::replay` with a budget of 32: sample,
//!   32 weighted Q-learning updates on a 10^4-feature tabular model,
//!   priority update.
//! - `uniform_1e6/replay_32`: the same budget through uniform replay.

use criterion::{Criterion, criterion_group, criterion_main};
use rand::RngExt;
use replay::{
    PrioritizedParams, PrioritizedReplay, Replay, ReplayBudget, SampledBatch, StoredTransition,
    UniformReplay,
};
use rl_core::prelude::*;
use std::hint::black_box;

const CAPACITY: usize = 1_000_000;
const BATCH: usize = 32;
const DIM: usize = 10_000;

fn transition(k: usize) -> StoredTransition<()> {
    let x = ActiveFeatures::from_indices(DIM, [k % DIM]).unwrap();
    let x2 = ActiveFeatures::from_indices(DIM, [(k + 1) % DIM]).unwrap();
    StoredTransition::new(
        (),
        x,
        k % 4,
        if k % 97 == 0 { 100.0 } else { -1.0 },
        (),
        x2,
        EpisodeStatus::Running,
    )
    .unwrap()
}

fn bench(c: &mut Criterion) {
    let mut rng = Seed::root(1).child("bench-per").rng();
    let mut per = PrioritizedReplay::new(PrioritizedParams::new(CAPACITY).unwrap()).unwrap();
    let mut uni = UniformReplay::new(CAPACITY, BATCH).unwrap();
    for k in 0..CAPACITY {
        let t = transition(k);
        uni.push(t.clone()).unwrap();
        per.push(t).unwrap();
    }
    // Spread the priorities so the tree is not degenerate.
    let mut batch = SampledBatch {
        slots: (0..CAPACITY).collect(),
        generations: (0..CAPACITY).map(|i| per.generation(i).unwrap()).collect(),
        weights: vec![1.0; CAPACITY],
    };
    let tds: Vec<f64> = (0..CAPACITY).map(|_| rng.random::<f64>() * 10.0).collect();
    per.update_priorities(&batch, &tds).unwrap();

    let mut g = c.benchmark_group("per_1e6");
    let mut td = [0.0f64; BATCH];
    g.bench_function("sample_update_32", |b| {
        b.iter(|| {
            per.sample_into(BATCH, &mut rng, &mut batch).unwrap();
            for t in td.iter_mut() {
                *t = rng.random::<f64>() * 10.0;
            }
            black_box(per.update_priorities(&batch, &td).unwrap())
        })
    });
    g.bench_function("sample_32", |b| {
        b.iter(|| {
            per.sample_into(BATCH, &mut rng, &mut batch).unwrap();
            black_box(batch.weights[0])
        })
    });
    per.sample_into(BATCH, &mut rng, &mut batch).unwrap();
    g.bench_function("update_32", |b| {
        b.iter(|| {
            for t in td.iter_mut() {
                *t = rng.random::<f64>() * 10.0;
            }
            black_box(per.update_priorities(&batch, &td).unwrap())
        })
    });
    let mut q = LinearQ::zeros(4, DIM).unwrap();
    let learner = QLearning::new(0.3, 0.9).unwrap();
    g.bench_function("replay_32", |b| {
        b.iter(|| {
            black_box(
                per.replay(&mut q, &learner, ReplayBudget::Updates(BATCH), &mut rng)
                    .unwrap(),
            )
        })
    });
    g.finish();
    let mut g = c.benchmark_group("uniform_1e6");
    g.bench_function("replay_32", |b| {
        b.iter(|| {
            black_box(
                uni.replay(&mut q, &learner, ReplayBudget::Updates(BATCH), &mut rng)
                    .unwrap(),
            )
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
