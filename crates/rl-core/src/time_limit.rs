//! The time-limit wrapper: the only source of `Truncated`.

use crate::env::{Environment, EpisodeStatus, Step};
use crate::error::{Result, RlError};
use rand::Rng;

/// Ends an episode as [`EpisodeStatus::Truncated`] after `max_steps` steps.
///
/// A `Terminated` step of the inner environment passes through unchanged;
/// the wrapper itself never reports `Terminated`, because running out of
/// time says nothing about the value of the state reached.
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
        if step.status == EpisodeStatus::Running && self.elapsed >= self.max_steps {
            step.status = EpisodeStatus::Truncated;
        }
        self.done = step.status.is_done();
        Ok(step)
    }
}
