//! Benchmarks of ch. 3 (issue 4):
//!
//! - `alg2_step/K`: one behaviour step of the whole Algorithm 2 loop
//!   (cluster the new observation, move the winner's goal, update the
//!   primary and every auxiliary task by Q(lambda)) with K = 7, 100 and 748
//!   auxiliary tasks. To have that many clusters the environment feature
//!   vector is widened to 64 binary features (the thesis saw 748 clusters
//!   with 60 extra features) drawn from K distinct patterns; the localisation
//!   part is ch. 3's 200 one-hot bins along a recorded random walk.
//!   Side by side, `horde_only/K`: the same Horde updates without the
//!   clustering, so the ratio is the cost of Algorithm 1 inside Algorithm 2.
//! - `cluster_observe/k`: one observation of Algorithm 1 against k existing
//!   clusters of 4 and of 64 features.

use cluster::adaptive::{AdaptiveClustering, ClusterParams};
use cluster::discovery::{AuxiliaryTaskDiscovery, DiscoveryParams, GoalRule, Sensed, SensedStep};
use cluster::pattern::{FeaturePattern, Want};
use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use rand::RngExt;
use rl_core::prelude::*;
use std::hint::black_box;

const FE: usize = 64;
const DIM: usize = 200 + FE;
const STREAM: usize = 4096;

/// `count` distinct binary patterns of `len` features (pattern i has the
/// bits of i + 1, so all are distinct and none is all zeros).
fn patterns(count: usize, len: usize) -> Vec<Vec<f64>> {
    (0..count)
        .map(|i| {
            (0..len)
                .map(|b| {
                    f64::from(((i + 1) >> (b % 16)) as u8 & 1)
                        * f64::from(u8::from(b < 16 || b % 7 == i % 7))
                })
                .collect()
        })
        .collect::<Vec<_>>()
}

struct Stream {
    fe: Vec<Vec<f64>>,
    x: Vec<ActiveFeatures>,
    a: Vec<usize>,
}

fn stream(k: usize) -> Stream {
    let pats = patterns(k, FE);
    let mut rng = Seed::root(3).child("cluster-bench").rng();
    let (mut px, mut py) = (50i64, 50i64);
    let mut s = Stream {
        fe: Vec::new(),
        x: Vec::new(),
        a: Vec::new(),
    };
    for _ in 0..=STREAM {
        let a = rng.random_range(0..9);
        px = (px + [-1, 0, 1][a % 3]).clamp(0, 99);
        py = (py + [-1, 0, 1][a / 3]).clamp(0, 99);
        let fe = pats[rng.random_range(0..k)].clone();
        let mut idx = vec![px as usize, 100 + py as usize];
        idx.extend(
            fe.iter()
                .enumerate()
                .filter(|(_, v)| **v >= 0.5)
                .map(|(j, _)| 200 + j),
        );
        s.x.push(ActiveFeatures::from_indices(DIM, idx).unwrap());
        s.fe.push(fe);
        s.a.push(a);
    }
    s
}

fn params() -> DiscoveryParams {
    DiscoveryParams {
        clustering: ClusterParams::new(1.0, 0.1).unwrap(),
        learning: QLambdaParams::new(0.3, 0.9, 0.9)
            .unwrap()
            .watkins(true)
            .step_scaling(StepScaling::ByActiveCount),
        rewards: GoalRewards::NAVIGATION,
        goal_rule: GoalRule::RoundedCentroid,
        max_auxiliary: None,
    }
}

fn alg2(c: &mut Criterion) {
    let mut group = c.benchmark_group("alg2_step");
    for k in [7usize, 100, 748] {
        let s = stream(k);
        // A primary goal no pattern matches, so no episode ends.
        let mut psi = vec![Want::DontCare; FE];
        psi[FE - 1] = Want::On;
        psi[FE - 2] = Want::On;
        psi[FE - 3] = Want::Off;
        psi[0] = Want::Off;
        psi[1] = Want::On;
        let psi = FeaturePattern::new(psi);
        let mut agent = AuxiliaryTaskDiscovery::new(psi, 9, DIM, params(), &s.fe[0]).unwrap();
        let mut sensed = agent.start_episode(&s.fe[0]).unwrap();
        // Warm up: show every pattern once, so each has its cluster and task.
        for (p, fe) in patterns(k, FE).iter().enumerate() {
            let i = p % STREAM;
            sensed = agent
                .observe(&SensedStep {
                    state: &sensed,
                    x: &s.x[i],
                    action: s.a[i],
                    next_fe: fe,
                    x_next: &s.x[i + 1],
                    events: Events::NONE,
                    status: EpisodeStatus::Running,
                })
                .unwrap()
                .next;
        }
        let mut t = 0;
        assert_eq!(
            agent.clustering().len(),
            k,
            "warm-up did not find every pattern"
        );
        let mut horde = agent.horde().clone();
        group.throughput(Throughput::Elements(1));
        group.bench_with_input(BenchmarkId::new("discovery", k), &k, |b, _| {
            b.iter(|| {
                let i = t % STREAM;
                sensed = agent
                    .observe(&SensedStep {
                        state: &sensed,
                        x: &s.x[i],
                        action: s.a[i],
                        next_fe: &s.fe[i + 1],
                        x_next: &s.x[i + 1],
                        events: Events::NONE,
                        status: EpisodeStatus::Running,
                    })
                    .unwrap()
                    .next;
                t += 1;
            })
        });
        let states: Vec<Sensed> =
            s.fe.iter()
                .map(|fe| Sensed {
                    fe: fe.clone(),
                    cluster: 0,
                })
                .collect();
        let mut u = 0;
        group.bench_with_input(BenchmarkId::new("horde_only", k), &k, |b, _| {
            b.iter(|| {
                let i = u % STREAM;
                horde
                    .observe(&BehaviourStep {
                        state: &states[i],
                        x: &s.x[i],
                        action: s.a[i],
                        next_state: &states[i + 1],
                        x_next: &s.x[i + 1],
                        events: Events::NONE,
                        status: EpisodeStatus::Running,
                    })
                    .unwrap();
                u += 1;
            })
        });
    }
    group.finish();
}

fn clustering(c: &mut Criterion) {
    let mut group = c.benchmark_group("cluster_observe");
    // Four binary features allow at most 15 non-zero patterns.
    for (len, ks) in [
        (4usize, &[1usize, 5, 15][..]),
        (64, &[1, 10, 100, 1000][..]),
    ] {
        for &count in ks {
            let pats = patterns(count, len);
            let mut alg =
                AdaptiveClustering::new(len, ClusterParams::new(1.0, 0.1).unwrap()).unwrap();
            for _ in 0..50 {
                for p in &pats {
                    alg.observe(p).unwrap();
                }
            }
            let clusters = alg.len();
            let mut i = 0;
            group.throughput(Throughput::Elements(1));
            group.bench_with_input(
                BenchmarkId::new(format!("features={len}"), clusters),
                &clusters,
                |b, _| {
                    b.iter(|| {
                        black_box(alg.observe(&pats[i % pats.len()]).unwrap());
                        i += 1;
                    })
                },
            );
        }
    }
    group.finish();
}

criterion_group!(benches, alg2, clustering);
criterion_main!(benches);
