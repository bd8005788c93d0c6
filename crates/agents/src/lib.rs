//! # agents
//!
//! The experiment agents of *Towards Experience-Efficient Reinforcement
//! Learning*, built from `rl-core`, `replay` and `cluster` and generic over
//! `rl-core` environments and tasks, so that a user who depends on the
//! crates can run, vary and extend the thesis's experiments without the
//! reproduction harness.
//!
//! - [`config`]: [`AgentConfig`], one serialisable configuration that
//!   carries every hyperparameter (alpha, gamma, traces and the Watkins
//!   cut, epsilon, initial values, step limits, evaluation, replay
//!   strategies with their sizes and budgets, Algorithm 1 and 2's
//!   settings), checked once into a [`CheckedConfig`];
//! - [`behaviour`]: an agent's random [`Streams`] and one epsilon-greedy
//!   step ([`Actor`]);
//! - [`replay_learner`]: a value function with a replay strategy behind
//!   `Box<dyn Replay>`, and the equal-budget rule;
//! - [`secondary`]: the ch. 4 secondary-task experiment (Fig. 4.4, 4.7,
//!   4.8): many replay learners of one off-policy task from one behaviour;
//! - [`primary`]: the ch. 4 primary-task experiment (Fig. 4.5): one agent
//!   per strategy, in lockstep;
//! - [`discovery`]: the Algorithm 2 run (ch. 3) with divergence as a typed
//!   outcome, and the first-episode measure of learned priors (Fig. 3.6);
//! - [`baldwin`]: evolved priors for a learner (ch. 6, beyond the thesis):
//!   genotypes of `evolve` as innate action biases, lifetime learning
//!   success as the replication rule;
//! - [`transfer`]: the ch. 5 transfer learners: SOM-advised exploration
//!   (Algorithm 7), its epsilon-greedy comparison and the PPR baseline
//!   (PRQ-learning with pi-reuse), with one checked `TransferConfig`;
//! - [`stats`]: the statistics the reports use.
//!
//! One experiment cell in a few lines: transition-sequence replay against
//! uniform replay at equal budgets on a corridor's secondary task.
//!
//! ```
//! use agents::secondary::{SecondaryRun, TwoTasks};
//! use agents::{AgentConfig, BudgetRule, EvalSchedule, LearnerConfig, ReplayConfig, ReplayLearnerConfig};
//! use replay::ReplayOrder;
//! use rl_core::prelude::*;
//!
//! let mut cfg = AgentConfig::new(LearnerConfig::q_learning(0.3, 0.9), 0.5, 30, 100);
//! cfg.eval.schedule = EvalSchedule::Every(10);
//! cfg.replay = vec![
//!     ReplayLearnerConfig { name: "sequences".into(), strategy: ReplayConfig::sequences(100, 100, 10, ReplayOrder::Forward), budget: BudgetRule::Exhaust },
//!     ReplayLearnerConfig { name: "uniform".into(), strategy: ReplayConfig::uniform(1000), budget: BudgetRule::SameAs(0) },
//! ];
//! let (b, t) = (
//!     GoalTask::new(|s: &usize| *s == 7, GoalRewards::NAVIGATION),
//!     GoalTask::new(|s: &usize| *s == 0, GoalRewards::NAVIGATION),
//! );
//! let setup = TwoTasks { features: &Tabular::new(8)?, primary: &b, secondary: &t, replay_state: |s: &usize| *s };
//! let out = SecondaryRun::new(Corridor::new(8)?.with_start(4), setup, &cfg, Seed::root(1))?.run()?;
//! assert_eq!(out.returns.len(), 2);
//! assert_eq!(out.updates[0], out.updates[1]);
//! # Ok::<(), agents::AgentError>(())
//! ```

pub mod baldwin;
pub mod behaviour;
pub mod config;
pub mod discovery;
pub mod error;
pub mod primary;
pub mod replay_learner;
pub mod secondary;
pub mod stats;
pub mod transfer;

pub use baldwin::{BaldwinError, LearningSuccess, Lifetime, PriorCode};
pub use behaviour::{Acted, Actor, Streams};
pub use config::{
    AgentConfig, BudgetRule, CheckedConfig, DiscoveryConfig, DiscoveryStarts, EvalConfig,
    EvalSchedule, InitialWeights, LearnerConfig, ReplayConfig, ReplayLearnerConfig, StepReplay,
    TraceRule,
};
pub use error::{AgentError, ConfigError, Result};
pub use replay_learner::ReplayLearner;
