//! One behaviour step of a Horde of K Q(lambda) tasks (issue 2's benchmark).
//!
//! The setting is ch. 3's: 204 binary features (100 x-bins, 100 y-bins and 4
//! environment features), 4 of them active per state, 9 actions, alpha 0.3,
//! gamma 0.9, lambda 0.9. The behaviour stream is a recorded random walk on
//! the 100 x 100 grid, so consecutive states share features as real
//! trajectories do (which is what bounds the sparse traces).
//!
//! The peer, run side by side: the same Q(lambda) with *dense* traces (a
//! full-length trace vector decayed and applied every step), the way a
//! straightforward implementation of eq. 2.7-2.8 does it. Both compute the
//! same numbers; the ratio is what docs/performance.md records.
//!
//! `batch_horde` is `rl_core::batch_horde::BatchHorde` on the same stream
//! with the same parameters: one shared trace list and task-interleaved
//! weights, bit-identical to the `Horde` (`sparse_traces`) results.

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use rand::RngExt;
use rl_core::prelude::*;
use std::hint::black_box;

const DIM: usize = 204;
const ACTIONS: usize = 9;
const STREAM: usize = 4096;

#[derive(Clone)]
struct Cell(usize);

impl Task<usize> for Cell {
    fn reward(&self, t: &Transition<'_, usize>) -> f64 {
        GoalRewards::NAVIGATION.score(*t.next_state == self.0, t.events)
    }
    fn is_goal(&self, s: &usize) -> bool {
        *s == self.0
    }
}

/// (state, features, action) along a random walk, with 4 active features:
/// x bin, y bin, and two of the four environment features.
fn stream() -> Vec<(usize, ActiveFeatures, usize)> {
    let mut rng = Seed::root(2019).child("bench-stream").rng();
    let (mut x, mut y) = (50i64, 50i64);
    (0..=STREAM)
        .map(|_| {
            let a = rng.random_range(0..ACTIONS);
            let (dx, dy) = [
                (-1, -1),
                (-1, 0),
                (-1, 1),
                (0, -1),
                (0, 0),
                (0, 1),
                (1, -1),
                (1, 0),
                (1, 1),
            ][a];
            x = (x + dx).clamp(0, 99);
            y = (y + dy).clamp(0, 99);
            let env = 200 + ((x / 25) as usize % 4);
            let env2 = 200 + ((y / 25 + 2) as usize % 4);
            let mut idx = vec![x as usize, 100 + y as usize, env];
            if env2 != env {
                idx.push(env2);
            } else {
                idx.push(200 + (env - 200 + 1) % 4);
            }
            let state = (x * 100 + y) as usize;
            (state, ActiveFeatures::from_indices(DIM, idx).unwrap(), a)
        })
        .collect()
}

fn params() -> QLambdaParams {
    // alpha / k keeps the 4-feature updates stable (see StepScaling); the
    // work per step is the same either way.
    QLambdaParams::new(0.3, 0.9, 0.9)
        .unwrap()
        .step_scaling(StepScaling::ByActiveCount)
}

/// The peer: Q(lambda) with a dense trace vector, same update order.
struct DenseQLambda {
    w: Vec<f64>,
    e: Vec<f64>,
}

impl DenseQLambda {
    fn q(&self, x: &ActiveFeatures, a: usize) -> f64 {
        x.indices()
            .iter()
            .map(|&i| self.w[i as usize * ACTIONS + a])
            .sum()
    }

    fn update(
        &mut self,
        x: &ActiveFeatures,
        a: usize,
        r: f64,
        x2: &ActiveFeatures,
        terminal: bool,
    ) -> f64 {
        let mut delta = r - self.q(x, a);
        for &i in x.indices() {
            self.e[i as usize * ACTIONS + a] = 1.0;
        }
        if !terminal {
            delta += 0.9
                * (0..ACTIONS)
                    .map(|b| self.q(x2, b))
                    .fold(f64::NEG_INFINITY, f64::max);
        }
        let step = 0.3 / x.len() as f64 * delta;
        for (w, e) in self.w.iter_mut().zip(&self.e) {
            *w += step * e;
        }
        if terminal {
            self.e.fill(0.0);
        } else {
            self.e.iter_mut().for_each(|e| *e *= 0.81);
        }
        delta
    }
}

fn bench(c: &mut Criterion) {
    let stream = stream();
    let mut group = c.benchmark_group("horde_step");
    for k in [1usize, 10, 100, 1000] {
        group.throughput(Throughput::Elements(k as u64));
        let mut horde = Horde::new(ACTIONS, DIM).unwrap();
        for t in 0..k {
            horde.add(Cell((t * 7919) % 10_000), params()).unwrap();
        }
        let mut t = 0;
        group.bench_with_input(BenchmarkId::new("sparse_traces", k), &k, |b, _| {
            b.iter(|| {
                let (s, x, a) = &stream[t % STREAM];
                let (s2, x2, _) = &stream[t % STREAM + 1];
                horde
                    .observe(&BehaviourStep {
                        state: s,
                        x,
                        action: *a,
                        next_state: s2,
                        x_next: x2,
                        events: Events::NONE,
                        status: EpisodeStatus::Running,
                    })
                    .unwrap();
                t += 1;
            })
        });
        {
            // The batched Horde: one shared trace list, task-interleaved
            // weights; bit-identical results.
            let mut batch = BatchHorde::new(ACTIONS, DIM, params()).unwrap();
            for t in 0..k {
                batch.add(Cell((t * 7919) % 10_000)).unwrap();
            }
            let mut t = 0;
            group.bench_with_input(BenchmarkId::new("batch_horde", k), &k, |b, _| {
                b.iter(|| {
                    let (s, x, a) = &stream[t % STREAM];
                    let (s2, x2, _) = &stream[t % STREAM + 1];
                    batch
                        .observe(&BehaviourStep {
                            state: s,
                            x,
                            action: *a,
                            next_state: s2,
                            x_next: x2,
                            events: Events::NONE,
                            status: EpisodeStatus::Running,
                        })
                        .unwrap();
                    t += 1;
                })
            });
        }
        #[cfg(feature = "rayon")]
        {
            let mut horde = horde.clone();
            let mut t = 0;
            group.bench_with_input(BenchmarkId::new("sparse_traces_parallel", k), &k, |b, _| {
                b.iter(|| {
                    let (s, x, a) = &stream[t % STREAM];
                    let (s2, x2, _) = &stream[t % STREAM + 1];
                    horde
                        .observe_parallel(&BehaviourStep {
                            state: s,
                            x,
                            action: *a,
                            next_state: s2,
                            x_next: x2,
                            events: Events::NONE,
                            status: EpisodeStatus::Running,
                        })
                        .unwrap();
                    t += 1;
                })
            });
        }
        if k == 100 {
            // The same at a coarser trace cut-off (entries live 22 steps
            // instead of 44), to show how the cost follows the trace length.
            let coarse = params().trace_threshold(1e-2).unwrap();
            let mut horde = Horde::new(ACTIONS, DIM).unwrap();
            for t in 0..k {
                horde.add(Cell((t * 7919) % 10_000), coarse).unwrap();
            }
            let mut t = 0;
            group.bench_with_input(
                BenchmarkId::new("sparse_traces_cutoff_1e-2", k),
                &k,
                |b, _| {
                    b.iter(|| {
                        let (s, x, a) = &stream[t % STREAM];
                        let (s2, x2, _) = &stream[t % STREAM + 1];
                        horde
                            .observe(&BehaviourStep {
                                state: s,
                                x,
                                action: *a,
                                next_state: s2,
                                x_next: x2,
                                events: Events::NONE,
                                status: EpisodeStatus::Running,
                            })
                            .unwrap();
                        t += 1;
                    })
                },
            );
        }
        if k == 100 {
            // With Watkins's cut every task clears its traces on its own
            // non-greedy actions: per-task traces get short, while the
            // shared list needs a per-entry mask. Both, side by side.
            let watkins = params().watkins(true);
            let mut horde = Horde::new(ACTIONS, DIM).unwrap();
            let mut batch = BatchHorde::new(ACTIONS, DIM, watkins).unwrap();
            for t in 0..k {
                horde.add(Cell((t * 7919) % 10_000), watkins).unwrap();
                batch.add(Cell((t * 7919) % 10_000)).unwrap();
            }
            let mut t = 0;
            group.bench_with_input(BenchmarkId::new("sparse_traces_watkins", k), &k, |b, _| {
                b.iter(|| {
                    let (s, x, a) = &stream[t % STREAM];
                    let (s2, x2, _) = &stream[t % STREAM + 1];
                    horde
                        .observe(&BehaviourStep {
                            state: s,
                            x,
                            action: *a,
                            next_state: s2,
                            x_next: x2,
                            events: Events::NONE,
                            status: EpisodeStatus::Running,
                        })
                        .unwrap();
                    t += 1;
                })
            });
            let mut t = 0;
            group.bench_with_input(BenchmarkId::new("batch_horde_watkins", k), &k, |b, _| {
                b.iter(|| {
                    let (s, x, a) = &stream[t % STREAM];
                    let (s2, x2, _) = &stream[t % STREAM + 1];
                    batch
                        .observe(&BehaviourStep {
                            state: s,
                            x,
                            action: *a,
                            next_state: s2,
                            x_next: x2,
                            events: Events::NONE,
                            status: EpisodeStatus::Running,
                        })
                        .unwrap();
                    t += 1;
                })
            });
        }
        if k <= 100 {
            let tasks: Vec<Cell> = (0..k).map(|t| Cell((t * 7919) % 10_000)).collect();
            let mut dense: Vec<DenseQLambda> = (0..k)
                .map(|_| DenseQLambda {
                    w: vec![0.0; ACTIONS * DIM],
                    e: vec![0.0; ACTIONS * DIM],
                })
                .collect();
            let mut t = 0;
            group.bench_with_input(BenchmarkId::new("dense_traces_peer", k), &k, |b, _| {
                b.iter(|| {
                    let (s, x, a) = &stream[t % STREAM];
                    let (s2, x2, _) = &stream[t % STREAM + 1];
                    let tr = Transition {
                        state: s,
                        action: *a,
                        next_state: s2,
                        events: Events::NONE,
                    };
                    for (task, d) in tasks.iter().zip(dense.iter_mut()) {
                        black_box(d.update(x, *a, task.reward(&tr), x2, task.is_goal(s2)));
                    }
                    t += 1;
                })
            });
        }
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
