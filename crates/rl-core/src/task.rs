//! Tasks: a reward function and a goal over an environment's transitions.

use crate::env::{Events, Transition};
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
