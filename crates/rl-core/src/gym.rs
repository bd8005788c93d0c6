//! A Gymnasium-shaped single-task view of an environment and a task.

use crate::env::{Environment, Transition};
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
    /// A time limit ran out on this step. As in Gymnasium's `TimeLimit`,
    /// this is independent of `terminated`: reaching the goal on the last
    /// allowed step sets both.
    pub truncated: bool,
}

/// One environment and one task, seen as a classic single-task RL problem.
///
/// The flags follow Gymnasium exactly: `terminated` when the environment's
/// step [is terminated](crate::env::EpisodeStatus::is_terminated) or the
/// task's goal is reached, `truncated` when the step
/// [is truncated](crate::env::EpisodeStatus::is_truncated) (under a
/// [`TimeLimit`](crate::time_limit::TimeLimit): `elapsed >= max_steps`),
/// each regardless of the other.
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
/// assert!(!out.truncated);
///
/// // The goal on the last step a time limit allows: both flags.
/// use rl_core::time_limit::TimeLimit;
/// let env = TimeLimit::new(Corridor::new(3)?.with_start(0), 2)?;
/// let task = GoalTask::new(|s: &usize| *s == 2, GoalRewards::NAVIGATION);
/// let mut gym = SingleTask::new(env, task);
/// gym.reset(&mut rng);
/// gym.step(Corridor::RIGHT, &mut rng)?;
/// let out = gym.step(Corridor::RIGHT, &mut rng)?;
/// assert_eq!((out.terminated, out.truncated), (true, true));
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

    /// Takes an action. Reaching the task's goal terminates the episode; the
    /// episode is over when either flag is set.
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
        // Gymnasium's rule: the two flags are independent.
        let terminated = step.status.is_terminated() || self.task.is_goal(&step.state);
        let truncated = step.status.is_truncated();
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::Probability;
    use crate::seed::{RlRng, Seed};
    use crate::task::{GoalRewards, GoalTask};
    use crate::time_limit::TimeLimit;
    use crate::toy::{Corridor, SlipperyCorridor};

    type Goal = GoalTask<fn(&usize) -> bool>;

    /// A 5-cell corridor from cell 0 whose goal is cell 2, under a limit.
    fn goal_at_two(max_steps: usize) -> SingleTask<TimeLimit<Corridor>, Goal> {
        let env = TimeLimit::new(Corridor::new(5).unwrap().with_start(0), max_steps).unwrap();
        let goal: fn(&usize) -> bool = |s| *s == 2;
        SingleTask::new(env, GoalTask::new(goal, GoalRewards::NAVIGATION))
    }

    fn flags(out: &GymStep<usize>) -> (bool, bool) {
        (out.terminated, out.truncated)
    }

    #[test]
    fn goal_on_the_last_allowed_step_sets_both_flags() {
        let mut rng = Seed::root(0).rng();
        let mut gym = goal_at_two(2);
        gym.reset(&mut rng);
        assert_eq!(
            flags(&gym.step(Corridor::RIGHT, &mut rng).unwrap()),
            (false, false)
        );
        let out = gym.step(Corridor::RIGHT, &mut rng).unwrap();
        assert_eq!((out.observation, out.reward), (2, 100.0));
        assert_eq!(flags(&out), (true, true));
        // The corridor itself was still running: the task's goal and the
        // limit ended the episode together.
        assert!(matches!(
            gym.step(Corridor::RIGHT, &mut rng),
            Err(RlError::EpisodeOver)
        ));
    }

    #[test]
    fn goal_before_the_last_step_is_terminated_only() {
        let mut rng = Seed::root(0).rng();
        let mut gym = goal_at_two(3);
        gym.reset(&mut rng);
        gym.step(Corridor::RIGHT, &mut rng).unwrap();
        assert_eq!(
            flags(&gym.step(Corridor::RIGHT, &mut rng).unwrap()),
            (true, false)
        );
        assert!(matches!(
            gym.step(Corridor::RIGHT, &mut rng),
            Err(RlError::EpisodeOver)
        ));
    }

    #[test]
    fn the_plain_limit_is_truncated_only() {
        let mut rng = Seed::root(0).rng();
        let mut gym = goal_at_two(2);
        gym.reset(&mut rng);
        gym.step(Corridor::RIGHT, &mut rng).unwrap();
        let out = gym.step(Corridor::LEFT, &mut rng).unwrap();
        assert_eq!((out.observation, flags(&out)), (0, (false, true)));
        assert!(matches!(
            gym.step(Corridor::RIGHT, &mut rng),
            Err(RlError::EpisodeOver)
        ));
        // A reset starts a fresh episode with a fresh limit.
        assert_eq!(gym.reset(&mut rng), 0);
        assert_eq!(
            flags(&gym.step(Corridor::RIGHT, &mut rng).unwrap()),
            (false, false)
        );
    }

    #[test]
    fn environment_terminal_on_the_last_step_sets_both_flags() {
        // Cell 2 of a slip-free 3-cell SlipperyCorridor is terminal in the
        // environment; the task never reaches its own goal.
        let mut rng = Seed::root(0).rng();
        let run = |max_steps: usize, rng: &mut RlRng| {
            let slip = Probability::new(0.0).unwrap();
            let env = TimeLimit::new(SlipperyCorridor::new(3, slip).unwrap(), max_steps).unwrap();
            let never: fn(&usize) -> bool = |_| false;
            let mut gym = SingleTask::new(env, GoalTask::new(never, GoalRewards::NAVIGATION));
            while gym.reset(rng) != 0 {}
            gym.step(Corridor::RIGHT, rng).unwrap();
            let out = gym.step(Corridor::RIGHT, rng).unwrap();
            assert_eq!(out.observation, 2);
            flags(&out)
        };
        assert_eq!(run(2, &mut rng), (true, true));
        assert_eq!(run(3, &mut rng), (true, false));
    }
}
