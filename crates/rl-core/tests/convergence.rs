//! Q-learning and Q(lambda) converge to Q* on a small deterministic MDP.
//!
//! The MDP is a 6-cell corridor whose right end is the goal (+100, terminal
//! for the task), with -100 for bumping into the left wall and -10 per other
//! step, gamma = 0.9. Q* comes from value iteration run to machine precision.
//!
//! Why the tolerance is 1e-6: the dynamics and rewards are deterministic,
//! so Q* is a fixed point of every sampled update (every TD error is exactly
//! 0 there, greedy or not), and each update is a contraction towards it. The
//! error therefore shrinks geometrically with no noise floor; after the
//! number of updates used here it sits far below 1e-6 of the value scale
//! (|Q*| <= 100), so 1e-6 is tight enough to catch a wrong bootstrap,
//! a wrong trace or a wrong terminal rule (each is off by >= 1) while leaving
//! room for rounding.

use rl_core::prelude::*;

const LEN: usize = 6;
const GOAL: usize = LEN - 1;
const GAMMA: f64 = 0.9;

fn task() -> GoalTask<impl Fn(&usize) -> bool + Clone> {
    GoalTask::new(|s: &usize| *s == GOAL, GoalRewards::NAVIGATION)
}

/// Q*(s, a) by value iteration; the goal state's row stays 0 (terminal).
fn q_star() -> Vec<[f64; 2]> {
    let mut env = Corridor::new(LEN).unwrap();
    let t = task();
    let mut rng = Seed::root(0).rng();
    let mut q = vec![[0.0f64; 2]; LEN];
    for _ in 0..10_000 {
        let mut next_q = q.clone();
        for (s, row) in next_q.iter_mut().enumerate().take(GOAL) {
            for (a, value) in row.iter_mut().enumerate() {
                env = env.with_start(s);
                env.reset(&mut rng);
                let step = env.step(a, &mut rng).unwrap();
                let r = t.reward(&Transition {
                    state: &s,
                    action: a,
                    next_state: &step.state,
                    events: step.events,
                });
                let boot = if t.is_goal(&step.state) {
                    0.0
                } else {
                    GAMMA * q[step.state][0].max(q[step.state][1])
                };
                *value = r + boot;
            }
        }
        let delta: f64 = q
            .iter()
            .zip(&next_q)
            .flat_map(|(x, y)| [(x[0] - y[0]).abs(), (x[1] - y[1]).abs()])
            .fold(0.0, f64::max);
        q = next_q;
        if delta == 0.0 {
            break;
        }
    }
    q
}

/// Learns from a uniformly random behaviour (maximally off policy) and
/// returns the largest |Q - Q*| over non-goal states.
fn max_error<L: Learner>(mut learner: L, episodes: usize, seed: u64) -> f64 {
    let features = Tabular::new(LEN).unwrap();
    let t = task();
    let mut env = TimeLimit::new(Corridor::new(LEN).unwrap(), 30).unwrap();
    let mut q = LinearQ::zeros(2, LEN).unwrap();
    let behaviour = EpsilonGreedy::new(1.0).unwrap();
    let mut rng = Seed::root(seed).rng();
    for _ in 0..episodes {
        let mut s = rl_core::eval::non_goal_start(&mut env, &t, 100, &mut rng).unwrap();
        loop {
            let x = features.features(&s).unwrap();
            let a = behaviour
                .select(&q.q_values(&x).unwrap(), &mut rng)
                .unwrap();
            let step = env.step(a, &mut rng).unwrap();
            let reward = t.reward(&Transition {
                state: &s,
                action: a,
                next_state: &step.state,
                events: step.events,
            });
            let status = if t.is_goal(&step.state) {
                EpisodeStatus::Terminated
            } else {
                step.status
            };
            let x2 = features.features(&step.state).unwrap();
            learner
                .update(
                    &mut q,
                    &Experience {
                        x: &x,
                        action: a,
                        reward,
                        x_next: &x2,
                        status,
                    },
                )
                .unwrap();
            s = step.state;
            if status.is_done() {
                break;
            }
        }
    }
    let star = q_star();
    let mut err = 0.0f64;
    for (s, row) in star.iter().enumerate().take(GOAL) {
        let x = features.features(&s).unwrap();
        for (a, &qs) in row.iter().enumerate() {
            err = err.max((q.q(&x, a).unwrap() - qs).abs());
        }
    }
    err
}

#[test]
fn value_iteration_gives_the_known_optimum() {
    // From the cell next to the goal, moving right earns +100 at once.
    let q = q_star();
    assert_eq!(q[GOAL - 1][Corridor::RIGHT], 100.0);
    // Two cells away: -10 then +100 discounted.
    assert!((q[GOAL - 2][Corridor::RIGHT] - (-10.0 + GAMMA * 100.0)).abs() < 1e-12);
    // Bumping into the left wall from cell 0 costs -100 and stays at 0.
    let v0 = q[0][0].max(q[0][1]);
    assert!((q[0][Corridor::LEFT] - (-100.0 + GAMMA * v0)).abs() < 1e-9);
}

#[test]
fn q_learning_converges_to_q_star() {
    let err = max_error(QLearning::new(0.5, GAMMA).unwrap(), 3000, 1);
    assert!(err < 1e-6, "max |Q - Q*| = {err}");
}

#[test]
fn watkins_q_lambda_converges_to_q_star_off_policy() {
    let params = QLambdaParams::new(0.3, GAMMA, 0.9).unwrap().watkins(true);
    let learner = QLambda::new(params, &LinearQ::zeros(2, LEN).unwrap());
    let err = max_error(learner, 3000, 2);
    assert!(err < 1e-6, "max |Q - Q*| = {err}");
}

#[test]
fn q_lambda_with_lambda_zero_is_q_learning() {
    let params = QLambdaParams::new(0.5, GAMMA, 0.0).unwrap();
    let learner = QLambda::new(params, &LinearQ::zeros(2, LEN).unwrap());
    let a = max_error(learner, 500, 3);
    let b = max_error(QLearning::new(0.5, GAMMA).unwrap(), 500, 3);
    assert_eq!(a.to_bits(), b.to_bits());
}

#[test]
fn q_lambda_without_the_cut_also_reaches_q_star_here() {
    // In a deterministic MDP every TD error is 0 at Q*, so Q* is a fixed
    // point even for Q(lambda) whose traces run along exploratory actions.
    // (In stochastic worlds the uncut form is biased off policy, which is
    // why the thesis's unstated choice matters: DESIGN.md open point 4.)
    let params = QLambdaParams::new(0.3, GAMMA, 0.9).unwrap();
    let learner = QLambda::new(params, &LinearQ::zeros(2, LEN).unwrap());
    let err = max_error(learner, 3000, 2);
    assert!(err < 1e-6, "max |Q - Q*| = {err}");
}
