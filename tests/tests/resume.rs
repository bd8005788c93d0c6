//! A learning run checkpointed to disk at an episode boundary and resumed
//! ends bit-identical to the same run done in one go: the property the
//! reproduction harness relies on (DESIGN.md section 8), checked through
//! the public API only.

use rl_core::persist;
use rl_core::prelude::*;
use rl_core::toy::SlipperyCorridor;
use serde::{Deserialize, Serialize};

const LEN: usize = 12;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct Reach(usize);

impl Task<usize> for Reach {
    fn reward(&self, t: &Transition<'_, usize>) -> f64 {
        GoalRewards::NAVIGATION.score(*t.next_state == self.0, t.events)
    }
    fn is_goal(&self, s: &usize) -> bool {
        *s == self.0
    }
}

fn fresh() -> Horde<Reach> {
    let mut horde = Horde::new(2, LEN).unwrap();
    let params = QLambdaParams::new(0.3, 0.9, 0.9).unwrap().watkins(true);
    horde.add(Reach(LEN - 1), params).unwrap(); // primary: behaviour follows it
    horde.add(Reach(3), params).unwrap(); // secondary, learned off policy
    horde.add(Reach(7), params).unwrap();
    horde
}

/// Episodes `from..to`, each with its own stream derived from the root seed
/// and the episode index, so any episode can be the first after a resume.
fn run_episodes(horde: &mut Horde<Reach>, from: u64, to: u64, parallel: bool) {
    let features = Tabular::new(LEN).unwrap();
    let slip = rl_core::params::Probability::new(0.1).unwrap();
    let policy = EpsilonGreedy::new(0.2).unwrap();
    for episode in from..to {
        let mut rng = Seed::root(99).child("resume-test").index(episode).rng();
        let mut env = TimeLimit::new(SlipperyCorridor::new(LEN, slip).unwrap(), 60).unwrap();
        let mut s = env.reset(&mut rng);
        loop {
            let x = features.features(&s).unwrap();
            let qv = horde.demon(0).unwrap().q.q_values(&x).unwrap();
            let a = policy.select(&qv, &mut rng).unwrap();
            let step = env.step(a, &mut rng).unwrap();
            let x2 = features.features(&step.state).unwrap();
            let b = BehaviourStep {
                state: &s,
                x: &x,
                action: a,
                next_state: &step.state,
                x_next: &x2,
                events: step.events,
                status: step.status,
            };
            if parallel {
                horde.observe_parallel(&b).unwrap();
            } else {
                horde.observe(&b).unwrap();
            }
            s = step.state;
            if step.status.is_done() {
                break;
            }
        }
    }
}

#[test]
fn checkpointed_and_resumed_run_equals_uninterrupted_run() {
    let mut straight = fresh();
    run_episodes(&mut straight, 0, 200, false);

    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("checkpoint.eerl");
    let mut first = fresh();
    run_episodes(&mut first, 0, 80, false);
    persist::save(&path, &first).unwrap();
    drop(first);
    let mut resumed: Horde<Reach> = persist::load(&path).unwrap();
    // Resume on the parallel path: thread count must not matter either.
    run_episodes(&mut resumed, 80, 200, true);

    assert_eq!(resumed, straight);
    // And the run learned something, so the comparison is not vacuous.
    let start = Tabular::new(LEN).unwrap().features(&0).unwrap();
    let q = straight.demon(0).unwrap().q.q_values(&start).unwrap();
    assert!(q[Corridor::RIGHT] > q[Corridor::LEFT], "{q:?}");
}
