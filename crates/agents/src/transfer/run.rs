//! One transfer run: a target task learned episode by episode under one
//! [`Method`](super::Method), with its learning curve, evaluations and the
//! method's own record, as serde data a reproduction target can cache.

use rand::RngExt;
use rl_core::env::{Environment, Transition};
use rl_core::eval::{average_return, non_goal_start};
use rl_core::features::{ActiveFeatures, FeatureMap};
use rl_core::learner::{ColumnQLambda, Experience, Learner, QLambda};
use rl_core::seed::{RlRng, Seed};
use rl_core::task::{Task, task_status};
use rl_core::time_limit::TimeLimit;
use rl_core::value::LinearQ;
use serde::{Deserialize, Serialize};

use super::config::{
    CheckedMethod, CheckedTransfer, EvalTask, TargetInit, TraceUpdate, TransferConfig,
};
use super::error::{Result, TransferError};
use super::library::SourceLibrary;
use super::policy_reuse::{Prq, ReuseOutput};
use super::som_advised::{AdviceOutput, Choice, SomAdvisor, When};
use crate::behaviour::Streams;

/// What one learning episode did.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EpisodeRecord {
    /// The sum of the task's rewards (the learning curve's return).
    pub total_reward: f64,
    /// `sum_h gamma^h r_h`, PRQ-learning's gain of the episode.
    pub discounted_return: f64,
    /// Steps taken.
    pub steps: u32,
    /// Whether the episode ended at the task's goal.
    pub reached_goal: bool,
    /// Steps whose action a source chose (advice, or pi-reuse's past
    /// policy).
    pub guided_steps: u32,
    /// PRQ-learning's policy of the episode (0: the new task's own, `i + 1`:
    /// source `i`); `None` for the other methods.
    pub policy: Option<u32>,
}

/// The greedy policy's average return (eq. 3.6) after some episodes.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EvalPoint {
    /// Learning episodes done before the evaluation.
    pub after_episodes: u32,
    /// The average return `g_k`.
    pub average_return: f64,
}

/// Which method produced an output.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum MethodKind {
    /// Epsilon-greedy Q-learning.
    EpsilonGreedy,
    /// Algorithm 7.
    SomAdvised,
    /// PRQ-learning with pi-reuse.
    PolicyReuse,
}

/// Everything one run measured.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TransferOutput {
    /// The method.
    pub method: MethodKind,
    /// One record per learning episode.
    pub episodes: Vec<EpisodeRecord>,
    /// The evaluations, in order.
    pub eval: Vec<EvalPoint>,
    /// Algorithm 7's advice record (SOM-advised runs).
    pub advice: Option<AdviceOutput>,
    /// PRQ-learning's gains and choice counts (PPR runs).
    pub reuse: Option<ReuseOutput>,
    /// Agent-environment interactions in all.
    pub steps: u64,
}

/// A finished run: its measurements and the target's learned weights (the
/// input of Algorithm 7's last line, the knowledge-base update).
#[derive(Debug, Clone, PartialEq)]
pub struct Learned {
    /// The measurements.
    pub output: TransferOutput,
    /// The target's weights.
    pub q: LinearQ,
}

enum Explorer {
    Epsilon(rl_core::policy::EpsilonGreedy),
    Som(SomAdvisor),
    Reuse(Prq),
}

/// One transfer run, episode by episode.
///
/// Random streams, all from `seed`: `seed/env` (starts and transitions)
/// and `seed/policy` (every action choice and the advice coin) as the
/// agents' [`Streams`]; `seed/init` (random initial weights); `seed/advice`
/// (ties between equally similar nodes); `seed/reuse` (PRQ-learning's
/// policy choices and reuse coins); `seed/eval/k` for the evaluation after
/// episode `k` (0-based) and `seed/eval/initial` before any. Methods that
/// do not use a stream leave the others untouched, so with advice or
/// reuse switched off a run repeats epsilon-greedy Q-learning's
/// trajectory bit for bit.
///
/// Evaluations score the learning task in a clone of the learning world
/// unless the configuration says [`EvalTask::Separate`]; then the world
/// and task given to [`evaluate_on`](Self::evaluate_on) are used.
pub struct TransferRun<'a, E: Environment, F, T> {
    world: TimeLimit<E>,
    eval_env: E,
    features: &'a F,
    task: &'a T,
    /// The task the evaluations score (the learning task unless
    /// [`evaluate_on`](Self::evaluate_on) gave another).
    eval_task: Option<&'a T>,
    checked: CheckedTransfer,
    library: SourceLibrary,
    q: LinearQ,
    learner: Box<dyn Learner>,
    gamma: f64,
    explorer: Explorer,
    streams: Streams,
    advice_rng: RlRng,
    reuse_rng: RlRng,
    seed: Seed,
    x: ActiveFeatures,
    x_next: ActiveFeatures,
    qv: Vec<f64>,
    out: TransferOutput,
}

impl<'a, E, F, T> TransferRun<'a, E, F, T>
where
    E: Environment + Clone,
    F: FeatureMap<E::State>,
    T: Task<E::State>,
{
    /// A run of `config` on `task` in `env` with features `features`,
    /// advised by (or reusing) `library` (ignored by epsilon-greedy; at
    /// least one source for SOM advice; any number for PPR).
    pub fn new(
        env: E,
        features: &'a F,
        task: &'a T,
        library: SourceLibrary,
        config: &TransferConfig,
        seed: Seed,
    ) -> Result<Self> {
        let checked = config.check()?;
        let agent = checked.agent();
        let (actions, dim) = (env.num_actions(), features.dim());
        let mut q = agent.initial_values(actions, dim)?;
        if let TargetInit::Uniform { low, high } = config.init {
            let mut rng = seed.child("init").rng();
            for w in q.weights_mut() {
                *w = low + (high - low) * rng.random::<f64>();
            }
        }
        let learner: Box<dyn Learner> = match (agent.q_lambda(), config.trace_update) {
            (Some(p), TraceUpdate::Eligible) => Box::new(QLambda::new(*p, &q)),
            (Some(p), TraceUpdate::TakenColumn) => Box::new(ColumnQLambda::new(*p, &q)),
            // One-step Q-learning moves only the taken action's weights:
            // both rules are this one.
            (None, _) => Box::new(*agent.q_learning()),
        };
        let (explorer, method) = match checked.method() {
            CheckedMethod::EpsilonGreedy(p) => (Explorer::Epsilon(p), MethodKind::EpsilonGreedy),
            CheckedMethod::SomAdvised { advice, otherwise } => {
                if library.is_empty() {
                    return Err(TransferError::Library(
                        "SOM-advised exploration needs at least one node".into(),
                    ));
                }
                library.expect_shape_of(&q)?;
                let advisor = SomAdvisor::new(advice, otherwise, library.len());
                (Explorer::Som(advisor), MethodKind::SomAdvised)
            }
            CheckedMethod::PolicyReuse {
                reuse,
                explore,
                omega,
            } => {
                library.expect_shape_of(&q)?;
                let prq = Prq::new(reuse, explore, omega, library.len());
                (Explorer::Reuse(prq), MethodKind::PolicyReuse)
            }
        };
        Ok(TransferRun {
            world: TimeLimit::new(env.clone(), config.max_steps as usize)?,
            eval_env: env,
            features,
            task,
            eval_task: match config.eval_task {
                EvalTask::Learning => Some(task),
                EvalTask::Separate => None,
            },
            gamma: agent.q_learning().gamma().get(),
            library,
            learner,
            explorer,
            streams: Streams::from_seed(seed),
            advice_rng: seed.child("advice").rng(),
            reuse_rng: seed.child("reuse").rng(),
            seed,
            x: ActiveFeatures::new(dim),
            x_next: ActiveFeatures::new(dim),
            qv: vec![0.0; actions],
            out: TransferOutput {
                method,
                episodes: Vec::new(),
                eval: Vec::new(),
                advice: None,
                reuse: None,
                steps: 0,
            },
            q,
            checked,
        })
    }

    /// Evaluates on `task` in `env` (its start rule draws the roll-outs'
    /// starts) instead of the learning task and world: the configuration's
    /// [`EvalTask::Separate`]. With [`EvalTask::Learning`] this is an
    /// error, so a run cannot score another task than its configuration
    /// (and cache key) says.
    ///
    /// ```
    /// use agents::transfer::{EvalTask, Method, SourceLibrary, TransferConfig, TransferRun};
    /// use rl_core::prelude::*;
    ///
    /// let at_4: fn(&usize) -> bool = |s| *s == 4;
    /// let task = GoalTask::new(at_4, GoalRewards::NAVIGATION);
    /// // An evaluation task that scores nothing: every g is 0.
    /// let score = GoalTask::new(at_4, GoalRewards { goal: 0.0, bump: 0.0, step: 0.0 });
    /// let mut cfg = TransferConfig::thesis(Method::epsilon_greedy());
    /// cfg.episodes = 5;
    /// cfg.eval.trials = 5;
    /// let (env, f) = (Corridor::new(5)?, Tabular::new(5)?);
    /// let none = || SourceLibrary::new(vec![]);
    /// let new = |cfg: &TransferConfig| TransferRun::new(env.clone(), &f, &task, none()?, cfg, Seed::root(3));
    /// // The configuration says the learning task: another one is refused.
    /// assert!(new(&cfg)?.evaluate_on(env.clone(), &score).is_err());
    /// cfg.eval_task = EvalTask::Separate;
    /// assert!(new(&cfg)?.evaluate().is_err()); // separate, but none given
    /// let learned = new(&cfg)?.evaluate_on(env.clone(), &score)?.run()?;
    /// assert_eq!(learned.output.eval.len(), 5); // after every episode
    /// assert!(learned.output.eval.iter().all(|e| e.average_return == 0.0));
    /// assert!(learned.output.episodes.iter().any(|e| e.total_reward != 0.0)); // learning is scored by `task`
    /// # Ok::<(), agents::transfer::TransferError>(())
    /// ```
    pub fn evaluate_on(mut self, env: E, task: &'a T) -> Result<Self> {
        if self.checked.config().eval_task != EvalTask::Separate {
            return Err(TransferError::EvaluationTask(
                "given, but the configuration evaluates on the learning task",
            ));
        }
        self.eval_env = env;
        self.eval_task = Some(task);
        Ok(self)
    }

    /// One learning episode from a random non-goal start to the task's goal
    /// or the step limit.
    pub fn episode(&mut self) -> Result<EpisodeRecord> {
        let attempts = self.checked.agent().start_attempts();
        let mut s = non_goal_start(&mut self.world, self.task, attempts, &mut self.streams.env)?;
        self.learner.reset_episode();
        let episode = self.out.episodes.len() as u32;
        let mut policy = None;
        match &mut self.explorer {
            Explorer::Epsilon(_) => {}
            Explorer::Som(a) => {
                let when = When {
                    episode,
                    step: self.out.steps,
                };
                a.begin_episode(&self.q, &self.library, &mut self.advice_rng, when)?;
            }
            Explorer::Reuse(p) => {
                policy = Some(p.begin_episode(&mut self.reuse_rng)? as u32);
            }
        }
        let mut rec = EpisodeRecord {
            total_reward: 0.0,
            discounted_return: 0.0,
            steps: 0,
            reached_goal: false,
            guided_steps: 0,
            policy,
        };
        let mut discount = 1.0;
        self.features.write(&s, &mut self.x)?;
        loop {
            let (action, guided) = match &mut self.explorer {
                Explorer::Epsilon(p) => {
                    self.q.q_values_into(&self.x, &mut self.qv)?;
                    (
                        rl_core::policy::Policy::select(p, &self.qv, &mut self.streams.policy)?,
                        false,
                    )
                }
                Explorer::Som(a) => {
                    let when = When {
                        episode,
                        step: self.out.steps,
                    };
                    let (action, choice) = a.act(
                        &self.x,
                        &self.q,
                        &mut self.qv,
                        &self.library,
                        &mut self.streams.policy,
                        &mut self.advice_rng,
                        when,
                    )?;
                    (action, matches!(choice, Choice::Advice { .. }))
                }
                Explorer::Reuse(p) => p.act(
                    &self.x,
                    &self.q,
                    &mut self.qv,
                    &self.library,
                    &mut self.streams.policy,
                    &mut self.reuse_rng,
                )?,
            };
            let step = self.world.step(action, &mut self.streams.env)?;
            let reward = self.task.reward(&Transition {
                state: &s,
                action,
                next_state: &step.state,
                events: step.events,
            });
            let reached = self.task.is_goal(&step.state);
            let status = task_status(reached, step.status);
            self.features.write(&step.state, &mut self.x_next)?;
            self.learner.update(
                &mut self.q,
                &Experience {
                    x: &self.x,
                    action,
                    reward,
                    x_next: &self.x_next,
                    status,
                },
            )?;
            rec.total_reward += reward;
            rec.discounted_return += discount * reward;
            discount *= self.gamma;
            rec.steps += 1;
            rec.guided_steps += u32::from(guided);
            rec.reached_goal = reached;
            self.out.steps += 1;
            std::mem::swap(&mut self.x, &mut self.x_next);
            s = step.state;
            if status.is_done() {
                break;
            }
        }
        if let Explorer::Reuse(p) = &mut self.explorer {
            p.end_episode(rec.discounted_return);
        }
        self.out.episodes.push(rec);
        Ok(rec)
    }

    /// Evaluates the target's greedy policy (eq. 3.6) and records it.
    pub fn evaluate(&mut self) -> Result<f64> {
        let done = self.out.episodes.len() as u32;
        let stream = match done.checked_sub(1) {
            Some(k) => self.seed.child("eval").index(u64::from(k)),
            None => self.seed.child("eval").child("initial"),
        };
        let task = self.eval_task.ok_or(TransferError::EvaluationTask(
            "the configuration evaluates on a separate task, but none was given",
        ))?;
        let mut world = self.eval_env.clone();
        let g = average_return(
            &mut world,
            task,
            self.features,
            &self.q,
            self.checked.agent().eval(),
            &mut stream.rng(),
        )?;
        self.out.eval.push(EvalPoint {
            after_episodes: done,
            average_return: g,
        });
        Ok(g)
    }

    /// Runs every episode of the configuration, evaluating on its schedule.
    pub fn run(mut self) -> Result<Learned> {
        let schedule = self.checked.config().eval.schedule.clone();
        if schedule.due(0) {
            self.evaluate()?;
        }
        for k in 1..=self.checked.config().episodes {
            self.episode()?;
            if schedule.due(k) {
                self.evaluate()?;
            }
        }
        Ok(self.finish())
    }

    /// The target's current weights.
    pub fn q(&self) -> &LinearQ {
        &self.q
    }

    /// The measurements so far.
    pub fn output(&self) -> &TransferOutput {
        &self.out
    }

    /// Ends the run: the measurements (with the method's record) and the
    /// learned weights.
    pub fn finish(self) -> Learned {
        let mut output = self.out;
        match self.explorer {
            Explorer::Epsilon(_) => {}
            Explorer::Som(a) => output.advice = Some(a.into_output()),
            Explorer::Reuse(p) => output.reuse = Some(p.into_output()),
        }
        Learned { output, q: self.q }
    }
}

/// Runs `config` to the end: [`TransferRun::new`] then
/// [`TransferRun::run`].
pub fn run<E, F, T>(
    env: E,
    features: &F,
    task: &T,
    library: SourceLibrary,
    config: &TransferConfig,
    seed: Seed,
) -> Result<Learned>
where
    E: Environment + Clone,
    F: FeatureMap<E::State>,
    T: Task<E::State>,
{
    TransferRun::new(env, features, task, library, config, seed)?.run()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::transfer::Method;
    use rl_core::features::Tabular;
    use rl_core::task::{GoalRewards, GoalTask};
    use rl_core::toy::Corridor;

    /// The weights after `episodes` epsilon-greedy episodes in a corridor
    /// of 6 cells (goal at the right end) under `rule`.
    fn learned(rule: TraceUpdate, episodes: u32) -> LinearQ {
        let task = GoalTask::new(|s: &usize| *s == 5, GoalRewards::NAVIGATION);
        let mut cfg = TransferConfig::author(Method::epsilon_greedy());
        cfg.trace_update = rule;
        cfg.episodes = episodes;
        cfg.max_steps = 200;
        cfg.eval.schedule = crate::EvalSchedule::At(vec![]);
        let none = SourceLibrary::new(vec![]).unwrap();
        let f = Tabular::new(6).unwrap();
        run(
            Corridor::new(6).unwrap(),
            &f,
            &task,
            none,
            &cfg,
            Seed::root(4),
        )
        .unwrap()
        .q
    }

    #[test]
    fn the_configured_trace_update_is_the_one_run() {
        // The author preset runs the taken-column rule; eq. 2.7 from the
        // same seed learns other weights (two actions, so traces of both
        // columns exist within an episode).
        assert_eq!(
            TransferConfig::author(Method::epsilon_greedy()).trace_update,
            TraceUpdate::TakenColumn
        );
        let (column, eligible) = (
            learned(TraceUpdate::TakenColumn, 3),
            learned(TraceUpdate::Eligible, 3),
        );
        assert_ne!(column, eligible);
        // Bit for bit repeatable.
        assert_eq!(column, learned(TraceUpdate::TakenColumn, 3));
    }
}
