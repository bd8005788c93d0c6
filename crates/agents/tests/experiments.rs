//! Invariants of the experiment agents, stated as property tests over small
//! corridors, random seeds and settings.

use agents::primary::PrimaryOutput;
use agents::secondary::{SecondaryOutput, SecondaryRun, TwoTasks};
use agents::{
    AgentConfig, AgentError, BudgetRule, EvalSchedule, LearnerConfig, ReplayConfig,
    ReplayLearnerConfig,
};
use proptest::prelude::*;
use replay::ReplayOrder;
use rl_core::prelude::*;

fn learner(name: &str, strategy: ReplayConfig, budget: BudgetRule) -> ReplayLearnerConfig {
    ReplayLearnerConfig {
        name: name.into(),
        strategy,
        budget,
    }
}

fn config(epsilon: f64, episodes: u32, replay: Vec<ReplayLearnerConfig>) -> AgentConfig {
    let mut c = AgentConfig::new(LearnerConfig::q_learning(0.3, 0.9), epsilon, episodes, 60);
    c.eval.trials = 3;
    c.eval.steps = 12;
    c.eval.schedule = EvalSchedule::Every(2);
    c.replay = replay;
    c
}

fn all_strategies() -> Vec<ReplayLearnerConfig> {
    vec![
        learner(
            "ts",
            ReplayConfig::sequences(30, 30, 5, ReplayOrder::Forward),
            BudgetRule::Exhaust,
        ),
        learner("uniform", ReplayConfig::uniform(200), BudgetRule::SameAs(0)),
        learner(
            "prioritized",
            ReplayConfig::prioritized(200),
            BudgetRule::SameAs(0),
        ),
        learner("none", ReplayConfig::None, BudgetRule::Updates(0)),
    ]
}

/// A secondary-task run in a corridor of `n` cells (B at the right end, T
/// at the left end, starts in the middle), handed to `f`.
fn with_secondary<R>(
    n: usize,
    cfg: &AgentConfig,
    seed: u64,
    f: impl FnOnce(
        SecondaryRun<'_, Corridor, Tabular, Goal, Goal, fn(&usize) -> usize, usize>,
    ) -> Result<R, AgentError>,
) -> Result<R, AgentError> {
    let features = Tabular::new(n)?;
    let b: Goal = GoalTask::new(
        Box::new(move |s: &usize| *s == n - 1),
        GoalRewards::NAVIGATION,
    );
    let t: Goal = GoalTask::new(Box::new(|s: &usize| *s == 0), GoalRewards::NAVIGATION);
    let setup = TwoTasks {
        features: &features,
        primary: &b,
        secondary: &t,
        replay_state: (|s: &usize| *s) as fn(&usize) -> usize,
    };
    let env = Corridor::new(n)?.with_start(n / 2);
    f(SecondaryRun::new(env, setup, cfg, Seed::root(seed))?)
}

/// A goal task with a boxed predicate, so the two tasks share one type.
type Goal = GoalTask<Box<dyn Fn(&usize) -> bool>>;

/// Every episode of a secondary-task run, one by one.
fn secondary(n: usize, cfg: &AgentConfig, seed: u64) -> Result<Vec<EpisodeOf>, AgentError> {
    with_secondary(n, cfg, seed, |mut run| {
        (0..cfg.episodes)
            .map(|_| {
                run.episode().map(|r| EpisodeOf {
                    steps: r.steps,
                    made: r.replay_updates,
                })
            })
            .collect()
    })
}

#[derive(Debug, Clone, PartialEq)]
struct EpisodeOf {
    steps: u64,
    made: Vec<usize>,
}

fn secondary_output(n: usize, cfg: &AgentConfig, seed: u64) -> SecondaryOutput {
    with_secondary(n, cfg, seed, |run| run.run()).expect("run")
}

fn primary_output(n: usize, cfg: &AgentConfig, seed: u64) -> PrimaryOutput {
    let task = GoalTask::new(move |s: &usize| *s == n - 1, GoalRewards::NAVIGATION);
    let env = Corridor::new(n).expect("corridor").with_start(n / 2);
    let features = Tabular::new(n).expect("features");
    agents::primary::run(env, &features, &task, |s: &usize| *s, cfg, Seed::root(seed)).expect("run")
}

proptest! {
    // 24 cases by default (each case runs whole experiments); PROPTEST_CASES
    // (cargo xtask proptest) overrides.
    #![proptest_config(ProptestConfig::with_cases(
        std::env::var("PROPTEST_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(24)
    ))]

    /// Equal budgets: in every episode, a `SameAs(0)` learner makes exactly
    /// as many replay updates as the leader made, and `Updates(0)` none.
    #[test]
    fn prop_same_as_learners_match_the_leader_every_episode(
        n in 4usize..12, eps in 0.0f64..=1.0, seed in any::<u64>(),
    ) {
        let cfg = config(eps, 8, all_strategies());
        for e in secondary(n, &cfg, seed).expect("run") {
            prop_assert!(e.steps >= 1);
            prop_assert_eq!(e.made[1], e.made[0]);
            prop_assert_eq!(e.made[2], e.made[0]);
            prop_assert_eq!(e.made[3], 0);
        }
    }

    /// The behaviour follows the primary task only: which learners learn the
    /// secondary task changes nothing of the behaviour, and a learner that
    /// draws no replay randomness learns the same values whoever else is
    /// there.
    #[test]
    fn prop_secondary_learners_do_not_change_the_behaviour(
        n in 4usize..12, eps in 0.0f64..=1.0, seed in any::<u64>(),
    ) {
        let all = secondary_output(n, &config(eps, 6, all_strategies()), seed);
        let alone = secondary_output(n, &config(eps, 6, vec![all_strategies().swap_remove(3)]), seed);
        prop_assert_eq!(all.steps, alone.steps);
        prop_assert_eq!(all.secondary_hits, alone.secondary_hits);
        prop_assert_eq!(&all.returns[3], &alone.returns[0]);
    }

    /// Common random numbers: in the primary-task experiment each agent has
    /// its own streams with the same seeds, so an agent without a budget
    /// leader learns the same whatever agents run beside it.
    #[test]
    fn prop_primary_agents_are_independent_of_their_neighbours(
        n in 4usize..12, eps in 0.0f64..=1.0, seed in any::<u64>(),
    ) {
        let all = primary_output(n, &config(eps, 6, all_strategies()), seed);
        let alone = primary_output(n, &config(eps, 6, vec![all_strategies().swap_remove(3)]), seed);
        prop_assert_eq!(&all.returns[3], &alone.returns[0]);
        prop_assert_eq!(all.steps[3], alone.steps[0]);
        prop_assert_eq!(all.updates[1], all.updates[0]);
        prop_assert_eq!(all.updates[3], 0);
    }

    /// Same configuration and seed, same bits.
    #[test]
    fn prop_runs_are_deterministic(n in 4usize..10, eps in 0.0f64..=1.0, seed in any::<u64>()) {
        let cfg = config(eps, 5, all_strategies());
        prop_assert_eq!(secondary_output(n, &cfg, seed), secondary_output(n, &cfg, seed));
        prop_assert_eq!(primary_output(n, &cfg, seed), primary_output(n, &cfg, seed));
    }
}

#[test]
fn a_run_without_replay_learners_is_a_config_error() {
    let cfg = config(0.1, 3, vec![]);
    let features = Tabular::new(5).unwrap();
    let task = GoalTask::new(|s: &usize| *s == 4, GoalRewards::NAVIGATION);
    let err = agents::primary::run(
        Corridor::new(5).unwrap(),
        &features,
        &task,
        |s: &usize| *s,
        &cfg,
        Seed::root(1),
    )
    .unwrap_err();
    assert!(matches!(err, AgentError::Config(_)), "{err}");
    let mut bad = config(0.1, 3, all_strategies());
    bad.replay[0].budget = BudgetRule::SameAs(2);
    assert!(matches!(
        secondary(5, &bad, 1).unwrap_err(),
        AgentError::Config(agents::ConfigError::BudgetLeader { .. })
    ));
}

#[test]
fn learning_with_transition_sequences_reaches_the_secondary_goal() {
    // A behaviour that mostly walks right still passes the left end early
    // on; the replayed sequences should teach T's greedy policy to go left.
    let cfg = config(0.5, 40, all_strategies());
    let out = secondary_output(7, &cfg, 3);
    let last = |i: usize| *out.returns[i].last().unwrap();
    assert!(out.secondary_hits > 0);
    assert!(last(0) > last(3), "TS {} vs none {}", last(0), last(3));
}
