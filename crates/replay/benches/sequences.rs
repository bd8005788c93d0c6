//! Transition-sequence replay cost per episode against sequence length
//! (thesis Fig. 4.8: linear in the length, up to ~750 s per episode at
//! length 2000 on an i7 2.7 GHz).
//!
//! Setting: a 100 x 100 tabular grid (10^4 states, 4 actions), a library L
//! already holding `l = 50` random-walk sequences of length `m` and L_v
//! holding `n_v = 50` virtual sequences, `m_b = m_t = m`. One episode is a
//! random walk of `m` transitions ending in a high reward. Per length:
//!
//! - `ts_bookkeeping_hashed/m` ([`ExactState`], hash map) and
//!   `ts_bookkeeping_dense/m` ([`TabularState`], dense index): track the episode (`observe` x m, including the
//!   Theta_t snapshot and Alg. 3 on the high reward) and build the virtual
//!   sequences (`end_episode`, Alg. 4 against all 50 library sequences);
//! - `ts_episode/m` (dense): the same plus Alg. 5, replaying all of L_v and L once
//!   (about 100 m to 150 m Q-learning updates), i.e. everything the thesis's
//!   figure times except the environment and the online update.

use criterion::{BatchSize, BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use rand::RngExt;
use replay::{
    ExactState, Intersect, Replay, ReplayBudget, StoredTransition, TabularState,
    TransitionSequenceParams, TransitionSequenceReplay,
};
use rl_core::prelude::*;
use std::hint::black_box;

const SIDE: usize = 100;
const N: usize = SIDE * SIDE;

fn walk<R: rand::Rng>(rng: &mut R, len: usize, f: &Tabular) -> Vec<StoredTransition<usize>> {
    let mut s = rng.random_range(0..N);
    (0..len)
        .map(|k| {
            let a = rng.random_range(0..4usize);
            let (x, y) = (s / SIDE, s % SIDE);
            let (x2, y2) = match a {
                0 => (x.saturating_sub(1), y),
                1 => ((x + 1).min(SIDE - 1), y),
                2 => (x, y.saturating_sub(1)),
                _ => (x, (y + 1).min(SIDE - 1)),
            };
            let s2 = x2 * SIDE + y2;
            let r = if k + 1 == len { 100.0 } else { -1.0 };
            let t = StoredTransition::new(
                s,
                f.features(&s).unwrap(),
                a,
                r,
                s2,
                f.features(&s2).unwrap(),
                EpisodeStatus::Running,
            )
            .unwrap();
            s = s2;
            t
        })
        .collect()
}

/// A strategy whose L holds 50 sequences and L_v 50 virtual sequences.
fn primed<M: Intersect<usize>>(
    m: usize,
    rng: &mut RlRng,
    f: &Tabular,
    matcher: M,
) -> TransitionSequenceReplay<usize, M> {
    let p = TransitionSequenceParams::new(m, m, 50).unwrap();
    let mut ts = TransitionSequenceReplay::new(p, matcher).unwrap();
    let mut td = 1.0;
    while ts.library().len() < 50 || ts.virtual_library().len() < 50 {
        for (k, t) in walk(rng, m, f).into_iter().enumerate() {
            // Increasing |delta| on the goal step, so Alg. 3 admits each.
            let d = if k + 1 == m { td } else { 0.5 };
            ts.observe(t, d).unwrap();
        }
        td += 1.0;
        ts.end_episode().unwrap();
    }
    ts
}

/// Sequence length, a primed strategy, and one episode's transitions.
type Setup<M> = (
    usize,
    TransitionSequenceReplay<usize, M>,
    Vec<StoredTransition<usize>>,
);

fn bookkeeping<M: Intersect<usize> + Clone>(c: &mut Criterion, name: &str, setups: &[Setup<M>]) {
    let mut group = c.benchmark_group(name);
    for (m, ts, episode) in setups {
        group.throughput(Throughput::Elements(*m as u64));
        group.bench_with_input(BenchmarkId::from_parameter(m), m, |b, _| {
            b.iter_batched(
                || (ts.clone(), episode.clone()),
                |(mut ts, episode)| {
                    for t in episode {
                        ts.observe(t, 1.0).unwrap();
                    }
                    ts.end_episode().unwrap();
                    black_box(ts.virtual_library().len());
                    // Returned, so the drop happens outside the timing.
                    ts
                },
                BatchSize::LargeInput,
            )
        });
    }
    group.finish();
}

fn bench(c: &mut Criterion) {
    let f = Tabular::new(N).unwrap();
    let learner = QLearning::new(0.3, 0.9).unwrap();
    let lengths = [10usize, 100, 500, 1000, 2000];
    let mut rng = Seed::root(48).child("bench-ts").rng();
    let exact: Vec<_> = lengths
        .iter()
        .map(|&m| {
            (
                m,
                primed(m, &mut rng, &f, ExactState),
                walk(&mut rng, m, &f),
            )
        })
        .collect();
    let dense_matcher = TabularState::new(N).unwrap();
    let mut rng = Seed::root(48).child("bench-ts").rng();
    let dense: Vec<_> = lengths
        .iter()
        .map(|&m| {
            (
                m,
                primed(m, &mut rng, &f, dense_matcher),
                walk(&mut rng, m, &f),
            )
        })
        .collect();
    bookkeeping(c, "ts_bookkeeping_hashed", &exact);
    bookkeeping(c, "ts_bookkeeping_dense", &dense);
    let mut group = c.benchmark_group("ts_episode");
    for (m, ts, episode) in &dense {
        group.throughput(Throughput::Elements(*m as u64));
        let mut q = LinearQ::zeros(4, N).unwrap();
        println!(
            "ts_episode/{m}: {} replay updates per episode",
            ts.exhaust_len()
        );
        group.bench_with_input(BenchmarkId::from_parameter(m), m, |b, _| {
            b.iter_batched(
                || (ts.clone(), episode.clone()),
                |(mut ts, episode)| {
                    for t in episode {
                        ts.observe(t, 1.0).unwrap();
                    }
                    ts.end_episode().unwrap();
                    let mut r = Seed::root(0).rng();
                    black_box(
                        ts.replay(&mut q, &learner, ReplayBudget::Exhaust, &mut r)
                            .unwrap()
                            .updates,
                    );
                    ts
                },
                BatchSize::LargeInput,
            )
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
