//! The ch. 4 primary-task experiment (Fig. 4.5): each replay strategy
//! drives an agent of its own (its own greedy values decide its behaviour,
//! so the agents' experience differs). The agents run in lockstep, episode
//! by episode, so that a learner with a [`BudgetRule::SameAs`] rule gets as
//! many updates in each episode as its leader made in that episode.
//!
//! [`BudgetRule::SameAs`]: crate::BudgetRule::SameAs

use std::hash::Hash;

use rl_core::env::Environment;
use rl_core::eval::{average_return, non_goal_start};
use rl_core::features::FeatureMap;
use rl_core::seed::Seed;
use rl_core::task::{Task, behaviour_status, task_status};
use rl_core::time_limit::TimeLimit;
use serde::{Deserialize, Serialize};

use crate::behaviour::{Actor, Streams};
use crate::config::AgentConfig;
use crate::error::{ConfigError, Result};
use crate::replay_learner::{ReplayLearner, budget_for};

/// What one run measured.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PrimaryOutput {
    /// `returns[agent][k]`: the task's g_k (eq. 3.6) at the k-th
    /// evaluation.
    pub returns: Vec<Vec<f64>>,
    /// Replay updates per agent, in total.
    pub updates: Vec<u64>,
    /// Behaviour steps per agent, in total.
    pub steps: Vec<u64>,
}

/// One agent: its learner, its own world and random streams.
struct Agent<E, K> {
    learner: ReplayLearner<K>,
    world: TimeLimit<E>,
    streams: Streams,
    steps: u64,
}

/// Runs `config` on `task` in `env`: one agent per entry of
/// `config.replay`, each acting epsilon-greedily on its own values.
///
/// Common random numbers: every agent's world, policy and replay streams
/// have the same seeds (`seed/env`, `seed/policy`, `seed/replay`), so the
/// agents differ only by what they do with them; the evaluation after
/// episode `k` (0-based) draws from `seed/eval/k` for every agent.
///
/// ```
/// use agents::{AgentConfig, BudgetRule, EvalSchedule, LearnerConfig, ReplayConfig, ReplayLearnerConfig};
/// use replay::ReplayOrder;
/// use rl_core::prelude::*;
///
/// let mut cfg = AgentConfig::new(LearnerConfig::q_learning(0.3, 0.9), 0.1, 20, 50);
/// cfg.eval.trials = 5;
/// cfg.eval.steps = 10;
/// cfg.eval.schedule = EvalSchedule::Every(10);
/// cfg.replay = vec![
///     ReplayLearnerConfig { name: "sequences".into(), strategy: ReplayConfig::sequences(100, 100, 10, ReplayOrder::Forward), budget: BudgetRule::Exhaust },
///     ReplayLearnerConfig { name: "uniform".into(), strategy: ReplayConfig::uniform(1000), budget: BudgetRule::SameAs(0) },
/// ];
/// let task = GoalTask::new(|s: &usize| *s == 5, GoalRewards::NAVIGATION);
/// let out = agents::primary::run(Corridor::new(6)?, &Tabular::new(6)?, &task, |s: &usize| *s, &cfg, Seed::root(1))?;
/// assert_eq!(out.returns[0].len(), 2);
/// assert_eq!(out.updates[0], out.updates[1]); // equal budgets
/// # Ok::<(), agents::AgentError>(())
/// ```
pub fn run<E, F, P, I, K>(
    env: E,
    features: &F,
    task: &P,
    replay_state: I,
    config: &AgentConfig,
    seed: Seed,
) -> Result<PrimaryOutput>
where
    E: Environment + Clone,
    F: FeatureMap<E::State>,
    P: Task<E::State>,
    I: Fn(&E::State) -> K,
    K: Clone + Eq + Hash + 'static,
{
    let eval_env = env.clone();
    run_with_evaluation(env, eval_env, features, task, replay_state, config, seed)
}

/// [`run`], evaluating (eq. 3.6) in `eval_env` instead of a copy of the
/// learning world (the published code evaluates with passable walls from
/// any cell, `calcret.m`).
pub fn run_with_evaluation<E, F, P, I, K>(
    env: E,
    eval_env: E,
    features: &F,
    task: &P,
    replay_state: I,
    config: &AgentConfig,
    seed: Seed,
) -> Result<PrimaryOutput>
where
    E: Environment + Clone,
    F: FeatureMap<E::State>,
    P: Task<E::State>,
    I: Fn(&E::State) -> K,
    K: Clone + Eq + Hash + 'static,
{
    let checked = config.check()?;
    if config.replay.is_empty() {
        return Err(ConfigError::Inconsistent("no replay learners".into()).into());
    }
    let learner = *checked.q_learning();
    let eval = checked.eval();
    let actions = env.num_actions();
    let mut actor = Actor::new(*checked.behaviour(), actions);
    let mut agents = Vec::with_capacity(config.replay.len());
    let storage = seed.child("storage");
    for l in ReplayLearner::all_from_config(&checked, actions, features.dim(), storage)? {
        agents.push(Agent {
            learner: l,
            world: TimeLimit::new(env.clone(), config.max_steps as usize)?,
            streams: Streams::from_seed(seed),
            steps: 0,
        });
    }
    let mut returns = vec![Vec::with_capacity(config.episodes as usize); agents.len()];
    for episode in 0..config.episodes {
        let mut made = Vec::with_capacity(agents.len());
        for agent in agents.iter_mut() {
            let mut s = non_goal_start(
                &mut agent.world,
                task,
                checked.start_attempts(),
                &mut agent.streams.env,
            )?;
            loop {
                let acted = actor.act(
                    &mut agent.world,
                    features,
                    agent.learner.q(),
                    &s,
                    &mut agent.streams,
                )?;
                let reward = task.reward(&acted.transition(&s));
                let reached = task.is_goal(&acted.step.state);
                let status = goal_status(config.bootstrap_at_goal, reached, acted.step.status);
                let exp = acted.experience(reward, status);
                agent.learner.learn(
                    &learner,
                    &exp,
                    replay_state(&s),
                    replay_state(&acted.step.state),
                )?;
                agent
                    .learner
                    .after_step(&learner, &mut agent.streams.replay)?;
                agent.steps += 1;
                s = acted.step.state;
                if reached || status.is_done() {
                    break;
                }
            }
            let own = agent.learner.episode_step_updates();
            let budget = budget_for(agent.learner.budget_rule(), &made, own);
            made.push(
                own + agent
                    .learner
                    .end_episode(&learner, budget, &mut agent.streams.replay)?,
            );
        }
        if !config.eval.schedule.due(episode + 1) {
            continue;
        }
        for (i, agent) in agents.iter().enumerate() {
            let mut w = eval_env.clone();
            let mut rng = seed.child("eval").index(u64::from(episode)).rng();
            returns[i].push(average_return(
                &mut w,
                task,
                features,
                agent.learner.q(),
                eval,
                &mut rng,
            )?);
        }
    }
    Ok(PrimaryOutput {
        returns,
        updates: agents.iter().map(|a| a.learner.updates()).collect(),
        steps: agents.iter().map(|a| a.steps).collect(),
    })
}

/// A task's status after a step that `reached` (or not) its goal: terminal
/// at the goal (the thesis's reading), or, with `bootstrap_at_goal` (the
/// published ch. 4 code), a cut that still bootstraps.
pub(crate) fn goal_status(
    bootstrap_at_goal: bool,
    reached: bool,
    world: rl_core::env::EpisodeStatus,
) -> rl_core::env::EpisodeStatus {
    if bootstrap_at_goal {
        behaviour_status(reached, world)
    } else {
        task_status(reached, world)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{BudgetRule, ReplayConfig, ReplayLearnerConfig};
    use rl_core::prelude::*;

    fn cfg() -> AgentConfig {
        let mut cfg = AgentConfig::new(
            crate::config::LearnerConfig::q_learning(0.3, 0.9),
            0.3,
            8,
            40,
        );
        cfg.eval.trials = 4;
        cfg.eval.steps = 10;
        cfg.replay = vec![
            ReplayLearnerConfig::at_episode_end(
                "uniform",
                ReplayConfig::uniform(50),
                BudgetRule::Updates(20),
            ),
            ReplayLearnerConfig::at_episode_end("none", ReplayConfig::None, BudgetRule::Updates(0)),
        ];
        cfg
    }

    #[test]
    fn the_evaluation_world_changes_the_evaluation_only() {
        let task = GoalTask::new(|s: &usize| *s == 7, GoalRewards::NAVIGATION);
        let features = Tabular::new(8).expect("features");
        let env = Corridor::new(8).expect("corridor").with_start(4);
        let cfg = cfg();
        let seed = Seed::root(3);
        let plain = run(env.clone(), &features, &task, |s: &usize| *s, &cfg, seed).expect("run");
        let same = run_with_evaluation(
            env.clone(),
            env.clone(),
            &features,
            &task,
            |s: &usize| *s,
            &cfg,
            seed,
        )
        .expect("run");
        assert_eq!(plain, same);
        let other = Corridor::new(8).expect("corridor").with_start(0);
        let moved = run_with_evaluation(env, other, &features, &task, |s: &usize| *s, &cfg, seed)
            .expect("run");
        assert_eq!(moved.steps, plain.steps);
        assert_eq!(moved.updates, plain.updates);
        assert_eq!(moved.returns.len(), plain.returns.len());
    }
}
