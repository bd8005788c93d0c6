//! A Gymnasium-shaped single-task view of an environment and a task.

use crate::env::{Environment, EpisodeStatus, Transition};
use crate::error::{Result, RlError};
use crate::task::Task;
use rand::Rng;

/// What [`SingleTask::step`] returns, shaped like Gymnasium's
/// `(observation, reward, terminated, truncated, info)`.
#[derive(Debug, Clone, PartialEq)]
pub struct GymStep<S> {
    /// The next observation (the full state).
    pub observation: S,
    /// The task's reward for the transition.
    pub reward: f64,
    /// The environment terminated or the task's goal was reached.
    pub terminated: bool,
    /// A time limit cut the episode.
    pub truncated: bool,
}

/// One environment and one task, seen as a classic single-task RL problem.
///
/// ```
/// use rl_core::gym::SingleTask;
/// use rl_core::seed::Seed;
/// use rl_core::task::{GoalRewards, GoalTask};
/// use rl_core::toy::Corridor;
///
/// let env = Corridor::new(3)?.with_start(1);
/// let task = GoalTask::new(|s: &usize| *s == 2, GoalRewards::NAVIGATION);
/// let mut gym = SingleTask::new(env, task);
/// let mut rng = Seed::root(0).rng();
/// let obs = gym.reset(&mut rng);
/// assert_eq!(obs, 1);
/// let out = gym.step(Corridor::RIGHT, &mut rng)?;
/// assert_eq!((out.observation, out.reward, out.terminated), (2, 100.0, true));
/// # Ok::<(), rl_core::RlError>(())
/// ```
#[derive(Debug, Clone)]
pub struct SingleTask<E, T> {
    env: E,
    task: T,
    done: bool,
}

impl<E: Environment, T: Task<E::State>> SingleTask<E, T> {
    /// Pairs an environment with a task.
    pub fn new(env: E, task: T) -> Self {
        SingleTask {
            env,
            task,
            done: true,
        }
    }

    /// Starts an episode and returns the first observation.
    pub fn reset<R: Rng + ?Sized>(&mut self, rng: &mut R) -> E::State {
        self.done = false;
        self.env.reset(rng)
    }

    /// Takes an action. Reaching the task's goal terminates the episode.
    pub fn step<R: Rng + ?Sized>(
        &mut self,
        action: usize,
        rng: &mut R,
    ) -> Result<GymStep<E::State>> {
        if self.done {
            return Err(RlError::EpisodeOver);
        }
        let before = self.env.state().clone();
        let step = self.env.step(action, rng)?;
        let transition = Transition {
            state: &before,
            action,
            next_state: &step.state,
            events: step.events,
        };
        let reward = self.task.reward(&transition);
        let terminated = step.status == EpisodeStatus::Terminated || self.task.is_goal(&step.state);
        let truncated = !terminated && step.status == EpisodeStatus::Truncated;
        self.done = terminated || truncated;
        Ok(GymStep {
            observation: step.state,
            reward,
            terminated,
            truncated,
        })
    }

    /// Number of actions.
    pub fn num_actions(&self) -> usize {
        self.env.num_actions()
    }

    /// The environment.
    pub fn env(&self) -> &E {
        &self.env
    }

    /// The task.
    pub fn task(&self) -> &T {
        &self.task
    }
}
