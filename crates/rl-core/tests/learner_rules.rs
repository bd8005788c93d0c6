//! The details of the update rules: Watkins cut, terminal vs truncated,
//! Horde task termination, bad input, tie-breaking.

use rl_core::prelude::*;

fn fx(dim: usize, i: &[usize]) -> ActiveFeatures {
    ActiveFeatures::from_indices(dim, i.iter().copied()).unwrap()
}

fn exp<'a>(
    x: &'a ActiveFeatures,
    action: usize,
    reward: f64,
    x_next: &'a ActiveFeatures,
    status: EpisodeStatus,
) -> Experience<'a> {
    Experience {
        x,
        action,
        reward,
        x_next,
        status,
    }
}

#[test]
fn watkins_cut_clears_traces_only_on_non_greedy_actions() {
    let dim = 4;
    // Action 1 is greedy in every state, action 0 is not; in state 3 the two
    // actions tie.
    let greedy_one = || {
        let mut q = LinearQ::zeros(2, dim).unwrap();
        for s in 0..3 {
            let i = q.index(s, 1);
            q.weights_mut()[i] = 1.0;
        }
        q
    };
    let mut q = greedy_one();
    let params = QLambdaParams::new(0.1, 0.9, 0.9).unwrap().watkins(true);
    let mut learner = QLambda::new(params, &q);
    let (s0, s1, s2, s3) = (fx(dim, &[0]), fx(dim, &[1]), fx(dim, &[2]), fx(dim, &[3]));

    learner
        .update(&mut q, &exp(&s0, 1, 0.0, &s1, EpisodeStatus::Running))
        .unwrap();
    assert_eq!(learner.traces().len(), 1);
    // Greedy again: the old trace decays and stays.
    learner
        .update(&mut q, &exp(&s1, 1, 0.0, &s2, EpisodeStatus::Running))
        .unwrap();
    assert_eq!(learner.traces().len(), 2);
    // A tie (state 3: both actions worth 0) counts as greedy: nothing is cut.
    learner
        .update(&mut q, &exp(&s3, 0, 0.0, &s2, EpisodeStatus::Running))
        .unwrap();
    assert_eq!(learner.traces().len(), 3);
    // Non-greedy: everything before is cut; only the new trace remains.
    learner
        .update(&mut q, &exp(&s2, 0, 0.0, &s3, EpisodeStatus::Running))
        .unwrap();
    assert_eq!(learner.traces().len(), 1);
    assert!(learner.traces().get(q.index(2, 0)) > 0.0);

    // The same sequence without the cut keeps all four.
    let mut q2 = greedy_one();
    let mut naive = QLambda::new(QLambdaParams::new(0.1, 0.9, 0.9).unwrap(), &q2);
    for (x, a, y) in [(&s0, 1, &s1), (&s1, 1, &s2), (&s3, 0, &s2), (&s2, 0, &s3)] {
        naive
            .update(&mut q2, &exp(x, a, 0.0, y, EpisodeStatus::Running))
            .unwrap();
    }
    assert_eq!(naive.traces().len(), 4);
}

#[test]
fn terminal_does_not_bootstrap_and_truncated_does() {
    let dim = 2;
    let w = vec![0.0, 0.0, 0.0, 50.0]; // feature-major: Q(s1, 1) = 50
    let (s0, s1) = (fx(dim, &[0]), fx(dim, &[1]));
    let mut learner = QLearning::new(1.0, 0.5).unwrap();

    // Terminal on the step a time limit ran out: still terminal.
    for status in [EpisodeStatus::Terminated, EpisodeStatus::TerminatedAtLimit] {
        let mut q = LinearQ::from_weights(2, dim, w.clone()).unwrap();
        let d = learner
            .update(&mut q, &exp(&s0, 0, 1.0, &s1, status))
            .unwrap();
        assert_eq!(d, 1.0);
    }

    let mut q = LinearQ::from_weights(2, dim, w.clone()).unwrap();
    let d = learner
        .update(&mut q, &exp(&s0, 0, 1.0, &s1, EpisodeStatus::Truncated))
        .unwrap();
    assert_eq!(d, 1.0 + 0.5 * 50.0);

    // Q(lambda): the same rule, and traces are cleared after either end.
    for status in [
        EpisodeStatus::Terminated,
        EpisodeStatus::Truncated,
        EpisodeStatus::TerminatedAtLimit,
    ] {
        let mut q = LinearQ::from_weights(2, dim, w.clone()).unwrap();
        let mut ql = QLambda::new(QLambdaParams::new(1.0, 0.5, 0.9).unwrap(), &q);
        let d = ql.update(&mut q, &exp(&s0, 0, 1.0, &s1, status)).unwrap();
        let expected = if status.is_terminated() { 1.0 } else { 26.0 };
        assert_eq!(d, expected);
        assert!(ql.traces().is_empty());
    }
}

#[test]
fn bad_input_is_a_typed_error_and_changes_nothing() {
    let mut q = LinearQ::zeros(2, 3).unwrap();
    let mut ql = QLambda::new(QLambdaParams::new(0.5, 0.9, 0.9).unwrap(), &q);
    let x = fx(3, &[0]);
    let wrong = fx(4, &[0]);
    let before = q.clone();
    assert!(matches!(
        ql.update(&mut q, &exp(&x, 0, f64::NAN, &x, EpisodeStatus::Running)),
        Err(RlError::NonFinite { .. })
    ));
    assert!(matches!(
        ql.update(&mut q, &exp(&x, 2, 0.0, &x, EpisodeStatus::Running)),
        Err(RlError::InvalidAction { .. })
    ));
    assert!(matches!(
        ql.update(&mut q, &exp(&wrong, 0, 0.0, &x, EpisodeStatus::Running)),
        Err(RlError::Dimension(_))
    ));
    assert!(matches!(
        ql.update(
            &mut q,
            &exp(&x, 0, f64::INFINITY, &x, EpisodeStatus::Running)
        ),
        Err(RlError::NonFinite { .. })
    ));
    assert_eq!(q, before);
    assert!(ql.traces().is_empty());
    assert!(LinearQ::from_weights(1, 2, vec![0.0, f64::NAN]).is_err());
    assert!(LinearQ::from_weights(1, 2, vec![0.0]).is_err());
    assert!(LinearQ::zeros(0, 2).is_err());
    assert!(QLearning::new(0.0, 0.9).is_err());
    assert!(
        QLambdaParams::new(0.3, 0.9, 0.9)
            .unwrap()
            .trace_threshold(1.0)
            .is_err()
    );
    assert!(EvalParams::new(0, 100).is_err());
    assert!(TimeLimit::new(Corridor::new(3).unwrap(), 0).is_err());
    assert!(matches!(
        greedy(&[], &mut Seed::root(0).rng()),
        Err(RlError::NoActions)
    ));
    assert!(greedy(&[0.0, f64::NAN], &mut Seed::root(0).rng()).is_err());
}

#[test]
fn horde_task_reaching_its_goal_is_terminal_while_behaviour_goes_on() {
    let dim = 5;
    let features = Tabular::new(dim).unwrap();
    let goal_at = |g: usize| GoalTask::new(move |s: &usize| *s == g, GoalRewards::NAVIGATION);
    let mut horde = Horde::new(2, dim).unwrap();
    let params = QLambdaParams::new(0.5, 0.9, 0.9).unwrap();
    // Prior values so that a bootstrap would be visible.
    let prior = LinearQ::from_weights(2, dim, vec![7.0; 2 * dim]).unwrap();
    let reaches = horde
        .add_with_values(goal_at(2), prior.clone(), params)
        .unwrap();
    let other = horde.add_with_values(goal_at(4), prior, params).unwrap();
    let (s, s2) = (1usize, 2usize);
    let (x, x2) = (
        features.features(&s).unwrap(),
        features.features(&s2).unwrap(),
    );
    horde
        .observe(&BehaviourStep {
            state: &s,
            x: &x,
            action: Corridor::RIGHT,
            next_state: &s2,
            x_next: &x2,
            events: Events::NONE,
            status: EpisodeStatus::Running,
        })
        .unwrap();
    // The task whose goal is cell 2: +100, no bootstrap.
    assert_eq!(horde.demon(reaches).unwrap().last_td_error, 100.0 - 7.0);
    assert!(horde.demon(reaches).unwrap().learner.traces().is_empty());
    // The other task bootstraps and keeps its trace.
    assert_eq!(
        horde.demon(other).unwrap().last_td_error,
        -10.0 + 0.9 * 7.0 - 7.0
    );
    assert!(!horde.demon(other).unwrap().learner.traces().is_empty());
    assert!(horde.demon(9).is_err());
}

#[test]
fn greedy_tie_breaking_is_uniform() {
    // Three tied maxima, 30 000 draws: each count ~ Binomial(30 000, 1/3).
    // The chi-square statistic with 2 degrees of freedom exceeds 13.8 with
    // probability 0.001 under uniformity; a biased rule (e.g. "first max"
    // or "last max") gives a statistic in the tens of thousands.
    let q = [1.0, 0.0, 1.0, 1.0, -3.0];
    let mut rng = Seed::root(11).rng();
    let mut counts = [0usize; 5];
    let n = 30_000;
    for _ in 0..n {
        counts[greedy(&q, &mut rng).unwrap()] += 1;
    }
    assert_eq!(counts[1] + counts[4], 0);
    let e = n as f64 / 3.0;
    let chi2: f64 = [counts[0], counts[2], counts[3]]
        .iter()
        .map(|&c| (c as f64 - e).powi(2) / e)
        .sum();
    assert!(chi2 < 13.8, "chi2 = {chi2}, counts = {counts:?}");
}

#[test]
fn softmax_matches_its_probabilities() {
    let policy = Softmax::new(0.5).unwrap();
    let q = [0.0, 0.5, 1.0];
    let mut p = Vec::new();
    policy.probabilities_into(&q, &mut p).unwrap();
    let mut rng = Seed::root(5).rng();
    let n = 60_000;
    let mut counts = [0usize; 3];
    for _ in 0..n {
        counts[policy.select(&q, &mut rng).unwrap()] += 1;
    }
    // Chi-square, 2 degrees of freedom, p = 0.001 critical value 13.8.
    let chi2: f64 = counts
        .iter()
        .zip(&p)
        .map(|(&c, &pa)| (c as f64 - n as f64 * pa).powi(2) / (n as f64 * pa))
        .sum();
    assert!(chi2 < 13.8, "chi2 = {chi2}");
}

#[test]
fn epsilon_beta_greedy_mixes_in_the_stated_proportions() {
    let policy = EpsilonBetaGreedy::new(0.2, 0.5).unwrap();
    let q = [10.0, 0.0, 0.0, 0.0];
    let mut rng = Seed::root(8).rng();
    let n = 40_000;
    let mut counts = [0usize; 4];
    for _ in 0..n {
        counts[policy.select(&q, 3, &mut rng).unwrap()] += 1;
    }
    // P(greedy 0) = 0.3 + 0.2/4, P(advice 3) = 0.5 + 0.2/4, others 0.05 each.
    let p = [0.35, 0.05, 0.05, 0.55];
    let chi2: f64 = counts
        .iter()
        .zip(&p)
        .map(|(&c, &pa)| (c as f64 - n as f64 * pa).powi(2) / (n as f64 * pa))
        .sum();
    // Three degrees of freedom: p = 0.001 critical value 16.3.
    assert!(chi2 < 16.3, "chi2 = {chi2}, counts = {counts:?}");
    assert!(policy.select(&q, 4, &mut rng).is_err());
}

#[test]
fn gym_adapter_reports_goal_as_terminated_and_limit_as_truncated() {
    let task = GoalTask::new(|s: &usize| *s == 9, GoalRewards::NAVIGATION);
    let env = TimeLimit::new(Corridor::new(10).unwrap().with_start(0), 3).unwrap();
    let mut gym = rl_core::gym::SingleTask::new(env, task);
    let mut rng = Seed::root(0).rng();
    gym.reset(&mut rng);
    let mut last = None;
    for _ in 0..3 {
        last = Some(gym.step(Corridor::RIGHT, &mut rng).unwrap());
    }
    let last = last.unwrap();
    assert!(last.truncated && !last.terminated);
    assert!(matches!(gym.step(0, &mut rng), Err(RlError::EpisodeOver)));
}

#[test]
fn evaluation_does_not_stop_at_the_goal() {
    // Always-right policy on a 3-cell corridor, goal = cell 2, reward 1 for
    // every transition into the goal (including the bumps that stay there).
    let q = LinearQ::from_weights(2, 3, vec![0.0, 1.0, 0.0, 1.0, 0.0, 1.0]).unwrap();
    let task = GoalTask::new(
        |s: &usize| *s == 2,
        GoalRewards {
            goal: 1.0,
            bump: -5.0,
            step: 0.0,
        },
    );
    let mut env = Corridor::new(3).unwrap().with_start(0);
    let g = average_return(
        &mut env,
        &task,
        &Tabular::new(3).unwrap(),
        &q,
        EvalParams::new(4, 10).unwrap(),
        &mut Seed::root(0).rng(),
    )
    .unwrap();
    // Start 0: step to 1 (0), then 9 transitions into the goal (9 x 1).
    assert_eq!(g, 9.0);
    env.reset(&mut Seed::root(0).rng());
    let steps = rl_core::eval::steps_to_goal(
        &mut env,
        &task,
        &Tabular::new(3).unwrap(),
        &q,
        10,
        &mut Seed::root(0).rng(),
    )
    .unwrap();
    assert_eq!(steps, Some(2));
}

#[cfg(feature = "rayon")]
#[test]
fn parallel_horde_is_bit_identical_to_sequential() {
    let dim = 40;
    let features = Tabular::new(dim).unwrap();
    let goal_at = |g: usize| GoalTask::new(move |s: &usize| *s == g, GoalRewards::NAVIGATION);
    let params = QLambdaParams::new(0.3, 0.9, 0.9).unwrap().watkins(true);
    let mut seq = Horde::new(2, dim).unwrap();
    for g in 0..dim {
        seq.add(goal_at(g), params).unwrap();
    }
    let mut par = seq.clone();
    let mut env = Corridor::new(dim).unwrap();
    let policy = EpsilonGreedy::new(0.5).unwrap();
    let mut rng = Seed::root(21).rng();
    let mut s = env.reset(&mut rng);
    for _ in 0..3000 {
        let x = features.features(&s).unwrap();
        let a = policy
            .select(&seq.demon(7).unwrap().q.q_values(&x).unwrap(), &mut rng)
            .unwrap();
        let step = env.step(a, &mut rng).unwrap();
        let x2 = features.features(&step.state).unwrap();
        let b = BehaviourStep {
            state: &s,
            x: &x,
            action: a,
            next_state: &step.state,
            x_next: &x2,
            events: step.events,
            status: EpisodeStatus::Running,
        };
        seq.observe(&b).unwrap();
        par.observe_parallel(&b).unwrap();
        s = step.state;
    }
    for (a, b) in seq.demons().iter().zip(par.demons()) {
        let bits = |q: &LinearQ| q.weights().iter().map(|w| w.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&a.q), bits(&b.q));
        assert_eq!(a.learner, b.learner);
    }
}
