//! Evaluation by greedy roll-outs (thesis eq. 3.6) and the summary Ge.
//!
//! The behaviour policy says little about how well an off-policy target has
//! been learned, so the thesis evaluates each task after every episode by
//! separate runs: from `n_trials` random non-goal starts, `n_ga` greedy
//! actions each, summing the task's reward. The roll-out does *not* stop at
//! the goal: an agent that holds at the goal keeps collecting the goal
//! reward, which is why the thesis's returns reach about 3000.

use crate::env::{Environment, Transition};
use crate::error::{Result, RlError};
use crate::features::{ActiveFeatures, FeatureMap};
use crate::params::nonzero;
use crate::policy::greedy;
use crate::task::Task;
use crate::value::LinearQ;
use rand::Rng;
use serde::{Deserialize, Serialize};

/// Parameters of eq. 3.6.
///
/// ```
/// use rl_core::eval::EvalParams;
/// let p = EvalParams::new(20, 50)?;
/// assert_eq!((p.n_trials(), p.n_greedy()), (20, 50));
/// assert_eq!(EvalParams::thesis(), EvalParams::new(100, 100)?);
/// assert!(EvalParams::new(0, 100).is_err());
/// // Give up sooner when looking for a non-goal start state.
/// assert!(p.max_start_attempts(100).is_ok());
/// assert!(p.max_start_attempts(0).is_err());
/// # Ok::<(), rl_core::RlError>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct EvalParams {
    n_trials: usize,
    n_greedy: usize,
    max_start_attempts: usize,
}

impl EvalParams {
    /// `n_trials` trials of `n_greedy` greedy actions (the thesis uses 100 and 100).
    pub fn new(n_trials: usize, n_greedy: usize) -> Result<Self> {
        Ok(EvalParams {
            n_trials: nonzero("n_trials", n_trials)?,
            n_greedy: nonzero("n_ga", n_greedy)?,
            max_start_attempts: 10_000,
        })
    }

    /// The thesis's setting: 100 trials of 100 greedy actions.
    pub fn thesis() -> Self {
        EvalParams {
            n_trials: 100,
            n_greedy: 100,
            max_start_attempts: 10_000,
        }
    }

    /// How many resets to try before giving up on finding a non-goal start.
    pub fn max_start_attempts(mut self, attempts: usize) -> Result<Self> {
        self.max_start_attempts = nonzero("max_start_attempts", attempts)?;
        Ok(self)
    }

    /// Number of trials.
    pub fn n_trials(&self) -> usize {
        self.n_trials
    }

    /// Greedy actions per trial.
    pub fn n_greedy(&self) -> usize {
        self.n_greedy
    }
}

/// Resets `env` until its state is not a goal of `task`.
///
/// ```
/// use rl_core::eval::non_goal_start;
/// use rl_core::seed::Seed;
/// use rl_core::task::{GoalRewards, GoalTask};
/// use rl_core::toy::Corridor;
///
/// let task = GoalTask::new(|s: &usize| *s == 0, GoalRewards::NAVIGATION);
/// let mut rng = Seed::root(0).rng();
/// let mut env = Corridor::new(2)?; // starts in cell 0 or 1
/// for _ in 0..10 {
///     assert_eq!(non_goal_start(&mut env, &task, 1000, &mut rng)?, 1);
/// }
/// // A world that always starts at the goal has no non-goal start.
/// let mut stuck = Corridor::new(2)?.with_start(0);
/// assert!(non_goal_start(&mut stuck, &task, 5, &mut rng).is_err());
/// # Ok::<(), rl_core::RlError>(())
/// ```
pub fn non_goal_start<E, T, R>(
    env: &mut E,
    task: &T,
    max_attempts: usize,
    rng: &mut R,
) -> Result<E::State>
where
    E: Environment,
    T: Task<E::State> + ?Sized,
    R: Rng + ?Sized,
{
    for _ in 0..max_attempts {
        let s = env.reset(rng);
        if !task.is_goal(&s) {
            return Ok(s);
        }
    }
    Err(RlError::NoStartState {
        attempts: max_attempts,
    })
}

/// The average return `g_k` of eq. 3.6 for the greedy policy of `q` on `task`.
///
/// Ties between greedy actions are broken at random from `rng`. If the
/// environment itself ends a trial early (any
/// [done](crate::env::EpisodeStatus::is_done) step), the trial's remaining
/// rewards are zero: the thesis's worlds never end on their own during
/// evaluation, and continuing past a terminal state is undefined.
///
/// ```
/// use rl_core::eval::{average_return, EvalParams};
/// use rl_core::features::Tabular;
/// use rl_core::seed::Seed;
/// use rl_core::task::{GoalRewards, GoalTask};
/// use rl_core::toy::Corridor;
/// use rl_core::value::LinearQ;
///
/// // A hand-made policy for "reach cell 4 of 5": always move right.
/// let mut q = LinearQ::zeros(2, 5)?;
/// for cell in 0..5 {
///     let i = q.index(cell, Corridor::RIGHT);
///     q.weights_mut()[i] = 1.0;
/// }
/// let task = GoalTask::new(|s: &usize| *s == 4, GoalRewards { goal: 1.0, bump: 1.0, step: 0.0 });
/// let mut env = Corridor::new(5)?;
/// let g = average_return(&mut env, &task, &Tabular::new(5)?, &q, EvalParams::new(20, 10)?, &mut Seed::root(0).rng())?;
/// // From start c < 4 the goal is reached after 4 - c steps, then every
/// // blocked step right stays on it and keeps scoring 1.
/// assert!(g >= 7.0 && g <= 10.0);
/// # Ok::<(), rl_core::RlError>(())
/// ```
pub fn average_return<E, T, F, R>(
    env: &mut E,
    task: &T,
    features: &F,
    q: &LinearQ,
    params: EvalParams,
    rng: &mut R,
) -> Result<f64>
where
    E: Environment,
    T: Task<E::State> + ?Sized,
    F: FeatureMap<E::State> + ?Sized,
    R: Rng + ?Sized,
{
    let mut x = ActiveFeatures::new(features.dim());
    let mut qv = vec![0.0; q.num_actions()];
    let mut total = 0.0;
    for _ in 0..params.n_trials {
        let mut s = non_goal_start(env, task, params.max_start_attempts, rng)?;
        for _ in 0..params.n_greedy {
            features.write(&s, &mut x)?;
            q.q_values_into(&x, &mut qv)?;
            let a = greedy(&qv, rng)?;
            let step = env.step(a, rng)?;
            total += task.reward(&Transition {
                state: &s,
                action: a,
                next_state: &step.state,
                events: step.events,
            });
            let done = step.status.is_done();
            s = step.state;
            if done {
                break;
            }
        }
    }
    Ok(total / params.n_trials as f64)
}

/// `Ge`: the mean of the per-episode average returns `g_k` (ch. 4).
/// `None` for no episodes.
///
/// ```
/// assert_eq!(rl_core::eval::ge(&[1.0, 2.0, 6.0]), Some(3.0));
/// assert_eq!(rl_core::eval::ge(&[]), None);
/// ```
pub fn ge(returns: &[f64]) -> Option<f64> {
    if returns.is_empty() {
        None
    } else {
        Some(returns.iter().sum::<f64>() / returns.len() as f64)
    }
}

/// Greedy steps from the state `env` is in (typically just reset) until
/// `task`'s goal is reached, or `None` if it is not reached within `max_steps` (Fig. 3.6's
/// "initial steps to goal").
///
/// ```
/// use rl_core::env::Environment;
/// use rl_core::eval::steps_to_goal;
/// use rl_core::features::Tabular;
/// use rl_core::seed::Seed;
/// use rl_core::task::{GoalRewards, GoalTask};
/// use rl_core::toy::Corridor;
/// use rl_core::value::LinearQ;
///
/// let task = GoalTask::new(|s: &usize| *s == 4, GoalRewards::NAVIGATION);
/// let mut right = LinearQ::zeros(2, 5)?; // a policy that always moves right
/// for cell in 0..5 {
///     let i = right.index(cell, Corridor::RIGHT);
///     right.weights_mut()[i] = 1.0;
/// }
/// let mut rng = Seed::root(0).rng();
/// let mut env = Corridor::new(5)?.with_start(1);
/// env.reset(&mut rng);
/// assert_eq!(steps_to_goal(&mut env, &task, &Tabular::new(5)?, &right, 10, &mut rng)?, Some(3));
/// env.reset(&mut rng);
/// assert_eq!(steps_to_goal(&mut env, &task, &Tabular::new(5)?, &right, 2, &mut rng)?, None);
/// # Ok::<(), rl_core::RlError>(())
/// ```
pub fn steps_to_goal<E, T, F, R>(
    env: &mut E,
    task: &T,
    features: &F,
    q: &LinearQ,
    max_steps: usize,
    rng: &mut R,
) -> Result<Option<usize>>
where
    E: Environment,
    T: Task<E::State> + ?Sized,
    F: FeatureMap<E::State> + ?Sized,
    R: Rng + ?Sized,
{
    let mut x = ActiveFeatures::new(features.dim());
    let mut qv = vec![0.0; q.num_actions()];
    let mut s = env.state().clone();
    for t in 0..max_steps {
        if task.is_goal(&s) {
            return Ok(Some(t));
        }
        features.write(&s, &mut x)?;
        q.q_values_into(&x, &mut qv)?;
        let a = greedy(&qv, rng)?;
        let step = env.step(a, rng)?;
        s = step.state;
        if step.status.is_done() && !task.is_goal(&s) {
            return Ok(None);
        }
    }
    Ok(task.is_goal(&s).then_some(max_steps))
}
