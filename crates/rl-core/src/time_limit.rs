//! The time-limit wrapper: the only source of `Truncated` and
//! `TerminatedAtLimit`.

use crate::env::{Environment, EpisodeStatus, Step};
use crate::error::{Result, RlError};
use rand::Rng;

/// Ends an episode as [`EpisodeStatus::Truncated`] after `max_steps` steps.
///
/// A `Terminated` step of the inner environment before the limit passes
/// through unchanged; the wrapper itself never reports `Terminated`, because
/// running out of time says nothing about the value of the state reached.
/// When the inner environment terminates on the very step the limit runs
/// out, the step is [`EpisodeStatus::TerminatedAtLimit`]: terminated *and*
/// truncated, as Gymnasium's `TimeLimit` reports it (it sets `truncated`
/// whenever `elapsed >= max_episode_steps`, whatever `terminated` is).
///
/// ```
/// use rl_core::env::{Environment, EpisodeStatus};
/// use rl_core::seed::Seed;
/// use rl_core::time_limit::TimeLimit;
/// use rl_core::toy::Corridor;
///
/// let mut env = TimeLimit::new(Corridor::new(10)?, 2)?;
/// let mut rng = Seed::root(0).rng();
/// env.reset(&mut rng);
/// assert_eq!(env.step(Corridor::LEFT, &mut rng)?.status, EpisodeStatus::Running);
/// assert_eq!(env.step(Corridor::LEFT, &mut rng)?.status, EpisodeStatus::Truncated);
/// # Ok::<(), rl_core::RlError>(())
/// ```
#[derive(Debug, Clone)]
pub struct TimeLimit<E> {
    inner: E,
    max_steps: usize,
    elapsed: usize,
    done: bool,
}

impl<E: Environment> TimeLimit<E> {
    /// Wraps `inner`, truncating after `max_steps >= 1` steps.
    pub fn new(inner: E, max_steps: usize) -> Result<Self> {
        crate::params::nonzero("max_steps", max_steps)?;
        Ok(TimeLimit {
            inner,
            max_steps,
            elapsed: 0,
            done: true,
        })
    }

    /// Steps taken in the current episode.
    pub fn elapsed(&self) -> usize {
        self.elapsed
    }

    /// The step limit.
    pub fn max_steps(&self) -> usize {
        self.max_steps
    }

    /// The wrapped environment.
    pub fn inner(&self) -> &E {
        &self.inner
    }

    /// Unwraps the environment.
    pub fn into_inner(self) -> E {
        self.inner
    }
}

impl<E: Environment> Environment for TimeLimit<E> {
    type State = E::State;

    fn num_actions(&self) -> usize {
        self.inner.num_actions()
    }

    fn state(&self) -> &E::State {
        self.inner.state()
    }

    fn reset<R: Rng + ?Sized>(&mut self, rng: &mut R) -> E::State {
        self.elapsed = 0;
        self.done = false;
        self.inner.reset(rng)
    }

    fn step<R: Rng + ?Sized>(&mut self, action: usize, rng: &mut R) -> Result<Step<E::State>> {
        if self.done {
            return Err(RlError::EpisodeOver);
        }
        let mut step = self.inner.step(action, rng)?;
        self.elapsed += 1;
        if self.elapsed >= self.max_steps {
            step.status = match step.status {
                EpisodeStatus::Running => EpisodeStatus::Truncated,
                EpisodeStatus::Terminated => EpisodeStatus::TerminatedAtLimit,
                // Already cut (a nested limit) or both.
                done @ (EpisodeStatus::Truncated | EpisodeStatus::TerminatedAtLimit) => done,
            };
        }
        self.done = step.status.is_done();
        Ok(step)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::seed::Seed;
    use crate::toy::{Corridor, SlipperyCorridor};

    /// A 3-cell slip-free corridor whose cell 2 is terminal, started at 0:
    /// two steps right terminate it.
    fn terminal_corridor(max_steps: usize) -> TimeLimit<SlipperyCorridor> {
        let slip = crate::params::Probability::new(0.0).unwrap();
        TimeLimit::new(SlipperyCorridor::new(3, slip).unwrap(), max_steps).unwrap()
    }

    fn reset_at_zero<R: Rng>(env: &mut TimeLimit<SlipperyCorridor>, rng: &mut R) {
        // SlipperyCorridor starts at a random non-terminal cell (0 or 1).
        while env.reset(rng) != 0 {}
    }

    #[test]
    fn terminal_on_the_last_step_is_terminated_at_limit() {
        let mut rng = Seed::root(0).rng();
        let mut env = terminal_corridor(2);
        reset_at_zero(&mut env, &mut rng);
        assert_eq!(
            env.step(Corridor::RIGHT, &mut rng).unwrap().status,
            EpisodeStatus::Running
        );
        let last = env.step(Corridor::RIGHT, &mut rng).unwrap().status;
        assert_eq!(last, EpisodeStatus::TerminatedAtLimit);
        assert!(last.is_terminated() && last.is_truncated() && !last.bootstraps());
        assert!(matches!(
            env.step(Corridor::RIGHT, &mut rng),
            Err(RlError::EpisodeOver)
        ));
    }

    #[test]
    fn terminal_before_the_last_step_is_terminated_only() {
        let mut rng = Seed::root(0).rng();
        let mut env = terminal_corridor(3);
        reset_at_zero(&mut env, &mut rng);
        env.step(Corridor::RIGHT, &mut rng).unwrap();
        let last = env.step(Corridor::RIGHT, &mut rng).unwrap().status;
        assert_eq!(last, EpisodeStatus::Terminated);
        assert!(last.is_terminated() && !last.is_truncated());
        assert!(matches!(
            env.step(Corridor::RIGHT, &mut rng),
            Err(RlError::EpisodeOver)
        ));
    }

    #[test]
    fn running_at_the_limit_is_truncated_only() {
        let mut rng = Seed::root(0).rng();
        let mut env = terminal_corridor(2);
        reset_at_zero(&mut env, &mut rng);
        env.step(Corridor::RIGHT, &mut rng).unwrap();
        let last = env.step(Corridor::LEFT, &mut rng).unwrap().status;
        assert_eq!(last, EpisodeStatus::Truncated);
        assert!(!last.is_terminated() && last.is_truncated() && last.bootstraps());
        assert!(matches!(
            env.step(Corridor::RIGHT, &mut rng),
            Err(RlError::EpisodeOver)
        ));
    }

    #[test]
    fn nested_limits_keep_the_inner_verdict() {
        let mut rng = Seed::root(0).rng();
        // The inner limit cuts at 2; the outer one runs out on the same step.
        let slip = crate::params::Probability::new(0.0).unwrap();
        let inner = TimeLimit::new(SlipperyCorridor::new(3, slip).unwrap(), 2).unwrap();
        let mut env = TimeLimit::new(inner, 2).unwrap();
        while env.reset(&mut rng) != 0 {}
        env.step(Corridor::RIGHT, &mut rng).unwrap();
        assert_eq!(
            env.step(Corridor::RIGHT, &mut rng).unwrap().status,
            EpisodeStatus::TerminatedAtLimit
        );
        while env.reset(&mut rng) != 0 {}
        env.step(Corridor::RIGHT, &mut rng).unwrap();
        assert_eq!(
            env.step(Corridor::LEFT, &mut rng).unwrap().status,
            EpisodeStatus::Truncated
        );
    }
}
