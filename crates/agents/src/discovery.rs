//! The Algorithm 2 discovery run (thesis ch. 3): a primary task learned by
//! an epsilon-greedy Q(lambda) behaviour, Algorithm 1 clustering the
//! environment features sensed on the way, and one auxiliary task per
//! cluster learned off policy, all from one behaviour stream; with the
//! measurements the ch. 3 reports need (clusters and steps per episode,
//! evaluations of chosen tasks, divergence).

use cluster::ClusterError;
pub use cluster::sensing::{FeatureGoal, Sensor};

use cluster::discovery::{AuxiliaryTaskDiscovery, SensedStep};
use cluster::pattern::FeaturePattern;
use rl_core::RlError;
use rl_core::env::{Environment, EpisodeStatus, Transition};
use rl_core::eval::{average_return, non_goal_start};
use rl_core::features::{ActiveFeatures, FeatureMap};
use rl_core::learner::{Experience, Learner, QLambda};
use rl_core::policy::Policy;
use rl_core::seed::{RlRng, Seed};
use rl_core::task::{GoalRewards, Task};
use rl_core::time_limit::TimeLimit;
use rl_core::value::LinearQ;
use serde::{Deserialize, Serialize};

use crate::config::{AgentConfig, CheckedConfig, DiscoveryStarts, InitialWeights};
use crate::error::{AgentError, ConfigError, Result};

/// Returns of the reported tasks after `episode` learning episodes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EvalPoint {
    /// Learning episodes before the evaluation.
    pub episode: u32,
    /// `g_k` of eq. 3.6 for each reported task.
    pub returns: Vec<f64>,
    /// Whether each reported task had been discovered yet (an undiscovered
    /// task is evaluated with zero values: a random walk).
    pub discovered: Vec<bool>,
}

/// Where and how a run diverged.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Divergence {
    /// The episode in which an update became non-finite.
    pub episode: u32,
    /// The error and the demon with the largest weight.
    pub message: String,
}

/// Everything one run measured.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DiscoveryOutput {
    /// Number of clusters after each episode.
    pub clusters: Vec<u32>,
    /// Steps of each episode.
    pub steps: Vec<u32>,
    /// The rounded centroid of each cluster (`0100` = second feature only).
    pub patterns: Vec<String>,
    /// Members of each cluster.
    pub members: Vec<u64>,
    /// Fraction of the sensed observations in which each environment
    /// feature was on (>= 0.5).
    pub fe_frequency: Vec<f64>,
    /// Evaluations, on the configuration's schedule.
    pub evals: Vec<EvalPoint>,
    /// The episode in which each cluster was seeded.
    pub created_episode: Vec<u32>,
    /// Set when learning diverged: the run stopped in that episode.
    /// Off-policy Q(lambda) with linear function approximation can diverge
    /// (the "deadly triad"); a non-finite TD error or action value ends the
    /// run and is recorded here, never silently cut.
    pub diverged: Option<Divergence>,
}

/// The world a discovery run learns in.
#[derive(Debug, Clone)]
pub struct DiscoveryWorld<'a, E, F, Se> {
    /// The environment (cloned for evaluations).
    pub env: E,
    /// Features of its states.
    pub features: &'a F,
    /// How `F_e` is read off a state.
    pub sensor: Se,
    /// The primary task's goal pattern `psi`.
    pub primary: FeaturePattern,
    /// The tasks evaluated: the first is the primary task (its demon),
    /// each other one is the discovered cluster whose rounded centroid is
    /// this pattern (the most populous, if several).
    pub reported: Vec<FeaturePattern>,
}

/// Why the learning loop stopped.
enum LoopError {
    Diverged(String),
    Failed(AgentError),
}

impl From<RlError> for LoopError {
    fn from(e: RlError) -> Self {
        match e {
            RlError::NonFinite { .. } => LoopError::Diverged(e.to_string()),
            other => LoopError::Failed(other.into()),
        }
    }
}

impl From<ClusterError> for LoopError {
    fn from(e: ClusterError) -> Self {
        match e {
            ClusterError::Rl(e) => e.into(),
            other => LoopError::Failed(other.into()),
        }
    }
}

/// One run of Algorithm 2.
pub struct DiscoveryRun<'a, E, F, Se> {
    world: DiscoveryWorld<'a, E, F, Se>,
    checked: CheckedConfig,
    seed: Seed,
    agent: AuxiliaryTaskDiscovery,
}

impl<'a, E, F, Se> DiscoveryRun<'a, E, F, Se>
where
    E: Environment + Clone,
    F: FeatureMap<E::State>,
    Se: Sensor<E::State> + Clone,
{
    /// Runs `config` (which must carry a [`DiscoveryConfig`] and a
    /// Q(lambda) learner) in `world` from `seed`, calling `observe` with
    /// every state reached and the cluster it was sensed in (for maps such
    /// as Fig. 3.3).
    ///
    /// Random streams: `seed/env` (starts, transitions), `seed/policy`,
    /// `seed/eval/k/t` for the evaluation of reported task `t` after `k`
    /// episodes.
    ///
    /// [`DiscoveryConfig`]: crate::DiscoveryConfig
    pub fn run(
        world: DiscoveryWorld<'a, E, F, Se>,
        config: &AgentConfig,
        seed: Seed,
        observe: &mut dyn FnMut(&E::State, usize),
    ) -> Result<(DiscoveryOutput, Self)> {
        let checked = config.check()?;
        let params = checked.discovery().cloned().ok_or_else(|| {
            ConfigError::Inconsistent("a discovery run needs a discovery configuration".into())
        })?;
        let dim = world.features.dim();
        let actions = world.env.num_actions();
        let rewards = params.rewards;
        let primary = FeatureGoal {
            pattern: world.primary.clone(),
            rewards,
            sensor: world.sensor.clone(),
        };
        let mut env = TimeLimit::new(world.env.clone(), config.max_steps as usize)?;
        let mut env_rng = seed.child("env").rng();
        let mut policy_rng = seed.child("policy").rng();
        let behaviour = *checked.behaviour();
        let attempts = checked.start_attempts();
        let first = non_goal_start(&mut env, &primary, attempts, &mut env_rng)?;
        let params_starts = params_starts_of(config);
        let (start_env, run_start) = (env.clone(), first.clone());
        let (initial, aux_learning) = config
            .discovery
            .map(|d| (d.initial_weights, d.auxiliary_learning))
            .unwrap_or_default();
        let mut agent = AuxiliaryTaskDiscovery::new(
            world.primary.clone(),
            actions,
            dim,
            params,
            world.sensor.sense(&first),
        )?
        .with_auxiliary_learning(aux_learning)?;
        // Initial weights from their own stream, so that the behaviour's
        // random numbers do not depend on them (`Zero` draws nothing).
        let mut init_rng = seed.child("init").rng();
        let mut init = move |q: &mut LinearQ| {
            if initial != InitialWeights::Zero {
                initial.fill(q, &mut init_rng);
            }
        };
        init(agent.primary_values_mut());
        let mut initialised = 0usize;
        init_new_tasks(&mut agent, &mut initialised, &mut init);
        let mut run = DiscoveryRun {
            world,
            checked,
            seed,
            agent,
        };
        let schedule = config.eval.schedule.clone();
        let mut out = DiscoveryOutput {
            clusters: Vec::with_capacity(config.episodes as usize),
            steps: Vec::with_capacity(config.episodes as usize),
            patterns: Vec::new(),
            members: Vec::new(),
            fe_frequency: Vec::new(),
            evals: Vec::new(),
            created_episode: vec![0; run.agent.clustering().len()],
            diverged: None,
        };
        let features = run.world.features;
        let sensor = run.world.sensor.clone();
        let (mut x, mut x2) = (ActiveFeatures::new(dim), ActiveFeatures::new(dim));
        let mut fe_on = vec![0u64; sensor.sense(&first).len()];
        let mut sensed_count = 0u64;
        let mut qv = vec![0.0; actions];
        let mut first = Some(first);
        for episode in 0..config.episodes {
            if schedule.due(episode) {
                out.evals.push(run.evaluate(episode)?);
            }
            let starts = params_starts;
            let mut s = match (first.take(), starts) {
                (Some(s), _) => s,
                (None, DiscoveryStarts::FixedPerRun) => {
                    // The world as it was at the run's start (its time
                    // limit's count at 0): the same start state.
                    env = start_env.clone();
                    run_start.clone()
                }
                (None, DiscoveryStarts::EveryEpisode) => {
                    non_goal_start(&mut env, &primary, attempts, &mut env_rng)?
                }
            };
            let before = run.agent.clustering().len();
            let mut sensed = match starts {
                DiscoveryStarts::EveryEpisode => run.agent.start_episode(sensor.sense(&s))?,
                DiscoveryStarts::FixedPerRun => {
                    run.agent.start_episode_unclustered(sensor.sense(&s))?
                }
            };
            init_new_tasks(&mut run.agent, &mut initialised, &mut init);
            let mut steps = 0u32;
            loop {
                features.write(&s, &mut x)?;
                let agent = &mut run.agent;
                let learned = (|| -> std::result::Result<_, LoopError> {
                    agent.primary().q.q_values_into(&x, &mut qv)?;
                    let a = behaviour.select(&qv, &mut policy_rng)?;
                    let step = env.step(a, &mut env_rng)?;
                    features.write(&step.state, &mut x2)?;
                    let o = agent.observe_initialising(
                        &SensedStep {
                            state: &sensed,
                            x: &x,
                            action: a,
                            next_fe: sensor.sense(&step.state),
                            x_next: &x2,
                            events: step.events,
                            status: step.status,
                        },
                        &mut init,
                    )?;
                    initialised = agent.clustering().len();
                    Ok((step, o))
                })();
                let (step, o) = match learned {
                    Ok(v) => v,
                    Err(LoopError::Failed(e)) => return Err(e),
                    Err(LoopError::Diverged(e)) => {
                        out.diverged = Some(Divergence {
                            episode,
                            message: format!("{e}; {}", run.largest_weight()),
                        });
                        out.clusters.push(run.agent.clustering().len() as u32);
                        out.steps.push(steps);
                        return Ok((out, run));
                    }
                };
                steps += 1;
                sensed_count += 1;
                for (n, &v) in fe_on.iter_mut().zip(sensor.sense(&step.state)) {
                    *n += u64::from(v >= 0.5);
                }
                observe(&step.state, o.assignment.cluster);
                sensed = o.next;
                s = step.state;
                if o.primary_reached || step.status.is_done() {
                    break;
                }
            }
            run.agent.end_episode();
            let k = run.agent.clustering().len();
            out.created_episode
                .extend(std::iter::repeat_n(episode, k - before.min(k)));
            out.clusters.push(k as u32);
            out.steps.push(steps);
        }
        if schedule.due(config.episodes) {
            out.evals.push(run.evaluate(config.episodes)?);
        }
        out.fe_frequency = fe_on
            .iter()
            .map(|&n| n as f64 / sensed_count.max(1) as f64)
            .collect();
        for c in run.agent.clustering().clusters() {
            out.patterns
                .push(FeaturePattern::rounded(c.mean()).to_string());
            out.members.push(c.members());
        }
        Ok((out, run))
    }

    /// The learned values of each reported task (`None`: not discovered):
    /// the primary demon, then the discovered cluster whose rounded
    /// centroid is each other pattern
    /// ([`AuxiliaryTaskDiscovery::task_for_pattern`]).
    pub fn reported_values(&self) -> Vec<Option<&LinearQ>> {
        self.world
            .reported
            .iter()
            .enumerate()
            .map(|(t, p)| {
                if t == 0 {
                    Some(&self.agent.primary().q)
                } else {
                    self.agent.task_for_pattern(p)
                }
            })
            .collect()
    }

    /// The reported task `t` as a task over world states.
    pub fn reported_task(&self, t: usize) -> Option<FeatureGoal<Se>> {
        self.world.reported.get(t).map(|p| FeatureGoal {
            pattern: p.clone(),
            rewards: self
                .checked
                .discovery()
                .map_or(GoalRewards::NAVIGATION, |d| d.rewards),
            sensor: self.world.sensor.clone(),
        })
    }

    /// Evaluates every reported task after `episode` learning episodes;
    /// each evaluation has its own stream and never shifts the
    /// behaviour's random numbers.
    fn evaluate(&self, episode: u32) -> Result<EvalPoint> {
        let values = self.reported_values();
        let zero = LinearQ::zeros(self.world.env.num_actions(), self.world.features.dim())?;
        let mut point = EvalPoint {
            episode,
            returns: Vec::with_capacity(values.len()),
            discovered: Vec::with_capacity(values.len()),
        };
        for (t, q) in values.iter().enumerate() {
            let mut rng = self
                .seed
                .child("eval")
                .index(u64::from(episode))
                .index(t as u64)
                .rng();
            let mut w = self.world.env.clone();
            let task = self.reported_task(t).ok_or_else(|| {
                ConfigError::Inconsistent(format!("reported task {t} out of range"))
            })?;
            point.discovered.push(q.is_some());
            point.returns.push(average_return(
                &mut w,
                &task,
                self.world.features,
                q.unwrap_or(&zero),
                self.checked.eval(),
                &mut rng,
            )?);
        }
        Ok(point)
    }

    /// The demon with the largest |weight|, for a divergence message.
    fn largest_weight(&self) -> String {
        let demons = self.agent.horde().demons();
        demons
            .iter()
            .enumerate()
            .map(|(i, d)| (i, d.q.weights().iter().fold(0.0f64, |m, w| m.max(w.abs()))))
            .max_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(i, w)| format!("demon {i} ({:?}), max |w| {w:e}", demons[i].task.cluster()))
            .unwrap_or_default()
    }

    /// Algorithm 2's agent at the end of the run.
    pub fn agent(&self) -> &AuxiliaryTaskDiscovery {
        &self.agent
    }

    /// The checked configuration.
    pub fn checked(&self) -> &CheckedConfig {
        &self.checked
    }
}

/// Steps to `task`'s goal in one learning episode of its own (epsilon-greedy
/// on `q`, Q(lambda) with the configured parameters), from a non-goal start,
/// at most `config.max_steps`: the thesis's measure of how much learned
/// priors help (Fig. 3.6). Start, actions and transitions all draw from
/// `rng`.
pub fn first_episode_steps<E, F, T>(
    env: &mut E,
    features: &F,
    task: &T,
    mut q: LinearQ,
    checked: &CheckedConfig,
    rng: &mut RlRng,
) -> Result<u32>
where
    E: Environment,
    F: FeatureMap<E::State>,
    T: Task<E::State>,
{
    let params = *checked.q_lambda().ok_or_else(|| {
        ConfigError::Inconsistent("first_episode_steps learns with Q(lambda)".into())
    })?;
    let behaviour = checked.behaviour();
    let mut learner = QLambda::new(params, &q);
    let mut s = non_goal_start(env, task, checked.start_attempts(), rng)?;
    let mut steps = 0u32;
    while steps < checked.config().max_steps {
        let x = features.features(&s)?;
        let a = behaviour.select(&q.q_values(&x)?, rng)?;
        let step = env.step(a, rng)?;
        let reward = task.reward(&Transition {
            state: &s,
            action: a,
            next_state: &step.state,
            events: step.events,
        });
        let done = task.is_goal(&step.state);
        let status = if done {
            EpisodeStatus::Terminated
        } else {
            EpisodeStatus::Running
        };
        let x2 = features.features(&step.state)?;
        learner.update(
            &mut q,
            &Experience {
                x: &x,
                action: a,
                reward,
                x_next: &x2,
                status,
            },
        )?;
        steps += 1;
        s = step.state;
        if done {
            break;
        }
    }
    Ok(steps)
}

/// Sets the values of the tasks of clusters seeded since `initialised`
/// (by the constructor or an episode's start) with `init`, before any
/// update reaches them.
fn init_new_tasks(
    agent: &mut AuxiliaryTaskDiscovery,
    initialised: &mut usize,
    init: &mut dyn FnMut(&mut LinearQ),
) {
    let k = agent.clustering().len();
    for c in *initialised..k {
        if let Some(q) = agent.auxiliary_values_mut(c) {
            init(q);
        }
    }
    *initialised = k;
}

/// The configured start rule (the thesis's reading without discovery).
fn params_starts_of(config: &AgentConfig) -> DiscoveryStarts {
    config
        .discovery
        .map_or(DiscoveryStarts::EveryEpisode, |d| d.starts)
}
