//! Transition-sequence replay: Alg. 3 (library), Alg. 4 (virtual
//! sequences), Alg. 5 (replay) and the corridor propagation test.

mod common;

use common::{path, step};
use proptest::prelude::*;
use replay::{
    ExactState, HighReward, Intersect, NoReplay, Replay, ReplayBudget, ReplayError, ReplayOrder,
    SameFeatures, Sequence, SequenceLibrary, StoredTransition, TabularState,
    TransitionSequenceParams, TransitionSequenceReplay, UniformReplay, VirtualSequence,
    WithinTolerance,
};
use rl_core::prelude::*;
use std::sync::Arc;

fn scored(td: f64) -> Sequence<usize> {
    Sequence::new(vec![step(0, 1, 1.0)], vec![td]).unwrap()
}

proptest! {
    /// Alg. 3: never more than l sequences; a sequence is admitted iff
    /// W_new * tau > max(W) (-inf for an empty library); the library holds
    /// the l latest admitted sequences.
    #[test]
    fn prop_library_admits_by_algorithm_3(
        scores in proptest::collection::vec(0.0f64..100.0, 0..60),
        tau in prop_oneof![Just(1.0), Just(0.5), Just(2.0), 0.1f64..3.0],
        l in 1usize..6,
    ) {
        let mut lib = SequenceLibrary::new(tau, l).unwrap();
        let mut admitted: Vec<f64> = Vec::new();
        for w in scores {
            let held: Vec<f64> = admitted.iter().rev().take(l).copied().collect();
            let best = held.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            let expect = w * tau > best;
            let got = lib.offer(scored(w)).is_admitted();
            prop_assert_eq!(got, expect);
            if got {
                admitted.push(w);
            }
            prop_assert!(lib.len() <= l);
            let mut expect_held: Vec<f64> = admitted.iter().rev().take(l).copied().collect();
            expect_held.reverse();
            let held_now: Vec<f64> = lib.iter().map(|s| s.max_abs_td()).collect();
            prop_assert_eq!(held_now, expect_held);
        }
    }

    /// Alg. 4: a virtual sequence is Theta_b's prefix up to an intersection
    /// state followed by Theta_t's suffix from it, the intersection is the
    /// latest possible in Theta_b, and the result is a valid chain.
    #[test]
    fn prop_virtual_sequence_is_prefix_then_suffix_and_a_chain(
        b_states in proptest::collection::vec(0usize..12, 2..40),
        t_states in proptest::collection::vec(0usize..12, 2..40),
    ) {
        let b: Arc<[StoredTransition<usize>]> = path(&b_states).into();
        let t_tr = path(&t_states);
        let n_t = t_tr.len();
        let t = Sequence::new(t_tr, vec![1.0; n_t]).unwrap();
        let b_starts = &b_states[..b_states.len() - 1];
        let t_starts = &t_states[..t_states.len() - 1];
        // The three exact matchers agree on tabular states.
        let exact = ExactState.intersect(&b, t.transitions());
        prop_assert_eq!(TabularState::new(12).unwrap().intersect(&b, t.transitions()), exact);
        prop_assert_eq!(SameFeatures.intersect(&b, t.transitions()), exact);
        match VirtualSequence::build(&b, &t, &ExactState) {
            None => prop_assert!(b_starts.iter().all(|s| !t_starts.contains(s))),
            Some(v) => {
                let i_b = v.prefix_len();
                let i_t = n_t - v.suffix().len();
                prop_assert_eq!(v.prefix(), &b[..i_b]);
                prop_assert_eq!(v.suffix(), &t.transitions()[i_t..]);
                prop_assert_eq!(b_starts[i_b], t_starts[i_t]);
                // Maximal Theta_b prefix: no later Theta_b state meets Theta_t.
                prop_assert!(b_starts[i_b + 1..].iter().all(|s| !t_starts.contains(s)));
                // Latest visit in Theta_t.
                prop_assert!(t_starts[i_t + 1..].iter().all(|&s| s != t_starts[i_t]));
                prop_assert!(v.is_state_chain());
                prop_assert_eq!(v.len(), i_b + n_t - i_t);
                let last = v.iter().last().unwrap();
                prop_assert_eq!(last, t.transitions().last().unwrap());
            }
        }
    }
}

#[test]
fn soft_intersections_join_within_tolerance() {
    let tr = |s: f64, s2: f64| {
        let x = ActiveFeatures::from_indices(1, [0]).unwrap();
        StoredTransition::new(
            vec![s],
            x.clone(),
            0,
            0.0,
            vec![s2],
            x,
            EpisodeStatus::Running,
        )
        .unwrap()
    };
    let b: Arc<[_]> = vec![tr(0.0, 1.0), tr(1.0, 2.0), tr(2.0, 3.0)].into();
    let t = Sequence::new(vec![tr(9.0, 2.02), tr(2.02, 7.0)], vec![1.0, 50.0]).unwrap();
    let v = VirtualSequence::build(&b, &t, &WithinTolerance::new(0.05).unwrap()).unwrap();
    assert_eq!(v.prefix_len(), 2);
    assert_eq!(v.suffix().len(), 1);
    assert!(WithinTolerance::new(-1.0).is_err());
    assert!(WithinTolerance::new(f64::NAN).is_err());
}

#[test]
fn replay_follows_algorithm_5_order_and_budget() {
    // One stored sequence 3 -> 4 -> 5 (+100); replay forward: first
    // update reads Q(4) = 0, so only the last transition changes in pass 1.
    let f = Tabular::new(common::N_STATES).unwrap();
    // The episode's own Theta_b meets its Theta_t, so L_v holds the same
    // path; replaying only L_v makes the single pass visible.
    let p = TransitionSequenceParams::new(10, 10, 5)
        .unwrap()
        .replay_library(false);
    let mut ts = TransitionSequenceReplay::new(p, ExactState).unwrap();
    ts.observe(step(3, 4, 0.0), 0.0).unwrap();
    ts.observe(step(4, 5, 100.0), 100.0).unwrap();
    ts.end_episode().unwrap();
    assert_eq!(ts.library().len(), 1);
    let learner = QLearning::new(0.5, 0.9).unwrap();
    let mut rng = Seed::root(0).rng();
    let mut q = LinearQ::zeros(2, common::N_STATES).unwrap();
    let r = ts
        .replay(&mut q, &learner, ReplayBudget::Exhaust, &mut rng)
        .unwrap();
    assert_eq!(r.updates, ts.exhaust_len());
    assert_eq!(q.q(&f.features(&3).unwrap(), 1).unwrap(), 0.0);
    assert_eq!(q.q(&f.features(&4).unwrap(), 1).unwrap(), 50.0);
    // Budget 1 stops after the first transition.
    let mut q = LinearQ::zeros(2, common::N_STATES).unwrap();
    let r = ts
        .replay(&mut q, &learner, ReplayBudget::Updates(1), &mut rng)
        .unwrap();
    assert_eq!(r.updates, 1);
    // Backward order reaches the first transition in one pass.
    let p = TransitionSequenceParams::new(10, 10, 5)
        .unwrap()
        .order(ReplayOrder::Backward)
        .replay_library(false);
    let mut ts = TransitionSequenceReplay::new(p, ExactState).unwrap();
    ts.observe(step(3, 4, 0.0), 0.0).unwrap();
    ts.observe(step(4, 5, 100.0), 100.0).unwrap();
    ts.end_episode().unwrap();
    let mut q = LinearQ::zeros(2, common::N_STATES).unwrap();
    ts.replay(&mut q, &learner, ReplayBudget::Exhaust, &mut rng)
        .unwrap();
    assert_eq!(q.q(&f.features(&3).unwrap(), 1).unwrap(), 0.5 * 0.9 * 50.0);
}

#[test]
fn online_high_reward_rule_triggers_sequences() {
    let p = TransitionSequenceParams::new(50, 50, 5)
        .unwrap()
        .high_reward(HighReward::AboveMean {
            k_sigma: 2.0,
            warmup: 5,
        })
        .unwrap();
    let mut ts = TransitionSequenceReplay::new(p, ExactState).unwrap();
    for s in 0..10 {
        ts.observe(step(s, s + 1, -1.0), 1.0).unwrap();
    }
    assert!(ts.library().is_empty());
    ts.observe(step(10, 11, 50.0), 50.0).unwrap();
    assert_eq!(ts.library().len(), 1);
    assert_eq!(ts.library().iter().next().unwrap().len(), 11);
}

#[test]
fn bad_input_is_a_typed_error() {
    assert!(matches!(
        TransitionSequenceParams::new(0, 1, 1),
        Err(ReplayError::Param(_))
    ));
    assert!(matches!(
        TransitionSequenceParams::new(1, 0, 1),
        Err(ReplayError::Param(_))
    ));
    let p = TransitionSequenceParams::new(5, 5, 5).unwrap();
    assert!(p.tau(0.0).is_err());
    assert!(p.tau(f64::NAN).is_err());
    assert!(p.l(4).is_err());
    assert!(p.high_reward(HighReward::AtLeast(f64::NAN)).is_err());
    assert!(
        p.high_reward(HighReward::AboveMean {
            k_sigma: -1.0,
            warmup: 1
        })
        .is_err()
    );
    assert!(
        p.high_reward(HighReward::AboveMean {
            k_sigma: 1.0,
            warmup: 0
        })
        .is_err()
    );
    assert!(SequenceLibrary::<usize>::new(1.0, 0).is_err());
    let mut ts = TransitionSequenceReplay::new(p, ExactState).unwrap();
    ts.observe(step(0, 1, 0.0), 0.0).unwrap();
    assert!(matches!(
        ts.observe(step(5, 6, 0.0), 0.0),
        Err(ReplayError::InvalidSequence(_))
    ));
    assert!(ts.observe(step(1, 2, 0.0), f64::NAN).is_err());
    assert!(matches!(
        Sequence::<usize>::new(vec![], vec![]),
        Err(ReplayError::InvalidSequence(_))
    ));
    assert!(Sequence::new(path(&[0, 1, 2]), vec![1.0]).is_err());
    assert!(Sequence::new(path(&[0, 1, 2]), vec![1.0, f64::NAN]).is_err());
    let broken = vec![step(0, 1, 0.0), step(2, 3, 0.0)];
    assert!(matches!(
        Sequence::new(broken, vec![1.0, 1.0]),
        Err(ReplayError::InvalidSequence(_))
    ));
}

/// Runs `episodes` episodes of a uniformly random behaviour policy on a
/// corridor (start 0, goal at the right end: +100 and terminal; 0
/// otherwise, so zero-initialised values carry no optimism and only the
/// goal reward can make RIGHT greedy), with online Q-learning and the given replay strategy called
/// at the end of every episode. Returns the value function and the total
/// number of replay updates.
fn corridor_run<R: Replay<usize>>(
    strategy: &mut R,
    budget: impl Fn(usize) -> ReplayBudget,
    episodes: usize,
) -> (LinearQ, Vec<usize>) {
    const LEN: usize = 12;
    let f = Tabular::new(LEN).unwrap();
    let mut q = LinearQ::zeros(2, LEN).unwrap();
    let learner = QLearning::new(0.3, 0.9).unwrap();
    let seed = Seed::root(4).child("corridor");
    let mut env_rng = seed.child("env").rng();
    let mut policy_rng = seed.child("policy").rng();
    let mut replay_rng = seed.child("replay").rng();
    let mut env = TimeLimit::new(Corridor::new(LEN).unwrap().with_start(0), 400).unwrap();
    let mut updates = Vec::new();
    for ep in 0..episodes {
        let mut s = env.reset(&mut env_rng);
        loop {
            // Random behaviour, independent of Q: every strategy sees the
            // same experience, so only replay differs.
            let a = rand::RngExt::random_range(&mut policy_rng, 0..2);
            let step = env.step(a, &mut env_rng).unwrap();
            let goal = step.state == LEN - 1;
            let (r, status) = if goal {
                (100.0, EpisodeStatus::Terminated)
            } else {
                (0.0, step.status)
            };
            let t = StoredTransition::new(
                s,
                f.features(&s).unwrap(),
                a,
                r,
                step.state,
                f.features(&step.state).unwrap(),
                status,
            )
            .unwrap();
            let mut l = learner;
            let delta = l.update(&mut q, &t.experience()).unwrap();
            strategy.observe(t, delta).unwrap();
            s = step.state;
            if status.is_done() {
                break;
            }
        }
        strategy.end_episode().unwrap();
        updates.push(
            strategy
                .replay(&mut q, &learner, budget(ep), &mut replay_rng)
                .unwrap()
                .updates,
        );
    }
    (q, updates)
}

/// Number of cells from which the greedy policy (ties -> LEFT) walks to the
/// goal within 2 * LEN steps.
fn greedy_reach(q: &LinearQ) -> usize {
    let len = q.dim();
    let f = Tabular::new(len).unwrap();
    (0..len - 1)
        .filter(|&start| {
            let mut s = start;
            for _ in 0..2 * len {
                let v = q.q_values(&f.features(&s).unwrap()).unwrap();
                s = if v[1] > v[0] {
                    s + 1
                } else {
                    s.saturating_sub(1)
                };
                if s == len - 1 {
                    return true;
                }
            }
            false
        })
        .count()
}

#[test]
fn transition_sequences_propagate_the_goal_reward_faster_than_no_replay() {
    let episodes = 4;
    let (q_none, _) = corridor_run(&mut NoReplay, |_| ReplayBudget::Exhaust, episodes);
    let p = TransitionSequenceParams::new(1000, 1000, 50).unwrap();
    let mut ts = TransitionSequenceReplay::new(p, ExactState).unwrap();
    let (q_ts, ts_updates) = corridor_run(&mut ts, |_| ReplayBudget::Exhaust, episodes);
    assert!(
        !ts.library().is_empty(),
        "the random walk must reach the goal at least once"
    );
    let (reach_none, reach_ts) = (greedy_reach(&q_none), greedy_reach(&q_ts));
    let f = Tabular::new(12).unwrap();
    let v0 = |q: &LinearQ| q.max_q(&f.features(&0).unwrap()).unwrap();
    eprintln!(
        "corridor after {episodes} episodes: greedy reach ts {reach_ts} / none {reach_none}; V(0) ts {} / none {}; ts updates {ts_updates:?}",
        v0(&q_ts),
        v0(&q_none)
    );
    assert!(
        reach_ts > reach_none,
        "greedy reach: ts {reach_ts}, none {reach_none}"
    );
    assert!(
        v0(&q_ts) > v0(&q_none),
        "V(0): ts {}, none {}",
        v0(&q_ts),
        v0(&q_none)
    );
    // Equal budgets: uniform replay gets exactly the updates TS used.
    let mut uni = UniformReplay::new(10_000, 32).unwrap();
    let (_, uni_updates) = corridor_run(
        &mut uni,
        |ep| ReplayBudget::Updates(ts_updates[ep]),
        episodes,
    );
    assert_eq!(uni_updates, ts_updates);
}
