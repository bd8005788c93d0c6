//! The ch. 4 worlds bound to the `agents` crate's experiments: which world,
//! which tasks, which learners, and the thesis's learning parameters. The
//! agent loops themselves live in `agents::secondary` (F4.4, F4.7, F4.8)
//! and `agents::primary` (F4.5).

use agents::primary::PrimaryOutput;
use agents::secondary::{SecondaryOutput, SecondaryRun, TwoTasks};
use agents::{AgentConfig, AgentError, LearnerConfig, ReplayConfig, ReplayLearnerConfig};
use evobot_sim::mountain_car::MountainCarVariant;
use evobot_sim::nav_grid::{Cell, CellGoal, NavFeatures, NavGrid, NavWorldConfig};
use replay::ReplayOrder;
use rl_core::prelude::*;
use serde::{Deserialize, Serialize};

/// A transition-sequence setting (m_b, m_t, n_v) of Table 4.1.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Memory {
    /// Length of Theta_b.
    pub m_b: usize,
    /// Length of Theta_t.
    pub m_t: usize,
    /// Size of L_v.
    pub n_v: usize,
}

/// The thesis's default memory parameters.
pub const DEFAULT_MEMORY: Memory = Memory {
    m_b: 1000,
    m_t: 1000,
    n_v: 50,
};

/// The ch. 4 learning rule: one-step Q-learning, alpha 0.3, gamma 0.9
/// (section 4.4.1), zero initial values.
pub fn learner() -> LearnerConfig {
    LearnerConfig::q_learning(0.3, 0.9)
}

/// Transition-sequence replay with memory `m`, replayed in `order`,
/// exhausting its libraries at each episode end (Alg. 5).
pub fn sequences(name: impl Into<String>, m: Memory, order: ReplayOrder) -> ReplayLearnerConfig {
    ReplayLearnerConfig::sequences(name, m.m_b, m.m_t, m.n_v, order)
}

/// The four strategies of Fig. 4.4, 4.5 and 4.7
/// ([`ReplayLearnerConfig::compared_strategies`]): the default transition
/// sequences lead the budget; uniform and prioritized replay over
/// `capacity` transitions follow it; no replay.
pub fn compared_strategies(capacity: usize) -> Vec<ReplayLearnerConfig> {
    ReplayLearnerConfig::compared_strategies(capacity)
}

/// The learners of a secondary-task run: [`compared_strategies`], one
/// transition-sequence learner per extra memory setting (Table 4.1), and,
/// if `backward`, one that replays the default libraries last transition
/// first. Not the thesis's order: Alg. 5 replays each sequence first to
/// last; last-to-first moves the goal reward back the whole sequence in one
/// pass, which separates the effect of the order from that of the data.
pub fn secondary_learners(
    capacity: usize,
    extra: &[Memory],
    backward: bool,
) -> Vec<ReplayLearnerConfig> {
    let mut learners = compared_strategies(capacity);
    for m in extra {
        learners.push(sequences(
            format!("TS mb={} mt={} nv={}", m.m_b, m.m_t, m.n_v),
            *m,
            ReplayOrder::Forward,
        ));
    }
    if backward {
        learners.push(sequences(
            "TS, sequences replayed last transition first",
            DEFAULT_MEMORY,
            ReplayOrder::Backward,
        ));
    }
    learners
}

/// Which ch. 4 world a run uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum World {
    /// The navigation grid of Fig. 4.3.
    Navigation,
    /// The mountain car variant of Fig. 4.6.
    MountainCar,
}

/// The replay state of the navigation grid: the cell's index.
pub type NavIndex<'a> = Box<dyn Fn(&Cell) -> usize + 'a>;

/// A secondary-task run in the navigation world (tasks B and T of
/// Fig. 4.3), handed to `f` (F4.8 times its episodes one by one).
pub fn with_navigation_run<R>(
    config: &AgentConfig,
    seed: Seed,
    f: impl FnOnce(
        SecondaryRun<'_, NavGrid, NavFeatures, CellGoal, CellGoal, NavIndex<'_>, usize>,
    ) -> Result<R, AgentError>,
) -> Result<R, AgentError> {
    let env = NavGrid::thesis();
    let layout = env.layout().clone();
    let features = NavFeatures::new(&layout);
    let (b, t) = (layout.primary_task(), layout.secondary_task());
    let index: NavIndex<'_> = Box::new(|c: &Cell| layout.index(*c));
    let setup = TwoTasks {
        features: &features,
        primary: &b,
        secondary: &t,
        replay_state: index,
    };
    f(SecondaryRun::new(env, setup, config, seed)?)
}

/// A secondary-task run in the navigation world configured by `world`,
/// handed to `f` (F4.8-author times its episodes one by one).
pub fn with_navigation_world_run<R>(
    world: &NavWorldConfig,
    config: &AgentConfig,
    seed: Seed,
    f: impl FnOnce(
        SecondaryRun<'_, NavGrid, NavFeatures, CellGoal, CellGoal, NavIndex<'_>, usize>,
    ) -> Result<R, AgentError>,
) -> Result<R, AgentError> {
    let (env, eval_env, b, t) = world.build();
    let layout = env.layout().clone();
    let features = NavFeatures::new(&layout);
    let index: NavIndex<'_> = Box::new(|c: &Cell| layout.index(*c));
    let setup = TwoTasks {
        features: &features,
        primary: &b,
        secondary: &t,
        replay_state: index,
    };
    f(SecondaryRun::new(env, setup, config, seed)?.with_evaluation_world(eval_env))
}

/// Runs one secondary-task run from `seed` in the navigation world
/// configured by `world` (learning and evaluation worlds, goal radius), the
/// author's reading or an ablation of it.
pub fn run_secondary_in(
    world: &NavWorldConfig,
    config: &AgentConfig,
    seed: Seed,
) -> Result<SecondaryOutput, AgentError> {
    with_navigation_world_run(world, config, seed, |run| run.run())
}

/// Runs one secondary-task run from `seed` in `world`.
pub fn run_secondary(
    world: World,
    config: &AgentConfig,
    seed: Seed,
) -> Result<SecondaryOutput, AgentError> {
    match world {
        World::Navigation => with_navigation_run(config, seed, |run| run.run()),
        World::MountainCar => {
            let env = MountainCarVariant::thesis();
            let features = env.features();
            let (b, t) = (env.point_b_task(), env.point_t_task());
            // The one active tabular feature names the cell.
            let index = |s: &evobot_sim::mountain_car::CarState| {
                features
                    .features(s)
                    .map_or(usize::MAX, |x| x.indices()[0] as usize)
            };
            let setup = TwoTasks {
                features: &features,
                primary: &b,
                secondary: &t,
                replay_state: index,
            };
            SecondaryRun::new(env, setup, config, seed)?.run()
        }
    }
}

/// Runs one primary-task run (Fig. 4.5) in the navigation world.
pub fn run_primary(config: &AgentConfig, seed: Seed) -> Result<PrimaryOutput, AgentError> {
    let env = NavGrid::thesis();
    let layout = env.layout().clone();
    let features = NavFeatures::new(&layout);
    let task = layout.primary_task();
    agents::primary::run(
        env,
        &features,
        &task,
        |c: &Cell| layout.index(*c),
        config,
        seed,
    )
}

/// Runs one primary-task run (Fig. 4.5) from `seed` in the navigation
/// world configured by `world` (its learning and evaluation worlds and task
/// B with its goal radius): the author's reading.
pub fn run_primary_in(
    world: &NavWorldConfig,
    config: &AgentConfig,
    seed: Seed,
) -> Result<PrimaryOutput, AgentError> {
    let (env, eval_env, b, _) = world.build();
    let layout = env.layout().clone();
    let features = NavFeatures::new(&layout);
    agents::primary::run_with_evaluation(
        env,
        eval_env,
        &features,
        &b,
        |c: &Cell| layout.index(*c),
        config,
        seed,
    )
}

/// The `n` of an `Every(n)` evaluation schedule (1 otherwise), for the
/// reports' text.
pub fn eval_every(config: &AgentConfig) -> u32 {
    match config.eval.schedule {
        agents::EvalSchedule::Every(n) => n,
        agents::EvalSchedule::At(_) => 1,
    }
}

/// The capacity of the first uniform buffer among the learners (0 if none),
/// for the reports' text.
pub fn buffer_capacity(config: &AgentConfig) -> usize {
    config
        .replay
        .iter()
        .find_map(|l| match l.strategy {
            ReplayConfig::Uniform { capacity, .. } => Some(capacity),
            _ => None,
        })
        .unwrap_or(0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_compared_sequences_learner_has_the_default_memory() {
        let s = compared_strategies(10);
        assert_eq!(
            s[0].strategy,
            sequences("", DEFAULT_MEMORY, ReplayOrder::Forward).strategy
        );
    }
}
