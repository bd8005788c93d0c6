//! Environments: the dynamics of a world, separate from any task's reward.
//!
//! The thesis's MDPs share states, actions and transitions and differ only in
//! their reward (ch. 5), and ch. 3-4 learn several tasks from one behaviour
//! stream. So an [`Environment`] owns only the dynamics; a
//! [`Task`](crate::task::Task) scores a [`Transition`] and decides its own
//! goal. One step of the world can then be scored under any number of tasks.

use crate::error::Result;
use rand::Rng;
use serde::{Deserialize, Serialize};

/// Whether an episode goes on after a step.
///
/// Only [`TimeLimit`](crate::time_limit::TimeLimit) produces `Truncated`
/// and `TerminatedAtLimit` (Gymnasium's lesson: an environment that ends
/// itself *terminates*, a time limit *truncates*; when both happen on the
/// same step Gymnasium reports both). Learners bootstrap from the next state
/// on `Running` and `Truncated`, never on `Terminated` or
/// `TerminatedAtLimit`. Ask [`is_terminated`](Self::is_terminated) and
/// [`is_truncated`](Self::is_truncated) rather than comparing with one
/// variant, so that `TerminatedAtLimit` counts as both.
///
/// The serialised form is serde's unit-variant index (bincode) or name
/// (JSON); `TerminatedAtLimit` was added last, so data written before it
/// existed still reads back unchanged.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum EpisodeStatus {
    /// The episode continues.
    Running,
    /// The environment reached a terminal state: the next state has no value.
    Terminated,
    /// The episode was cut by a time limit: the next state still has a value.
    Truncated,
    /// The environment or task reached a terminal state on the very step the
    /// time limit ran out; Gymnasium reports `terminated` and `truncated`
    /// both. The next state has no value: learners treat it exactly as
    /// `Terminated`.
    TerminatedAtLimit,
}

impl EpisodeStatus {
    /// `true` unless the episode continues.
    ///
    /// ```
    /// use rl_core::env::EpisodeStatus;
    /// assert!(!EpisodeStatus::Running.is_done());
    /// assert!(EpisodeStatus::Terminated.is_done());
    /// assert!(EpisodeStatus::Truncated.is_done());
    /// assert!(EpisodeStatus::TerminatedAtLimit.is_done());
    /// ```
    #[inline]
    pub fn is_done(self) -> bool {
        !matches!(self, EpisodeStatus::Running)
    }

    /// `true` when a learner should bootstrap from the next state: the
    /// episode goes on or was only cut by a time limit.
    ///
    /// ```
    /// use rl_core::env::EpisodeStatus;
    /// assert!(EpisodeStatus::Running.bootstraps());
    /// assert!(EpisodeStatus::Truncated.bootstraps());
    /// assert!(!EpisodeStatus::Terminated.bootstraps());
    /// assert!(!EpisodeStatus::TerminatedAtLimit.bootstraps());
    /// ```
    #[inline]
    pub fn bootstraps(self) -> bool {
        !self.is_terminated()
    }

    /// `true` when the next state is terminal: Gymnasium's `terminated`
    /// flag (`Terminated` or `TerminatedAtLimit`).
    ///
    /// ```
    /// use rl_core::env::EpisodeStatus;
    /// assert!(EpisodeStatus::Terminated.is_terminated());
    /// assert!(EpisodeStatus::TerminatedAtLimit.is_terminated());
    /// assert!(!EpisodeStatus::Truncated.is_terminated());
    /// assert!(!EpisodeStatus::Running.is_terminated());
    /// ```
    #[inline]
    pub fn is_terminated(self) -> bool {
        matches!(
            self,
            EpisodeStatus::Terminated | EpisodeStatus::TerminatedAtLimit
        )
    }

    /// `true` when the time limit ran out on this step: Gymnasium's
    /// `truncated` flag (`Truncated` or `TerminatedAtLimit`).
    ///
    /// ```
    /// use rl_core::env::EpisodeStatus;
    /// assert!(EpisodeStatus::Truncated.is_truncated());
    /// assert!(EpisodeStatus::TerminatedAtLimit.is_truncated());
    /// assert!(!EpisodeStatus::Terminated.is_truncated());
    /// assert!(!EpisodeStatus::Running.is_truncated());
    /// ```
    #[inline]
    pub fn is_truncated(self) -> bool {
        matches!(
            self,
            EpisodeStatus::Truncated | EpisodeStatus::TerminatedAtLimit
        )
    }
}

/// Things that happened during a step, beyond the change of state: a small
/// bit set, so tasks can reward or punish them (the thesis's -100 per bump).
///
/// ```
/// use rl_core::env::Events;
/// let hit = Events::BUMP;
/// assert!(hit.contains(Events::BUMP));
/// assert!(!Events::NONE.contains(Events::BUMP));
/// let custom = Events::custom(5);
/// assert!(hit.union(custom).contains(custom));
/// ```
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct Events(u32);

impl Events {
    /// Nothing happened.
    pub const NONE: Events = Events(0);
    /// The agent tried to move into a wall or obstacle and was blocked.
    pub const BUMP: Events = Events(1);

    /// An environment-specific event on bit `bit` (1..=31; bit 0 is
    /// [`Events::BUMP`]). Bits above 31 wrap into range.
    pub const fn custom(bit: u8) -> Events {
        Events(1 << (bit % 32))
    }

    /// Every event of `other` is present in `self`.
    #[inline]
    pub const fn contains(self, other: Events) -> bool {
        self.0 & other.0 == other.0
    }

    /// Both sets together.
    #[inline]
    pub const fn union(self, other: Events) -> Events {
        Events(self.0 | other.0)
    }

    /// `true` when no event happened.
    #[inline]
    pub const fn is_empty(self) -> bool {
        self.0 == 0
    }
}

/// The outcome of [`Environment::step`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Step<S> {
    /// The state after the step.
    pub state: S,
    /// What happened during the step.
    pub events: Events,
    /// Whether the episode goes on.
    pub status: EpisodeStatus,
}

/// One transition `(s, a, s')` with its events, as a task sees it.
#[derive(Debug, Clone, Copy)]
pub struct Transition<'a, S> {
    /// The state the action was taken in.
    pub state: &'a S,
    /// The action taken.
    pub action: usize,
    /// The state reached.
    pub next_state: &'a S,
    /// What happened on the way.
    pub events: Events,
}

/// The dynamics of a world.
///
/// Every random choice draws from the generator passed in, so a seeded
/// stream reproduces a trajectory exactly. Implementations return
/// [`RlError::InvalidAction`](crate::RlError::InvalidAction) for an action
/// outside `0..num_actions()` and
/// [`RlError::EpisodeOver`](crate::RlError::EpisodeOver) when stepped after a
/// terminated step ([`EpisodeStatus::is_terminated`]) without a reset.
///
/// ```
/// use rl_core::env::{Environment, EpisodeStatus};
/// use rl_core::seed::Seed;
/// use rl_core::toy::Corridor;
///
/// let mut env = Corridor::new(5)?;
/// let mut rng = Seed::root(0).rng();
/// env.reset(&mut rng);
/// let step = env.step(Corridor::RIGHT, &mut rng)?;
/// assert_eq!(step.status, EpisodeStatus::Running);
/// # Ok::<(), rl_core::RlError>(())
/// ```
pub trait Environment {
    /// The full state of the world.
    type State: Clone;

    /// Number of discrete actions, numbered `0..num_actions()`.
    fn num_actions(&self) -> usize;

    /// The current state.
    fn state(&self) -> &Self::State;

    /// Starts a new episode and returns its first state.
    fn reset<R: Rng + ?Sized>(&mut self, rng: &mut R) -> Self::State;

    /// Applies `action` and returns the next state, its events and status.
    fn step<R: Rng + ?Sized>(&mut self, action: usize, rng: &mut R) -> Result<Step<Self::State>>;
}

/// Returns an [`RlError::InvalidAction`](crate::RlError::InvalidAction)
/// unless `action < num_actions`: the check every environment makes first.
#[inline]
pub fn check_action(action: usize, num_actions: usize) -> Result<()> {
    if action < num_actions {
        Ok(())
    } else {
        Err(crate::RlError::InvalidAction {
            action,
            num_actions,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::EpisodeStatus;

    /// Saved files (rl-core and replay persistence) hold statuses as
    /// bincode's unit-variant index: the old variants must keep theirs.
    #[test]
    fn serialised_variant_indices_are_stable() {
        let cfg = bincode::config::standard();
        for (status, index) in [
            (EpisodeStatus::Running, 0u8),
            (EpisodeStatus::Terminated, 1),
            (EpisodeStatus::Truncated, 2),
            (EpisodeStatus::TerminatedAtLimit, 3),
        ] {
            let bytes = bincode::serde::encode_to_vec(status, cfg).unwrap();
            assert_eq!(bytes, [index], "{status:?}");
            let (back, n): (EpisodeStatus, usize) =
                bincode::serde::decode_from_slice(&bytes, cfg).unwrap();
            assert_eq!((back, n), (status, 1));
        }
        assert!(bincode::serde::decode_from_slice::<EpisodeStatus, _>(&[4], cfg).is_err());
    }
}
