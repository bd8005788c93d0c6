//! One configuration type that carries every hyperparameter of an
//! experiment agent, and its checked form.
//!
//! [`AgentConfig`] is plain data (serde), so a reproduction cell's
//! configuration *is* the agent's configuration: a cache keyed by it can
//! never mix results computed under different settings. It is checked once,
//! in linfa's `Params -> checked params` style, by [`AgentConfig::check`],
//! which returns a [`CheckedConfig`] holding the `rl-core` objects built
//! from it; a bad value is a typed [`ConfigError`], never a panic or a
//! clamp.

use std::hash::Hash;

use cluster::adaptive::ClusterParams;
use cluster::discovery::{DiscoveryParams, GoalRule};
use replay::{
    ExactState, HighReward, NoReplay, PrioritizedParams, PrioritizedReplay, Replay, ReplayOrder,
    TransitionSequenceParams, TransitionSequenceReplay, UniformReplay,
};
use rl_core::eval::EvalParams;
use rl_core::learner::{QLambdaParams, QLearning, StepScaling};
use rl_core::policy::EpsilonGreedy;
use rl_core::task::GoalRewards;
use rl_core::value::LinearQ;
use serde::{Deserialize, Serialize};

use crate::error::ConfigError;

/// Every hyperparameter of an experiment agent.
///
/// ```
/// use agents::{AgentConfig, LearnerConfig};
///
/// let mut cfg = AgentConfig::new(LearnerConfig::q_learning(0.3, 0.9), 0.1, 100, 1000);
/// assert!(cfg.check().is_ok());
/// cfg.learner.alpha = 1.5; // a step size must lie in (0, 1]
/// assert!(cfg.check().is_err());
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AgentConfig {
    /// The learning rule and its step size, discount, traces and initial
    /// values.
    pub learner: LearnerConfig,
    /// Exploration rate of the epsilon-greedy behaviour policy (on the
    /// behaviour's own task).
    pub epsilon: f64,
    /// Learning episodes.
    pub episodes: u32,
    /// Step limit of an episode (the thesis gives none: a `TimeLimit`
    /// truncates, so values still bootstrap from the last state).
    pub max_steps: u32,
    /// Resets tried to find a start state that is not a goal of the
    /// behaviour's task.
    pub start_attempts: u32,
    /// Evaluation (eq. 3.6).
    pub eval: EvalConfig,
    /// The replay learners, in output order (ch. 4); empty for agents that
    /// do not replay.
    pub replay: Vec<ReplayLearnerConfig>,
    /// Algorithm 1 and 2's settings (ch. 3); `None` for agents that do not
    /// discover tasks.
    pub discovery: Option<DiscoveryConfig>,
}

/// The learning rule of every value function of an agent.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LearnerConfig {
    /// Step size alpha, in (0, 1].
    pub alpha: f64,
    /// Discount gamma, in [0, 1].
    pub gamma: f64,
    /// One-step Q-learning or Q(lambda) with replacing traces.
    pub traces: TraceRule,
    /// How alpha is shared among the active features (eq. 2.7).
    pub step_scaling: StepScaling,
    /// The value every weight starts at (Q of a state with `k` active
    /// features starts at `k` times this). The thesis's runs start at 0.
    pub initial_value: f64,
}

/// Eligibility traces of the learning rule.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum TraceRule {
    /// One-step Q-learning (eq. 2.4): the ch. 4 learners.
    None,
    /// Q(lambda) with replacing traces (eq. 2.5-2.8): the ch. 3 learners.
    Replacing {
        /// Trace decay lambda, in [0, 1].
        lambda: f64,
        /// Watkins's cut: traces are cleared after a non-greedy action.
        watkins: bool,
    },
}

/// When and how an agent's value functions are evaluated (eq. 3.6).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EvalConfig {
    /// Trials per evaluation (random non-goal starts).
    pub trials: u32,
    /// Greedy steps per trial.
    pub steps: u32,
    /// When to evaluate.
    pub schedule: EvalSchedule,
}

/// When to evaluate.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum EvalSchedule {
    /// After every `n`-th learning episode (1: every episode, as the thesis
    /// does; `G_e` is then the mean over the evaluated episodes).
    Every(u32),
    /// After these numbers of learning episodes (0: before any).
    At(Vec<u32>),
}

impl EvalSchedule {
    /// Whether to evaluate after `done` learning episodes.
    ///
    /// ```
    /// use agents::EvalSchedule;
    /// assert!(EvalSchedule::Every(5).due(10) && !EvalSchedule::Every(5).due(9));
    /// assert!(!EvalSchedule::Every(5).due(0));
    /// assert!(EvalSchedule::At(vec![0, 3]).due(0));
    /// ```
    pub fn due(&self, done: u32) -> bool {
        match self {
            EvalSchedule::Every(n) => done > 0 && done % (*n).max(1) == 0,
            EvalSchedule::At(at) => at.contains(&done),
        }
    }
}

/// One replay learner of a ch. 4 experiment: a value function of its own,
/// a replay strategy and the budget it replays with at each episode end.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ReplayLearnerConfig {
    /// The name the reports use.
    pub name: String,
    /// The strategy.
    pub strategy: ReplayConfig,
    /// Its budget at each episode end.
    pub budget: BudgetRule,
}

impl ReplayLearnerConfig {
    /// Transition-sequence replay with memory `(m_b, m_t, n_v)` replayed in
    /// `order`, exhausting its libraries at each episode end (Alg. 5).
    pub fn sequences(
        name: impl Into<String>,
        m_b: usize,
        m_t: usize,
        n_v: usize,
        order: ReplayOrder,
    ) -> Self {
        ReplayLearnerConfig {
            name: name.into(),
            strategy: ReplayConfig::sequences(m_b, m_t, n_v, order),
            budget: BudgetRule::Exhaust,
        }
    }

    /// The four strategies the thesis compares (Fig. 4.4, 4.5, 4.7), in
    /// this order: transition sequences with the default memory
    /// (`m_b = m_t = 1000`, `n_v = 50`, the budget leader), uniform and
    /// prioritized replay (exponent 1) over `capacity` transitions with the
    /// leader's budget, and no replay.
    ///
    /// ```
    /// use agents::{BudgetRule, ReplayLearnerConfig};
    /// let s = ReplayLearnerConfig::compared_strategies(100_000);
    /// let names: Vec<&str> = s.iter().map(|l| l.name.as_str()).collect();
    /// assert_eq!(names, ["transition sequences", "uniform", "prioritized", "none"]);
    /// assert_eq!(s[1].budget, BudgetRule::SameAs(0));
    /// ```
    pub fn compared_strategies(capacity: usize) -> Vec<Self> {
        vec![
            Self::sequences("transition sequences", 1000, 1000, 50, ReplayOrder::Forward),
            ReplayLearnerConfig {
                name: "uniform".into(),
                strategy: ReplayConfig::uniform(capacity),
                budget: BudgetRule::SameAs(0),
            },
            ReplayLearnerConfig {
                name: "prioritized".into(),
                strategy: ReplayConfig::prioritized(capacity),
                budget: BudgetRule::SameAs(0),
            },
            ReplayLearnerConfig {
                name: "none".into(),
                strategy: ReplayConfig::None,
                budget: BudgetRule::Updates(0),
            },
        ]
    }
}

/// A replay strategy and its sizes.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum ReplayConfig {
    /// No replay (Q-learning alone).
    None,
    /// A ring buffer sampled uniformly.
    Uniform {
        /// Transitions kept.
        capacity: usize,
        /// Transitions per replay batch.
        batch: usize,
    },
    /// Proportional prioritized replay (Schaul et al. 2016).
    Prioritized {
        /// Transitions kept.
        capacity: usize,
        /// Transitions per replay batch.
        batch: usize,
        /// Prioritization exponent (the thesis: 1).
        exponent: f64,
        /// Importance-sampling exponent.
        beta: f64,
        /// Priority offset.
        eps: f64,
    },
    /// Transition sequences (Alg. 3-5).
    Sequences {
        /// Length of Theta_b, the behaviour window intersected (Alg. 4).
        m_b: usize,
        /// Maximum length of a Theta_t (Alg. 3).
        m_t: usize,
        /// Maximum size of L_v.
        n_v: usize,
        /// Size of the library L (`>= n_v`).
        l: usize,
        /// Library exclusivity tau.
        tau: f64,
        /// A reward at least this high starts a sequence.
        high_reward: f64,
        /// The order transitions are replayed in within a sequence.
        order: ReplayOrder,
    },
}

impl ReplayConfig {
    /// Batch size of [`ReplayConfig::uniform`] (the thesis gives none; the
    /// common 32).
    pub const UNIFORM_BATCH: usize = 32;

    /// Uniform replay with batches of [`Self::UNIFORM_BATCH`].
    pub fn uniform(capacity: usize) -> Self {
        ReplayConfig::Uniform {
            capacity,
            batch: Self::UNIFORM_BATCH,
        }
    }

    /// Prioritized replay with the thesis's exponent 1 and the replay
    /// crate's defaults (beta 0.4, eps 1e-6, batches of 32).
    pub fn prioritized(capacity: usize) -> Self {
        ReplayConfig::Prioritized {
            capacity,
            batch: PrioritizedParams::DEFAULT_BATCH,
            exponent: PrioritizedParams::THESIS_ALPHA,
            beta: PrioritizedParams::DEFAULT_BETA,
            eps: PrioritizedParams::DEFAULT_EPS,
        }
    }

    /// Transition sequences with memory `(m_b, m_t, n_v)`, `l = n_v`, tau 1,
    /// high reward 100 (the thesis's goal reward), replayed in `order`.
    pub fn sequences(m_b: usize, m_t: usize, n_v: usize, order: ReplayOrder) -> Self {
        ReplayConfig::Sequences {
            m_b,
            m_t,
            n_v,
            l: n_v,
            tau: 1.0,
            high_reward: 100.0,
            order,
        }
    }

    /// Builds the strategy over replay states of type `K`, intersected
    /// exactly (Alg. 4 on tabular states).
    pub fn build<K>(&self) -> Result<Box<dyn Replay<K>>, replay::ReplayError>
    where
        K: Clone + Eq + Hash + 'static,
    {
        Ok(match *self {
            ReplayConfig::None => Box::new(NoReplay),
            ReplayConfig::Uniform { capacity, batch } => {
                Box::new(UniformReplay::new(capacity, batch)?)
            }
            ReplayConfig::Prioritized {
                capacity,
                batch,
                exponent,
                beta,
                eps,
            } => Box::new(PrioritizedReplay::new(
                PrioritizedParams::new(capacity)?
                    .batch_size(batch)?
                    .alpha(exponent)?
                    .beta(beta)?
                    .eps(eps)?,
            )?),
            ReplayConfig::Sequences {
                m_b,
                m_t,
                n_v,
                l,
                tau,
                high_reward,
                order,
            } => Box::new(TransitionSequenceReplay::new(
                TransitionSequenceParams::new(m_b, m_t, n_v)?
                    .l(l)?
                    .tau(tau)?
                    .high_reward(HighReward::AtLeast(high_reward))?
                    .order(order),
                ExactState,
            )?),
        })
    }
}

/// How many updates a replay learner may make at an episode end.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum BudgetRule {
    /// Everything the strategy offers once (transition sequences, Alg. 5).
    Exhaust,
    /// A fixed number of updates (0: no replay).
    Updates(usize),
    /// As many updates as the learner with this (earlier) index made at the
    /// same episode end: the thesis's equal replay budgets (Fig. 4.4, 4.7).
    SameAs(usize),
}

/// Algorithm 1 and 2's settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DiscoveryConfig {
    /// Algorithm 1's tolerance n.
    pub tolerance: f64,
    /// Algorithm 1's seed variance.
    pub seed_variance: f64,
    /// Rewards of every task (goal, bump, step).
    pub rewards: GoalRewards,
    /// When an observation reaches an auxiliary goal.
    pub goal_rule: GoalRule,
    /// Learn at most this many auxiliary tasks; `None`: all.
    pub max_auxiliary: Option<usize>,
}

impl LearnerConfig {
    /// One-step Q-learning with `alpha` and `gamma`, alpha per feature, zero
    /// initial values.
    pub fn q_learning(alpha: f64, gamma: f64) -> Self {
        LearnerConfig {
            alpha,
            gamma,
            traces: TraceRule::None,
            step_scaling: StepScaling::PerFeature,
            initial_value: 0.0,
        }
    }

    /// Q(lambda) with replacing traces, alpha shared by the active features
    /// (the ch. 3 sensor world activates several), zero initial values.
    pub fn q_lambda(alpha: f64, gamma: f64, lambda: f64, watkins: bool) -> Self {
        LearnerConfig {
            alpha,
            gamma,
            traces: TraceRule::Replacing { lambda, watkins },
            step_scaling: StepScaling::ByActiveCount,
            initial_value: 0.0,
        }
    }
}

impl AgentConfig {
    /// An agent with `learner`, exploration `epsilon`, `episodes` episodes
    /// of at most `max_steps` steps, 10,000 start attempts, evaluation by
    /// the thesis's 100 trials x 100 greedy steps after every episode, no
    /// replay learners and no discovery.
    pub fn new(learner: LearnerConfig, epsilon: f64, episodes: u32, max_steps: u32) -> Self {
        AgentConfig {
            learner,
            epsilon,
            episodes,
            max_steps,
            start_attempts: 10_000,
            eval: EvalConfig {
                trials: 100,
                steps: 100,
                schedule: EvalSchedule::Every(1),
            },
            replay: Vec::new(),
            discovery: None,
        }
    }

    /// Checks every value and builds the `rl-core` objects.
    pub fn check(&self) -> Result<CheckedConfig, ConfigError> {
        let l = &self.learner;
        let q_learning = QLearning::new(l.alpha, l.gamma)
            .map_err(param)?
            .step_scaling(l.step_scaling);
        let q_lambda = match l.traces {
            TraceRule::None => None,
            TraceRule::Replacing { lambda, watkins } => Some(
                QLambdaParams::new(l.alpha, l.gamma, lambda)?
                    .watkins(watkins)
                    .step_scaling(l.step_scaling),
            ),
        };
        if !l.initial_value.is_finite() {
            return Err(ConfigError::Param(rl_core::ParamError::OutOfRange {
                name: "initial value",
                range: "finite",
                value: l.initial_value,
            }));
        }
        let behaviour = EpsilonGreedy::new(self.epsilon).map_err(param)?;
        rl_core::params::nonzero("episodes", self.episodes as usize)?;
        rl_core::params::nonzero("max_steps", self.max_steps as usize)?;
        rl_core::params::nonzero("start_attempts", self.start_attempts as usize)?;
        let eval =
            EvalParams::new(self.eval.trials as usize, self.eval.steps as usize).map_err(param)?;
        for (i, r) in self.replay.iter().enumerate() {
            if let BudgetRule::SameAs(leader) = r.budget
                && leader >= i
            {
                return Err(ConfigError::BudgetLeader {
                    learner: r.name.clone(),
                    leader,
                });
            }
            r.strategy
                .build::<usize>()
                .map_err(|e| ConfigError::Replay {
                    learner: r.name.clone(),
                    message: e.to_string(),
                })?;
        }
        let discovery = match (&self.discovery, q_lambda) {
            (None, _) => None,
            (Some(d), Some(learning)) => Some(DiscoveryParams {
                clustering: ClusterParams::new(d.tolerance, d.seed_variance).map_err(|e| {
                    ConfigError::Inconsistent(format!("Algorithm 1's parameters: {e}"))
                })?,
                learning,
                rewards: d.rewards,
                goal_rule: d.goal_rule,
                max_auxiliary: d.max_auxiliary,
            }),
            (Some(_), None) => {
                return Err(ConfigError::Inconsistent(
                    "Algorithm 2 learns with Q(lambda): set learner.traces to Replacing".into(),
                ));
            }
        };
        Ok(CheckedConfig {
            config: self.clone(),
            q_learning,
            q_lambda,
            behaviour,
            eval,
            discovery,
        })
    }
}

/// Turns an `rl-core` error from a constructor into a parameter error.
fn param(e: rl_core::RlError) -> ConfigError {
    match e {
        rl_core::RlError::Param(p) => ConfigError::Param(p),
        other => ConfigError::Inconsistent(other.to_string()),
    }
}

/// An [`AgentConfig`] whose every value was checked, with the objects built
/// from it.
#[derive(Debug, Clone)]
pub struct CheckedConfig {
    config: AgentConfig,
    q_learning: QLearning,
    q_lambda: Option<QLambdaParams>,
    behaviour: EpsilonGreedy,
    eval: EvalParams,
    discovery: Option<DiscoveryParams>,
}

impl CheckedConfig {
    /// The configuration checked.
    pub fn config(&self) -> &AgentConfig {
        &self.config
    }

    /// One-step Q-learning with the configured alpha, gamma and scaling.
    pub fn q_learning(&self) -> &QLearning {
        &self.q_learning
    }

    /// Q(lambda)'s parameters, if the rule has traces.
    pub fn q_lambda(&self) -> Option<&QLambdaParams> {
        self.q_lambda.as_ref()
    }

    /// The epsilon-greedy behaviour policy.
    pub fn behaviour(&self) -> &EpsilonGreedy {
        &self.behaviour
    }

    /// Evaluation parameters (eq. 3.6).
    pub fn eval(&self) -> EvalParams {
        self.eval
    }

    /// Algorithm 2's parameters, if configured.
    pub fn discovery(&self) -> Option<&DiscoveryParams> {
        self.discovery.as_ref()
    }

    /// Start attempts as a count.
    pub fn start_attempts(&self) -> usize {
        self.config.start_attempts as usize
    }

    /// A value function with every weight at the configured initial value.
    pub fn initial_values(
        &self,
        num_actions: usize,
        dim: usize,
    ) -> Result<LinearQ, rl_core::RlError> {
        let mut q = LinearQ::zeros(num_actions, dim)?;
        let v = self.config.learner.initial_value;
        if v != 0.0 {
            q.weights_mut().fill(v);
        }
        Ok(q)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ch4() -> AgentConfig {
        let mut c = AgentConfig::new(LearnerConfig::q_learning(0.3, 0.9), 0.1, 10, 100);
        c.replay = vec![
            ReplayLearnerConfig {
                name: "ts".into(),
                strategy: ReplayConfig::sequences(10, 10, 5, ReplayOrder::Forward),
                budget: BudgetRule::Exhaust,
            },
            ReplayLearnerConfig {
                name: "uniform".into(),
                strategy: ReplayConfig::uniform(100),
                budget: BudgetRule::SameAs(0),
            },
        ];
        c
    }

    #[test]
    fn valid_configs_check_and_bad_values_are_typed_errors() {
        assert!(ch4().check().is_ok());
        type Change = Box<dyn Fn(&mut AgentConfig)>;
        let bad: Vec<Change> = vec![
            Box::new(|c| c.learner.alpha = 0.0),
            Box::new(|c| c.learner.gamma = f64::NAN),
            Box::new(|c| c.learner.initial_value = f64::INFINITY),
            Box::new(|c| c.epsilon = 1.5),
            Box::new(|c| c.episodes = 0),
            Box::new(|c| c.max_steps = 0),
            Box::new(|c| c.eval.trials = 0),
            Box::new(|c| c.replay[1].budget = BudgetRule::SameAs(1)),
            Box::new(|c| c.replay[1].strategy = ReplayConfig::uniform(0)),
            Box::new(|c| {
                c.discovery = Some(DiscoveryConfig {
                    tolerance: 1.0,
                    seed_variance: 0.1,
                    rewards: GoalRewards::NAVIGATION,
                    goal_rule: GoalRule::RoundedCentroid,
                    max_auxiliary: None,
                })
            }),
        ];
        for (i, f) in bad.iter().enumerate() {
            let mut c = ch4();
            f(&mut c);
            assert!(c.check().is_err(), "bad config {i} accepted");
        }
    }

    #[test]
    fn initial_values_fill_every_weight() {
        let mut c = ch4();
        c.learner.initial_value = 2.5;
        let q = c.check().unwrap().initial_values(2, 3).unwrap();
        assert!(q.weights().iter().all(|&w| w == 2.5));
    }

    #[test]
    fn configs_round_trip_through_json() {
        let c = ch4();
        let back: AgentConfig = serde_json::from_str(&serde_json::to_string(&c).unwrap()).unwrap();
        assert_eq!(back, c);
    }
}
