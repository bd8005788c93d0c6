//! Deterministic tests of Algorithms 1 and 2.

use cluster::adaptive::{AdaptiveClustering, ClusterParams};
use cluster::discovery::{AuxiliaryTaskDiscovery, DiscoveryParams, GoalRule, SensedStep};
use cluster::pattern::{FeaturePattern, Want};
use rand::RngExt;
use rand_distr_free::gaussian;
use rl_core::prelude::*;

/// A Box-Muller normal draw, so the test needs no extra dependency.
mod rand_distr_free {
    use rand::RngExt;
    pub fn gaussian<R: rand::Rng + ?Sized>(rng: &mut R) -> f64 {
        let u1: f64 = 1.0 - rng.random::<f64>();
        let u2: f64 = rng.random();
        (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
    }
}

#[test]
fn separates_k_well_separated_gaussian_blobs_for_tolerance_at_most_one() {
    // Four blobs 10 apart with standard deviation 0.05, seed variance 0.01.
    // With n <= 1 every blob is found and no cluster ever mixes two blobs.
    //
    // What does NOT hold, and this test records it: "exactly k clusters".
    // A Gaussian element lies outside one standard deviation with
    // probability 0.32, so with n <= 1 a continuous blob keeps seeding new
    // clusters (eq. 3.5's Chebyshev bound 1/n^2 >= 1 allows that). The
    // thesis's features are binary, where the count is exact (next test).
    let centres = [[0.0, 0.0], [10.0, 0.0], [0.0, 10.0], [10.0, 10.0]];
    for n in [0.5, 1.0] {
        let mut rng = Seed::root(7).rng();
        let mut c = AdaptiveClustering::new(2, ClusterParams::new(n, 0.01).unwrap()).unwrap();
        let mut blob_of_cluster: Vec<usize> = Vec::new();
        for _ in 0..4000 {
            let b = rng.random_range(0..4);
            let x = [
                centres[b][0] + 0.05 * gaussian(&mut rng),
                centres[b][1] + 0.05 * gaussian(&mut rng),
            ];
            let a = c.observe(&x).unwrap();
            if a.seeded {
                blob_of_cluster.push(b);
            }
            assert_eq!(blob_of_cluster[a.cluster], b, "a cluster mixed two blobs");
        }
        let mut found: Vec<usize> = blob_of_cluster.clone();
        found.sort();
        found.dedup();
        assert_eq!(found, vec![0, 1, 2, 3], "n = {n}");
        assert!(
            c.len() > 4,
            "n = {n}: expected fragmentation, got {} clusters",
            c.len()
        );
    }
}

#[test]
fn binary_patterns_become_one_cluster_each() {
    // Binary inputs, as in ch. 3: with n <= 1 every distinct pattern seen is
    // its own cluster once its members' variance has shrunk.
    let patterns = [
        [0.0, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
        [1.0, 0.0, 1.0],
    ];
    let mut rng = Seed::root(3).rng();
    let mut c = AdaptiveClustering::new(3, ClusterParams::new(1.0, 0.1).unwrap()).unwrap();
    for _ in 0..2000 {
        c.observe(&patterns[rng.random_range(0..4)]).unwrap();
    }
    assert_eq!(c.len(), 4);
}

fn params(cap: Option<usize>) -> DiscoveryParams {
    DiscoveryParams {
        clustering: ClusterParams::new(1.0, 0.1).unwrap(),
        learning: QLambdaParams::new(0.3, 0.9, 0.9).unwrap(),
        rewards: GoalRewards::NAVIGATION,
        goal_rule: GoalRule::RoundedCentroid,
        max_auxiliary: cap,
    }
}

/// A corridor whose cells carry binary environment features, one per kind
/// of place, so Algorithm 2 has something to discover.
fn fe_of(cell: usize) -> [f64; 3] {
    match cell {
        0 => [1.0, 0.0, 0.0],
        9 => [0.0, 0.0, 1.0],
        4 | 5 => [0.0, 1.0, 0.0],
        _ => [0.0, 0.0, 0.0],
    }
}

#[test]
fn discovered_tasks_are_learned_off_policy_from_the_primary_behaviour() {
    let features = Tabular::new(10).unwrap();
    let psi = FeaturePattern::new(vec![Want::DontCare, Want::DontCare, Want::On]); // cell 9
    let mut env = Corridor::new(10).unwrap();
    let mut rng = Seed::root(11).rng();
    let s0 = env.reset(&mut rng);
    let mut agent = AuxiliaryTaskDiscovery::new(psi, 2, 10, params(None), &fe_of(s0)).unwrap();
    let behaviour = EpsilonGreedy::new(0.3).unwrap();
    for _ in 0..300 {
        let mut s = loop {
            let s = env.reset(&mut rng);
            if s != 9 {
                break s;
            }
        };
        let mut sensed = agent.start_episode(&fe_of(s)).unwrap();
        for _ in 0..200 {
            let x = features.features(&s).unwrap();
            let a = behaviour
                .select(&agent.primary().q.q_values(&x).unwrap(), &mut rng)
                .unwrap();
            let step = env.step(a, &mut rng).unwrap();
            let x2 = features.features(&step.state).unwrap();
            let out = agent
                .observe(&SensedStep {
                    state: &sensed,
                    x: &x,
                    action: a,
                    next_fe: &fe_of(step.state),
                    x_next: &x2,
                    events: step.events,
                    status: step.status,
                })
                .unwrap();
            sensed = out.next;
            s = step.state;
            if out.primary_reached {
                break;
            }
        }
        agent.end_episode();
    }
    // Four kinds of place: plain, wall-end (cell 0), middle (4, 5), goal (9).
    assert_eq!(agent.clustering().len(), 4);
    assert_eq!(agent.horde().len(), 5);
    // The middle cluster's task learned to head for cells 4-5 from both sides.
    let middle = agent
        .clustering()
        .clusters()
        .iter()
        .position(|c| c.mean()[1] > 0.5)
        .unwrap();
    let q = agent.prior(middle).unwrap();
    let from_left = q.q_values(&features.features(&1).unwrap()).unwrap();
    let from_right = q.q_values(&features.features(&8).unwrap()).unwrap();
    assert!(
        from_left[Corridor::RIGHT] > from_left[Corridor::LEFT],
        "{from_left:?}"
    );
    assert!(
        from_right[Corridor::LEFT] > from_right[Corridor::RIGHT],
        "{from_right:?}"
    );
}

#[test]
fn the_cap_keeps_the_tasks_with_lowest_mean_td_error() {
    let features = Tabular::new(10).unwrap();
    let psi = FeaturePattern::new(vec![Want::DontCare, Want::DontCare, Want::On]);
    let mut agent = AuxiliaryTaskDiscovery::new(psi, 2, 10, params(Some(2)), &fe_of(3)).unwrap();
    let mut sensed = agent.start_episode(&fe_of(3)).unwrap();
    for (s, a, s2) in [
        (3usize, 0usize, 2usize),
        (2, 0, 1),
        (1, 0, 0),
        (0, 1, 1),
        (1, 1, 2),
        (2, 1, 3),
        (3, 1, 4),
    ] {
        let (x, x2) = (
            features.features(&s).unwrap(),
            features.features(&s2).unwrap(),
        );
        sensed = agent
            .observe(&SensedStep {
                state: &sensed,
                x: &x,
                action: a,
                next_fe: &fe_of(s2),
                x_next: &x2,
                events: Events::NONE,
                status: EpisodeStatus::Running,
            })
            .unwrap()
            .next;
    }
    assert_eq!(agent.horde().len(), 4); // primary + 3 auxiliary
    let mut ranked: Vec<(f64, usize)> = agent
        .horde()
        .demons()
        .iter()
        .filter_map(|d| d.task.cluster().map(|c| (d.mean_abs_td_error(), c)))
        .collect();
    ranked.sort_by(|a, b| a.0.total_cmp(&b.0));
    let dropped = agent.end_episode();
    assert_eq!(dropped, vec![ranked[2].1]);
    assert_eq!(agent.horde().len(), 3);
    assert!(agent.auxiliary(ranked[2].1).is_none());
    assert!(agent.auxiliary(ranked[0].1).is_some());
}

#[test]
fn bad_parameters_are_typed_errors() {
    assert!(ClusterParams::new(f64::NAN, 1.0).is_err());
    assert!(ClusterParams::new(-1.0, 1.0).is_err());
    assert!(ClusterParams::new(1.0, f64::INFINITY).is_err());
    let psi = FeaturePattern::new(vec![Want::On]);
    assert!(AuxiliaryTaskDiscovery::new(psi.clone(), 2, 10, params(Some(0)), &[0.0]).is_err());
    assert!(AuxiliaryTaskDiscovery::new(psi, 2, 10, params(None), &[0.0, 1.0]).is_err());
}

#[test]
fn the_history_replays_the_cluster_count() {
    let mut c = AdaptiveClustering::new(2, ClusterParams::new(1.0, 0.1).unwrap()).unwrap();
    c.observe(&[0.0, 0.0]).unwrap(); // before recording
    c.record_history();
    for x in [[0.0, 0.0], [1.0, 0.0], [1.0, 0.0], [0.0, 1.0]] {
        c.observe(&x).unwrap();
    }
    let h = c.history().unwrap();
    assert_eq!(h.len(), 4);
    assert_eq!(
        h.iter().map(|a| a.seeded).collect::<Vec<_>>(),
        vec![false, true, false, true]
    );
    assert_eq!(c.clusters_over_time().unwrap(), vec![1, 2, 2, 3]);
}

#[test]
fn frozen_auxiliary_tasks_keep_their_initial_values_and_new_tasks_are_initialised_first() {
    use cluster::discovery::AuxiliaryLearning;
    let features = Tabular::new(10).unwrap();
    let psi = FeaturePattern::new(vec![Want::DontCare, Want::DontCare, Want::On]);
    let run = |learning: AuxiliaryLearning| {
        let mut agent = AuxiliaryTaskDiscovery::new(psi.clone(), 2, 10, params(None), &fe_of(3))
            .unwrap()
            .with_auxiliary_learning(learning)
            .unwrap();
        let mut inits = 0;
        let mut s = agent.start_episode(&fe_of(3)).unwrap();
        // Walk the corridor 3 -> 0 -> 9 and back, twice.
        let cells: Vec<usize> = (0..3).rev().chain(1..10).chain((0..9).rev()).collect();
        let mut at = 3;
        for &next in &cells {
            let action = usize::from(next > at);
            let o = agent
                .observe_initialising(
                    &SensedStep {
                        state: &s,
                        x: &features.features(&at).unwrap(),
                        action,
                        next_fe: &fe_of(next),
                        x_next: &features.features(&next).unwrap(),
                        events: Events::NONE,
                        status: EpisodeStatus::Running,
                    },
                    &mut |q| {
                        inits += 1;
                        q.weights_mut().fill(0.5);
                    },
                )
                .unwrap();
            s = o.next;
            at = next;
        }
        (agent, inits)
    };
    let (frozen, inits) = run(AuxiliaryLearning::Frozen);
    // Clusters: 000 (seeded by `new`), then 100, 010, 001 seeded by steps.
    assert_eq!(frozen.clustering().len(), 4);
    assert_eq!(inits, 3);
    assert_eq!(frozen.horde().len(), 1);
    for c in 1..4 {
        let q = frozen.prior(c).unwrap();
        assert!(q.weights().iter().all(|&w| w == 0.5), "cluster {c}");
    }
    assert!(frozen.prior(0).unwrap().weights().iter().all(|&w| w == 0.0));
    let (learning, inits) = run(AuxiliaryLearning::OffPolicy);
    assert_eq!(inits, 3);
    assert_eq!(learning.horde().len(), 5);
    assert!(
        learning
            .prior(1)
            .unwrap()
            .weights()
            .iter()
            .any(|&w| w != 0.5)
    );
    // The primary task learns the same way under both rules.
    assert_eq!(frozen.primary().q, learning.primary().q);
}
