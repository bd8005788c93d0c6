//! Tasks: a reward function and a goal over an environment's transitions.

use crate::env::{EpisodeStatus, Events, Transition};
use serde::{Deserialize, Serialize};

/// The reward and goal of one task.
///
/// A transition whose next state is a goal is terminal *for this task*
/// (no bootstrapping from the goal) even when the behaviour episode goes on,
/// which is how the thesis learns auxiliary and secondary tasks off policy.
pub trait Task<S> {
    /// The reward of one transition.
    fn reward(&self, t: &Transition<'_, S>) -> f64;

    /// Whether `state` is a goal of this task.
    fn is_goal(&self, state: &S) -> bool;
}

/// The status of one step *for a task*: terminal at the task's own goal,
/// otherwise the behaviour episode's status (see [`behaviour_status`]).
///
/// This is the rule that lets one behaviour stream teach many tasks off
/// policy (ch. 3 and 4): reaching a task's goal ends nothing but that task's
/// return (no bootstrap from its goal, Experience's `Terminated`), and when
/// the behaviour episode ends anywhere else the task bootstraps from `s'`
/// (`Truncated`), because `s'` still has a value for it.
///
/// ```
/// use rl_core::EpisodeStatus::{Running, Terminated, Truncated};
/// use rl_core::task::task_status;
/// assert_eq!(task_status(true, Running), Terminated);
/// assert_eq!(task_status(false, Running), Running);
/// assert_eq!(task_status(false, Truncated), Truncated);
/// ```
#[inline]
pub fn task_status(reached_goal: bool, behaviour: EpisodeStatus) -> EpisodeStatus {
    if reached_goal {
        EpisodeStatus::Terminated
    } else {
        behaviour
    }
}

/// The status of the behaviour episode after a step, as every other task
/// sees it: the behaviour episode also ends when the behaviour's own task
/// reaches its goal, which for the other tasks is a cut (`Truncated`), not a
/// terminal state. A world that ended the episode keeps its status.
///
/// ```
/// use rl_core::EpisodeStatus::{Running, Terminated, Truncated};
/// use rl_core::task::{behaviour_status, task_status};
/// // The behaviour (primary) task reached its goal: a secondary task that
/// // did not reach its own bootstraps from s'.
/// assert_eq!(task_status(false, behaviour_status(true, Running)), Truncated);
/// assert_eq!(behaviour_status(false, Running), Running);
/// assert_eq!(behaviour_status(true, Terminated), Terminated);
/// ```
#[inline]
pub fn behaviour_status(behaviour_goal_reached: bool, world: EpisodeStatus) -> EpisodeStatus {
    if behaviour_goal_reached && world == EpisodeStatus::Running {
        EpisodeStatus::Truncated
    } else {
        world
    }
}

impl<S, T: Task<S> + ?Sized> Task<S> for Box<T> {
    fn reward(&self, t: &Transition<'_, S>) -> f64 {
        (**self).reward(t)
    }
    fn is_goal(&self, state: &S) -> bool {
        (**self).is_goal(state)
    }
}

impl<S, T: Task<S> + ?Sized> Task<S> for &T {
    fn reward(&self, t: &Transition<'_, S>) -> f64 {
        (**self).reward(t)
    }
    fn is_goal(&self, state: &S) -> bool {
        (**self).is_goal(state)
    }
}

/// The reward structure the thesis uses for navigation tasks: a high reward
/// on reaching the goal, a penalty for a bump, a living penalty otherwise
/// (ch. 4: +100, -100, -10; mountain car: +100, no bumps, -1).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GoalRewards {
    /// Reward for a transition into a goal state.
    pub goal: f64,
    /// Reward for a blocked move that did not reach the goal.
    pub bump: f64,
    /// Reward for any other transition.
    pub step: f64,
}

impl GoalRewards {
    /// The ch. 4 navigation rewards: +100 goal, -100 bump, -10 otherwise.
    pub const NAVIGATION: GoalRewards = GoalRewards {
        goal: 100.0,
        bump: -100.0,
        step: -10.0,
    };

    /// The reward for reaching (or not) the goal with the given events.
    #[inline]
    pub fn score(&self, reached_goal: bool, events: Events) -> f64 {
        if reached_goal {
            self.goal
        } else if events.contains(Events::BUMP) {
            self.bump
        } else {
            self.step
        }
    }
}

/// A task defined by a goal predicate over states and [`GoalRewards`].
///
/// ```
/// use rl_core::env::{Events, Transition};
/// use rl_core::task::{GoalRewards, GoalTask, Task};
///
/// let task = GoalTask::new(|s: &usize| *s == 4, GoalRewards::NAVIGATION);
/// let t = Transition { state: &3, action: 1, next_state: &4, events: Events::NONE };
/// assert_eq!(task.reward(&t), 100.0);
/// assert!(task.is_goal(&4));
/// ```
#[derive(Clone)]
pub struct GoalTask<F> {
    is_goal: F,
    rewards: GoalRewards,
}

impl<F> GoalTask<F> {
    /// A task whose goal states satisfy `is_goal`.
    pub fn new(is_goal: F, rewards: GoalRewards) -> Self {
        GoalTask { is_goal, rewards }
    }

    /// The reward structure.
    pub fn rewards(&self) -> GoalRewards {
        self.rewards
    }
}

impl<S, F: Fn(&S) -> bool> Task<S> for GoalTask<F> {
    fn reward(&self, t: &Transition<'_, S>) -> f64 {
        self.rewards.score((self.is_goal)(t.next_state), t.events)
    }
    fn is_goal(&self, state: &S) -> bool {
        (self.is_goal)(state)
    }
}
