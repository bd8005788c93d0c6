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

use cluster::adaptive::{ClusterParams, VarianceRule};
use cluster::discovery::{AuxiliaryLearning, DiscoveryParams, GoalRule};
use replay::{
    ExactState, HighReward, NoReplay, PrioritizedParams, PrioritizedReplay, RandomEvictionReplay,
    Replay, ReplayOrder, Sampling, StepSequenceParams, StepSequenceReplay,
    TransitionSequenceParams, TransitionSequenceReplay, UniformReplay,
};
use rl_core::eval::EvalParams;
use rl_core::learner::{QLambdaParams, QLearning, StepScaling};
use rl_core::params::Probability;
use rl_core::policy::EpsilonGreedy;
use rl_core::seed::Seed;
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
    /// Whether the tasks' values still bootstrap at their goals (the
    /// published ch. 4 code, `Q_learn.m` lines 34-49, never treats a goal
    /// as terminal: the behaviour episode still ends at B, but every update
    /// takes `gamma max Q(s')`). `false`, the thesis's reading: a goal is
    /// terminal for its task. Written only when `true`, so a thesis
    /// configuration serialises (and caches) as it always did.
    #[serde(default, skip_serializing_if = "is_false")]
    pub bootstrap_at_goal: bool,
}

fn is_false(b: &bool) -> bool {
    !*b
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

/// Replay after every behaviour step.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub enum StepReplay {
    /// None: replay at episode ends only (Alg. 5 as the thesis gives it).
    #[default]
    None,
    /// `tries` draws each replaying one transition with probability `p`
    /// (`Q_learn_ER.m` / `Q_learn_PER.m`, lines 55-64: 35 tries at 0.5).
    Bernoulli {
        /// Draws per step.
        tries: u32,
        /// Probability that a draw replays.
        p: f64,
    },
    /// Everything the strategy offers at this step (the published
    /// transition sequences, `Q_learn.m` lines 68-86).
    Exhaust,
}

impl StepReplay {
    /// The published uniform and prioritized replay's: 35 tries at 0.5.
    pub const PUBLISHED: StepReplay = StepReplay::Bernoulli { tries: 35, p: 0.5 };

    /// Whether this is [`StepReplay::None`].
    pub fn is_none(&self) -> bool {
        *self == StepReplay::None
    }

    /// The updates to make at this step, drawn from `rng` (`None`: the
    /// strategy's all; [`StepReplay::None`] gives `Some(0)`).
    pub fn draw(&self, rng: &mut rl_core::seed::RlRng) -> Option<usize> {
        use rand::RngExt;
        match *self {
            StepReplay::None => Some(0),
            StepReplay::Exhaust => None,
            StepReplay::Bernoulli { tries, p } => {
                Some((0..tries).filter(|_| rng.random_bool(p)).count())
            }
        }
    }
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

    /// A learner that replays at episode ends only.
    pub fn at_episode_end(
        name: impl Into<String>,
        strategy: ReplayConfig,
        budget: BudgetRule,
    ) -> Self {
        ReplayLearnerConfig {
            name: name.into(),
            strategy,
            budget,
        }
    }

    /// The four strategies as the author's published code runs them
    /// (`Q_learn.m`, `Q_learn_ER.m`, `Q_learn_PER.m`), in the order of
    /// [`compared_strategies`](Self::compared_strategies): transition
    /// sequences replayed after every step, last transition first
    /// ([`StepSequenceParams::published`]); uniform and fixed-priority
    /// replay from a buffer of 2001 transitions with random eviction
    /// (`ER_mem = 2000`, appended while the size is at most 2000), 35
    /// tries at 0.5 per step and a top-up to `top_up` updates per episode
    /// (19000 as published, line 87); no replay.
    ///
    /// ```
    /// use agents::{BudgetRule, ReplayLearnerConfig, StepReplay};
    /// let s = ReplayLearnerConfig::published_strategies(19_000);
    /// assert_eq!(s[1].budget, BudgetRule::TopUp(19_000));
    /// assert_eq!(s[0].strategy.per_step(), StepReplay::Exhaust);
    /// ```
    pub fn published_strategies(top_up: usize) -> Vec<Self> {
        let sampled = |name: &str, sampling| ReplayLearnerConfig {
            name: name.into(),
            strategy: ReplayConfig::RandomEviction {
                capacity: Self::PUBLISHED_BUFFER,
                sampling,
                per_step: StepReplay::PUBLISHED,
            },
            budget: BudgetRule::TopUp(top_up),
        };
        vec![
            ReplayLearnerConfig {
                name: "transition sequences".into(),
                strategy: ReplayConfig::StepSequences(StepSequenceParams::published()),
                budget: BudgetRule::Updates(0),
            },
            sampled("uniform", Sampling::Uniform),
            sampled("prioritized", Sampling::FixedPriority),
            Self::at_episode_end("none", ReplayConfig::None, BudgetRule::Updates(0)),
        ]
    }

    /// The published buffer's size: `ER_mem = 2000`, and a transition is
    /// appended while the buffer holds at most 2000 (`Q_learn_ER.m`,
    /// lines 5 and 45-50), so it holds 2001.
    pub const PUBLISHED_BUFFER: usize = 2001;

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
            Self::at_episode_end(
                "uniform",
                ReplayConfig::uniform(capacity),
                BudgetRule::SameAs(0),
            ),
            Self::at_episode_end(
                "prioritized",
                ReplayConfig::prioritized(capacity),
                BudgetRule::SameAs(0),
            ),
            Self::at_episode_end("none", ReplayConfig::None, BudgetRule::Updates(0)),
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
    /// The published code's buffer: random eviction when full, uniform or
    /// fixed-priority draws, one transition per update
    /// ([`replay::random_eviction`]).
    RandomEviction {
        /// Transitions kept.
        capacity: usize,
        /// How transitions are drawn.
        sampling: Sampling,
        /// Replay after every behaviour step as well (the published
        /// timing; [`StepReplay::None`]: at episode ends only).
        per_step: StepReplay,
    },
    /// The published code's transition sequences: episode prefixes replayed
    /// after every step, last transition first ([`replay::step_sequences`]).
    StepSequences(StepSequenceParams),
}

impl ReplayConfig {
    /// What the strategy replays after every behaviour step: the published
    /// transition sequences everything they offer, a random-eviction buffer
    /// its own rule, every other strategy nothing (the thesis replays at
    /// episode ends).
    pub fn per_step(&self) -> StepReplay {
        match *self {
            ReplayConfig::StepSequences(_) => StepReplay::Exhaust,
            ReplayConfig::RandomEviction { per_step, .. } => per_step,
            _ => StepReplay::None,
        }
    }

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
    /// exactly (Alg. 4 on tabular states); a random-eviction buffer evicts
    /// from the stream `Seed::root(0)` (experiments use
    /// [`build_seeded`](Self::build_seeded)).
    pub fn build<K>(&self) -> Result<Box<dyn Replay<K>>, replay::ReplayError>
    where
        K: Clone + Eq + Hash + 'static,
    {
        self.build_seeded(Seed::root(0))
    }

    /// [`build`](Self::build) with a random-eviction buffer evicting from
    /// `seed`'s stream (the other strategies draw nothing at storage).
    pub fn build_seeded<K>(&self, seed: Seed) -> Result<Box<dyn Replay<K>>, replay::ReplayError>
    where
        K: Clone + Eq + Hash + 'static,
    {
        Ok(match *self {
            ReplayConfig::RandomEviction {
                capacity, sampling, ..
            } => Box::new(RandomEvictionReplay::new(capacity, sampling, seed.rng())?),
            ReplayConfig::StepSequences(params) => Box::new(StepSequenceReplay::new(params)?),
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
    /// As many updates as the learner with this (earlier) index made in the
    /// same episode: the thesis's equal replay budgets (Fig. 4.4, 4.7).
    SameAs(usize),
    /// Enough updates that the episode's per-step and end-of-episode
    /// updates together make this many (`Q_learn_ER.m`, lines 85-96: a
    /// top-up to 19000).
    TopUp(usize),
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
    /// How a cluster's spread is kept: eq. 3.2 (the thesis's reading) or
    /// the published square-root update (`update_stats.m`). Written only
    /// when not eq. 3.2.
    #[serde(default, skip_serializing_if = "is_eq_3_2")]
    pub variance_rule: VarianceRule,
    /// Where episodes start and which start observations are clustered.
    /// Written only when not the thesis's reading.
    #[serde(default, skip_serializing_if = "DiscoveryStarts::is_thesis")]
    pub starts: DiscoveryStarts,
    /// The weights every task's values start from (the primary task's and
    /// each discovered task's). Written only when not zero.
    #[serde(default, skip_serializing_if = "is_default")]
    pub initial_weights: InitialWeights,
    /// Whether the auxiliary tasks learn: Algorithm 2, or the published
    /// code's update that never changes them
    /// ([`AuxiliaryLearning::Frozen`], a defect kept behind this option).
    /// Written only when not Algorithm 2's.
    #[serde(default, skip_serializing_if = "is_default")]
    pub auxiliary_learning: AuxiliaryLearning,
}

fn is_eq_3_2(r: &VarianceRule) -> bool {
    *r == VarianceRule::Eq32
}

fn is_default<T: Default + PartialEq>(v: &T) -> bool {
    *v == T::default()
}

/// The weights a discovery run's value functions start from.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub enum InitialWeights {
    /// Every weight 0 (the thesis's runs).
    #[default]
    Zero,
    /// Every weight drawn uniformly from `[low, high)`, from the run's own
    /// stream: the published `main_final.m` draws `rand(length(S), A)` for
    /// the primary task (line 13), the first cluster (line 15) and every
    /// new cluster (line 35), so `[0, 1)`.
    Uniform {
        /// Lower bound.
        low: f64,
        /// Upper bound (exclusive), above `low`.
        high: f64,
    },
}

impl InitialWeights {
    /// The published U(0, 1).
    pub const PUBLISHED: InitialWeights = InitialWeights::Uniform {
        low: 0.0,
        high: 1.0,
    };

    /// Checks the bounds.
    pub fn check(&self) -> Result<(), ConfigError> {
        if let InitialWeights::Uniform { low, high } = *self
            && !(low.is_finite() && high.is_finite() && low < high)
        {
            return Err(ConfigError::Inconsistent(format!(
                "initial weights U({low}, {high}): the bounds must be finite with low < high"
            )));
        }
        Ok(())
    }

    /// Sets every weight of `q` from `rng` (`Zero`: to 0).
    ///
    /// ```
    /// use agents::InitialWeights;
    /// use rl_core::prelude::*;
    /// let mut q = LinearQ::zeros(2, 3)?;
    /// InitialWeights::PUBLISHED.fill(&mut q, &mut Seed::root(1).rng());
    /// assert!(q.weights().iter().all(|&w| (0.0..1.0).contains(&w)));
    /// # Ok::<(), rl_core::RlError>(())
    /// ```
    pub fn fill(&self, q: &mut LinearQ, rng: &mut rl_core::seed::RlRng) {
        use rand::RngExt;
        match *self {
            InitialWeights::Zero => q.weights_mut().fill(0.0),
            InitialWeights::Uniform { low, high } => {
                for w in q.weights_mut() {
                    *w = rng.random_range(low..high);
                }
            }
        }
    }
}

/// Where Algorithm 2's episodes start, and whether a start observation is
/// clustered (Algorithm 1) like the observations after each step.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum DiscoveryStarts {
    /// Our reading of the thesis: a random non-goal start every episode,
    /// its observation clustered. (The run's very first observation seeds
    /// the first cluster and is then clustered again as the first episode's
    /// start: one extra member in that cluster, kept so that this
    /// reading's numbers stay those already reported.)
    #[default]
    EveryEpisode,
    /// The published code (`main_final.m`, lines 10-19; `Q_lambda.m`,
    /// lines 2-9 and 119): one start drawn per run and used by every
    /// episode; its observation seeds the first cluster once, and episode
    /// starts are not clustered again (only the observation after each
    /// step is).
    FixedPerRun,
}

impl DiscoveryStarts {
    /// Whether this is the thesis's reading.
    pub fn is_thesis(&self) -> bool {
        *self == DiscoveryStarts::EveryEpisode
    }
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
            bootstrap_at_goal: false,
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
            if let StepReplay::Bernoulli { p, .. } = r.strategy.per_step() {
                Probability::new(p).map_err(ConfigError::Param)?;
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
            (Some(d), Some(learning)) => Some({
                d.initial_weights.check()?;
                DiscoveryParams {
                    clustering: ClusterParams::new(d.tolerance, d.seed_variance)
                        .map_err(|e| {
                            ConfigError::Inconsistent(format!("Algorithm 1's parameters: {e}"))
                        })?
                        .variance_rule(d.variance_rule),
                    learning,
                    rewards: d.rewards,
                    goal_rule: d.goal_rule,
                    max_auxiliary: d.max_auxiliary,
                }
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
            ReplayLearnerConfig::at_episode_end(
                "ts",
                ReplayConfig::sequences(10, 10, 5, ReplayOrder::Forward),
                BudgetRule::Exhaust,
            ),
            ReplayLearnerConfig::at_episode_end(
                "uniform",
                ReplayConfig::uniform(100),
                BudgetRule::SameAs(0),
            ),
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
                c.replay[1].strategy = ReplayConfig::RandomEviction {
                    capacity: 0,
                    sampling: Sampling::Uniform,
                    per_step: StepReplay::None,
                }
            }),
            Box::new(|c| {
                c.replay[0].strategy = ReplayConfig::StepSequences(StepSequenceParams {
                    tau: 0.0,
                    ..StepSequenceParams::published()
                })
            }),
            Box::new(|c| {
                c.replay[1].strategy = ReplayConfig::RandomEviction {
                    capacity: 10,
                    sampling: Sampling::Uniform,
                    per_step: StepReplay::Bernoulli { tries: 3, p: 1.5 },
                }
            }),
            Box::new(|c| {
                c.discovery = Some(DiscoveryConfig {
                    tolerance: 1.0,
                    seed_variance: 0.1,
                    rewards: GoalRewards::NAVIGATION,
                    goal_rule: GoalRule::RoundedCentroid,
                    max_auxiliary: None,
                    variance_rule: VarianceRule::Eq32,
                    starts: DiscoveryStarts::EveryEpisode,
                    initial_weights: InitialWeights::Zero,
                    auxiliary_learning: AuxiliaryLearning::OffPolicy,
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
    fn thesis_configs_serialise_without_the_author_fields() {
        let json = serde_json::to_string(&ch4()).unwrap();
        for key in ["bootstrap_at_goal", "TopUp"] {
            assert!(!json.contains(key), "{key} written for a thesis config");
        }
    }

    #[test]
    fn configs_round_trip_through_json() {
        let mut c = ch4();
        c.bootstrap_at_goal = true;
        c.replay
            .extend(ReplayLearnerConfig::published_strategies(100));
        let back: AgentConfig = serde_json::from_str(&serde_json::to_string(&c).unwrap()).unwrap();
        assert_eq!(back, c);
        let c = ch4();
        let back: AgentConfig = serde_json::from_str(&serde_json::to_string(&c).unwrap()).unwrap();
        assert_eq!(back, c);
    }
}
