//! A Horde: many tasks learned off policy from one behaviour stream.
//!
//! Ch. 3 learns a primary task and every discovered auxiliary task from the
//! same experience, ch. 4 a secondary task beside the primary one, ch. 5 a
//! new task while exploring by advice. All are this loop: the behaviour picks
//! an action, the world steps once, the features of `s` and `s'` are computed
//! once, and every member ("demon", after Sutton et al.'s Horde) scores the
//! transition under its own task and updates its own value function.

use crate::env::{EpisodeStatus, Events, Transition};
use crate::error::{Result, RlError};
use crate::features::ActiveFeatures;
use crate::learner::{Experience, Learner, QLambda, QLambdaParams};
use crate::task::Task;
use crate::value::LinearQ;
use serde::{Deserialize, Serialize};

/// One task with its value function and learner.
///
/// ```
/// use rl_core::horde::Horde;
/// use rl_core::learner::QLambdaParams;
/// use rl_core::task::{GoalRewards, GoalTask};
///
/// let mut horde = Horde::new(2, 5)?;
/// let i = horde.add(GoalTask::new(|s: &usize| *s == 4, GoalRewards::NAVIGATION), QLambdaParams::new(0.3, 0.9, 0.9)?)?;
/// let demon = horde.demon(i)?;
/// assert_eq!((demon.updates, demon.mean_abs_td_error()), (0, 0.0));
/// assert_eq!(demon.q.weights(), &[0.0; 10]);
/// # Ok::<(), rl_core::RlError>(())
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Demon<T> {
    /// The task scored by this demon.
    pub task: T,
    /// Its action values.
    pub q: LinearQ,
    /// Its learner (hyperparameters and traces).
    pub learner: QLambda,
    /// TD error of the last update.
    pub last_td_error: f64,
    /// Sum of |TD error| over all updates (for ch. 3's priority by mean |delta|).
    pub abs_td_error_sum: f64,
    /// Number of updates applied.
    pub updates: u64,
}

impl<T> Demon<T> {
    /// Scores one behaviour transition under this demon's task and applies
    /// its off-policy update.
    #[inline]
    fn observe<S>(
        &mut self,
        step: &BehaviourStep<'_, S>,
        transition: &Transition<'_, S>,
    ) -> Result<()>
    where
        T: Task<S>,
    {
        let status = crate::task::task_status(self.task.is_goal(step.next_state), step.status);
        let exp = Experience {
            x: step.x,
            action: step.action,
            reward: self.task.reward(transition),
            x_next: step.x_next,
            status,
        };
        let delta = self.learner.update(&mut self.q, &exp)?;
        self.last_td_error = delta;
        self.abs_td_error_sum += delta.abs();
        self.updates += 1;
        Ok(())
    }

    /// Mean |TD error| over all updates so far (0 before the first).
    pub fn mean_abs_td_error(&self) -> f64 {
        if self.updates == 0 {
            0.0
        } else {
            self.abs_td_error_sum / self.updates as f64
        }
    }
}

/// The per-step input of [`Horde::observe`]: one behaviour transition.
///
/// ```
/// use rl_core::env::{Environment, EpisodeStatus, Events};
/// use rl_core::features::{FeatureMap, Tabular};
/// use rl_core::horde::{BehaviourStep, Horde};
/// use rl_core::learner::QLambdaParams;
/// use rl_core::seed::Seed;
/// use rl_core::task::{GoalRewards, GoalTask};
/// use rl_core::time_limit::TimeLimit;
/// use rl_core::toy::Corridor;
///
/// let f = Tabular::new(5)?;
/// let mut horde = Horde::new(2, 5)?;
/// horde.add(GoalTask::new(|s: &usize| *s == 4, GoalRewards::NAVIGATION), QLambdaParams::new(0.3, 0.9, 0.9)?)?;
/// let mut env = TimeLimit::new(Corridor::new(5)?.with_start(0), 1)?;
/// let mut rng = Seed::root(0).rng();
/// let s = env.reset(&mut rng);
/// let step = env.step(Corridor::RIGHT, &mut rng)?;
/// assert_eq!(step.status, EpisodeStatus::Truncated); // the one-step limit
/// horde.observe(&BehaviourStep {
///     state: &s, x: &f.features(&s)?, action: Corridor::RIGHT,
///     next_state: &step.state, x_next: &f.features(&step.state)?,
///     events: step.events, status: step.status,
/// })?;
/// assert_eq!(horde.demon(0)?.last_td_error, -10.0); // a step that is not the goal
/// # Ok::<(), rl_core::RlError>(())
/// ```
#[derive(Debug, Clone, Copy)]
pub struct BehaviourStep<'a, S> {
    /// The state the action was taken in.
    pub state: &'a S,
    /// Its active features.
    pub x: &'a ActiveFeatures,
    /// The behaviour's action.
    pub action: usize,
    /// The state reached.
    pub next_state: &'a S,
    /// Its active features.
    pub x_next: &'a ActiveFeatures,
    /// Events of the step.
    pub events: Events,
    /// The behaviour episode's status after the step.
    ///
    /// Pass `Truncated` when the episode ends for a reason that does not make
    /// `s'` terminal for every task (a time limit, or the primary task
    /// reaching its goal), `Terminated` (or `TerminatedAtLimit`, as a
    /// [`TimeLimit`](crate::time_limit::TimeLimit) reports it on its last
    /// step) only when the world itself ended.
    pub status: EpisodeStatus,
}

/// Many tasks, each with its own [`LinearQ`] and [`QLambda`], updated from one
/// behaviour stream.
///
/// A task whose goal `s'` is terminal for that task (no bootstrap, traces
/// cleared) while the behaviour episode goes on.
///
/// ```
/// use rl_core::env::{Environment, EpisodeStatus};
/// use rl_core::features::{FeatureMap, Tabular};
/// use rl_core::horde::{BehaviourStep, Horde};
/// use rl_core::learner::QLambdaParams;
/// use rl_core::seed::Seed;
/// use rl_core::task::{GoalRewards, GoalTask};
/// use rl_core::toy::Corridor;
///
/// let mut env = Corridor::new(6)?;
/// let features = Tabular::new(6)?;
/// let params = QLambdaParams::new(0.3, 0.9, 0.9)?;
/// let goal = |g: usize| GoalTask::new(move |s: &usize| *s == g, GoalRewards::NAVIGATION);
/// let mut horde = Horde::new(2, 6)?;
/// let left = horde.add(goal(0), params)?;
/// let right = horde.add(goal(5), params)?;
///
/// let mut rng = Seed::root(3).rng();
/// let mut s = env.reset(&mut rng);
/// let (mut x, mut x2) = (features.features(&s)?, features.features(&s)?);
/// for t in 0..2000 {
///     let a = t % 2 * (t / 7 % 2) + (1 - t % 2) * (t / 3 % 2); // an arbitrary behaviour
///     let step = env.step(a, &mut rng)?;
///     features.write(&s, &mut x)?;
///     features.write(&step.state, &mut x2)?;
///     horde.observe(&BehaviourStep {
///         state: &s, x: &x, action: a, next_state: &step.state, x_next: &x2,
///         events: step.events, status: EpisodeStatus::Running,
///     })?;
///     s = step.state;
/// }
/// // Both tasks were learned from the same stream: each prefers its own way.
/// let mid = features.features(&3)?;
/// let ql = horde.demon(left)?.q.q_values(&mid)?;
/// let qr = horde.demon(right)?.q.q_values(&mid)?;
/// assert!(ql[Corridor::LEFT] > ql[Corridor::RIGHT]);
/// assert!(qr[Corridor::RIGHT] > qr[Corridor::LEFT]);
/// # Ok::<(), rl_core::RlError>(())
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Horde<T> {
    num_actions: usize,
    dim: usize,
    demons: Vec<Demon<T>>,
}

impl<T> Horde<T> {
    /// An empty Horde over `num_actions` actions and `dim` features.
    pub fn new(num_actions: usize, dim: usize) -> Result<Self> {
        LinearQ::zeros(num_actions, dim)?; // validates the shape once
        Ok(Horde {
            num_actions,
            dim,
            demons: Vec::new(),
        })
    }

    /// Adds a task with zero-initialised weights; returns its index.
    pub fn add(&mut self, task: T, params: QLambdaParams) -> Result<usize> {
        let q = LinearQ::zeros(self.num_actions, self.dim)?;
        self.add_with_values(task, q, params)
    }

    /// Adds a task with given initial values (a prior); returns its index.
    ///
    /// ```
    /// use rl_core::horde::Horde;
    /// use rl_core::learner::QLambdaParams;
    /// use rl_core::task::{GoalRewards, GoalTask};
    /// use rl_core::value::LinearQ;
    ///
    /// let params = QLambdaParams::new(0.3, 0.9, 0.9)?;
    /// let task = |g: usize| GoalTask::new(move |s: &usize| *s == g, GoalRewards::NAVIGATION);
    /// let mut horde = Horde::new(2, 5)?;
    /// let prior = LinearQ::from_weights(2, 5, vec![1.0; 10])?; // e.g. a discovered task's values
    /// let i = horde.add_with_values(task(4), prior.clone(), params)?;
    /// assert_eq!(horde.demon(i)?.q, prior);
    /// // Values of another shape are refused.
    /// assert!(horde.add_with_values(task(3), LinearQ::zeros(3, 5)?, params).is_err());
    /// # Ok::<(), rl_core::RlError>(())
    /// ```
    pub fn add_with_values(&mut self, task: T, q: LinearQ, params: QLambdaParams) -> Result<usize> {
        if q.num_actions() != self.num_actions || q.dim() != self.dim {
            return Err(crate::DimensionError {
                what: "demon weights (num_actions * dim)",
                expected: self.num_actions * self.dim,
                actual: q.weights().len(),
            }
            .into());
        }
        let learner = QLambda::new(params, &q);
        self.demons.push(Demon {
            task,
            q,
            learner,
            last_td_error: 0.0,
            abs_td_error_sum: 0.0,
            updates: 0,
        });
        Ok(self.demons.len() - 1)
    }

    /// Number of tasks.
    pub fn len(&self) -> usize {
        self.demons.len()
    }

    /// `true` when the Horde has no task.
    pub fn is_empty(&self) -> bool {
        self.demons.is_empty()
    }

    /// Number of actions.
    pub fn num_actions(&self) -> usize {
        self.num_actions
    }

    /// Feature dimension.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// The demon at `index`.
    ///
    /// ```
    /// use rl_core::horde::Horde;
    /// use rl_core::learner::QLambdaParams;
    /// use rl_core::task::{GoalRewards, GoalTask};
    /// let mut horde = Horde::new(2, 5)?;
    /// let i = horde.add(GoalTask::new(|s: &usize| *s == 4, GoalRewards::NAVIGATION), QLambdaParams::new(0.3, 0.9, 0.9)?)?;
    /// assert_eq!(horde.demon(i)?.updates, 0);
    /// assert!(horde.demon(i + 1).is_err()); // an error, not a panic
    /// # Ok::<(), rl_core::RlError>(())
    /// ```
    pub fn demon(&self, index: usize) -> Result<&Demon<T>> {
        self.demons.get(index).ok_or(RlError::InvalidTask {
            index,
            len: self.demons.len(),
        })
    }

    /// All demons, in the order they were added.
    pub fn demons(&self) -> &[Demon<T>] {
        &self.demons
    }

    /// Mutable access to the demons' tasks and values (for example to move
    /// an auxiliary task's goal as its cluster's centroid moves). The shape
    /// of each value function must not change; `observe` reports a
    /// dimension error if it does.
    ///
    /// ```
    /// use rl_core::env::Transition;
    /// use rl_core::horde::Horde;
    /// use rl_core::learner::QLambdaParams;
    /// use rl_core::task::{GoalRewards, Task};
    ///
    /// /// Reach cell `.0`: a task whose goal can move.
    /// struct Reach(usize);
    /// impl Task<usize> for Reach {
    ///     fn reward(&self, t: &Transition<'_, usize>) -> f64 {
    ///         GoalRewards::NAVIGATION.score(self.is_goal(t.next_state), t.events)
    ///     }
    ///     fn is_goal(&self, s: &usize) -> bool { *s == self.0 }
    /// }
    /// let mut horde = Horde::new(2, 5)?;
    /// horde.add(Reach(3), QLambdaParams::new(0.3, 0.9, 0.9)?)?;
    /// horde.demons_mut()[0].task.0 = 4; // the goal moved
    /// assert!(horde.demon(0)?.task.is_goal(&4));
    /// # Ok::<(), rl_core::RlError>(())
    /// ```
    pub fn demons_mut(&mut self) -> &mut [Demon<T>] {
        &mut self.demons
    }

    /// Keeps only the demons for which `keep` returns `true`, in order
    /// (ch. 3's cap on the number of auxiliary tasks learned).
    ///
    /// ```
    /// use rl_core::horde::Horde;
    /// use rl_core::learner::QLambdaParams;
    /// use rl_core::task::{GoalRewards, GoalTask, Task};
    ///
    /// let task = |g: usize| GoalTask::new(move |s: &usize| *s == g, GoalRewards::NAVIGATION);
    /// let mut horde = Horde::new(2, 5)?;
    /// for g in 0..5 {
    ///     horde.add(task(g), QLambdaParams::new(0.3, 0.9, 0.9)?)?;
    /// }
    /// // Keep the tasks whose goal is an end of the corridor.
    /// horde.retain(|d| d.task.is_goal(&0) || d.task.is_goal(&4));
    /// assert_eq!(horde.len(), 2);
    /// # Ok::<(), rl_core::RlError>(())
    /// ```
    pub fn retain(&mut self, keep: impl FnMut(&Demon<T>) -> bool) {
        self.demons.retain(keep);
    }

    /// Forgets every demon's traces (an abandoned episode).
    pub fn reset_episode(&mut self) {
        for d in &mut self.demons {
            d.learner.reset_episode();
        }
    }

    /// [`observe`](Self::observe) with the demons split across the rayon
    /// thread pool (feature `rayon`).
    ///
    /// Each demon's update reads only the shared transition and writes only
    /// its own state, so the result is bit-identical to `observe` for any
    /// number of threads, errors included.
    #[cfg(feature = "rayon")]
    pub fn observe_parallel<S>(&mut self, step: &BehaviourStep<'_, S>) -> Result<()>
    where
        T: Task<S> + Send,
        S: Sync,
    {
        use rayon::prelude::*;
        step.x.expect_dim(self.dim)?;
        step.x_next.expect_dim(self.dim)?;
        crate::env::check_action(step.action, self.num_actions)?;
        let transition = Transition {
            state: step.state,
            action: step.action,
            next_state: step.next_state,
            events: step.events,
        };
        // Chunks amortise the fork-join cost over several demons.
        let chunk = self
            .demons
            .len()
            .div_ceil(4 * rayon::current_num_threads())
            .max(8);
        let errors: Vec<RlError> = self
            .demons
            .par_chunks_mut(chunk)
            .filter_map(|ds| observe_all(ds, step, &transition).err())
            .collect();
        match errors.into_iter().next() {
            Some(e) => Err(e),
            None => Ok(()),
        }
    }

    /// Scores one behaviour transition under every task and updates each
    /// task's values off policy. The TD errors are then in each demon's
    /// `last_td_error`.
    ///
    /// The shared inputs (dimensions, action) are checked before any demon is
    /// updated, so such an error leaves the Horde unchanged. A demon whose
    /// reward or TD error is not finite is left unchanged and its error is
    /// returned (the first, if several), while every other demon is updated.
    pub fn observe<S>(&mut self, step: &BehaviourStep<'_, S>) -> Result<()>
    where
        T: Task<S>,
    {
        step.x.expect_dim(self.dim)?;
        step.x_next.expect_dim(self.dim)?;
        crate::env::check_action(step.action, self.num_actions)?;
        let transition = Transition {
            state: step.state,
            action: step.action,
            next_state: step.next_state,
            events: step.events,
        };
        observe_all(&mut self.demons, step, &transition)
    }
}

/// Updates every demon, returning the first error: one task's bad reward
/// must not stop the others from learning.
fn observe_all<T: Task<S>, S>(
    demons: &mut [Demon<T>],
    step: &BehaviourStep<'_, S>,
    transition: &Transition<'_, S>,
) -> Result<()> {
    let mut first = Ok(());
    for d in demons {
        let r = d.observe(step, transition);
        if first.is_ok() {
            first = r;
        }
    }
    first
}
