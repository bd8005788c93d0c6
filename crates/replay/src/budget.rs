//! The one interface a learner calls for replay, and the replay budget.
//!
//! The thesis compares replay strategies "for the same number of replay
//! updates" (Fig. 4.4, 4.7). So every strategy is driven through
//! [`Replay::replay`] with a [`ReplayBudget`] (how many stored transitions it
//! may replay now) and reports how many it actually replayed
//! ([`ReplayReport::updates`]). A comparison at equal budgets either gives
//! every strategy the same fixed budget through a [`ReplaySchedule`], or lets
//! transition-sequence replay exhaust its libraries and hands the count it
//! used to uniform and prioritized replay as their budget.
//!
//! Writing and sampling are separate concerns (border's split): buffers are
//! written through [`Replay::observe`] (or their own `push`) and sampled by
//! their own `sample_into`; `replay` composes the two with the Q-learning
//! update.

use crate::error::Result;
use crate::transition::StoredTransition;
use rl_core::LinearQ;
use rl_core::learner::QLearning;
use rl_core::seed::RlRng;
use serde::{Deserialize, Serialize};

/// How many stored transitions a strategy may replay in one call.
///
/// ```
/// use replay::ReplayBudget;
/// assert_eq!(ReplayBudget::Updates(32).limit(), Some(32));
/// assert_eq!(ReplayBudget::Exhaust.limit(), None);
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum ReplayBudget {
    /// At most this many replay updates.
    Updates(usize),
    /// Replay everything the strategy offers once (transition-sequence
    /// replay: all of `L_v`, then `L`). Strategies that sample with
    /// replacement reject it with
    /// [`ReplayError::UnboundedBudget`](crate::ReplayError::UnboundedBudget).
    Exhaust,
}

impl ReplayBudget {
    /// The number of updates allowed, or `None` for [`ReplayBudget::Exhaust`].
    pub fn limit(self) -> Option<usize> {
        match self {
            ReplayBudget::Updates(n) => Some(n),
            ReplayBudget::Exhaust => None,
        }
    }
}

/// Where in the agent's loop a replay call is made.
///
/// ```
/// use replay::{ReplayPoint, ReplaySchedule};
/// let s = ReplaySchedule::PerEpisode(500);
/// assert_eq!(s.budget_at(ReplayPoint::Step).limit(), Some(0));
/// assert_eq!(s.budget_at(ReplayPoint::EpisodeEnd).limit(), Some(500));
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum ReplayPoint {
    /// After the online update of a step.
    Step,
    /// After the last step of an episode (after [`Replay::end_episode`]).
    EpisodeEnd,
}

/// A replay budget per step or per episode.
///
/// ```
/// use replay::{ReplayPoint, ReplaySchedule};
/// let s = ReplaySchedule::PerStep(4);
/// assert_eq!(s.budget_at(ReplayPoint::Step).limit(), Some(4));
/// assert_eq!(s.budget_at(ReplayPoint::EpisodeEnd).limit(), Some(0));
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum ReplaySchedule {
    /// This many replayed transitions after every step.
    PerStep(usize),
    /// This many replayed transitions at the end of every episode.
    PerEpisode(usize),
    /// Exhaust the strategy at the end of every episode (the thesis's
    /// transition-sequence replay, Alg. 5).
    ExhaustPerEpisode,
}

impl ReplaySchedule {
    /// The budget for a call made at `point`.
    pub fn budget_at(self, point: ReplayPoint) -> ReplayBudget {
        match (self, point) {
            (ReplaySchedule::PerStep(n), ReplayPoint::Step) => ReplayBudget::Updates(n),
            (ReplaySchedule::PerEpisode(n), ReplayPoint::EpisodeEnd) => ReplayBudget::Updates(n),
            (ReplaySchedule::ExhaustPerEpisode, ReplayPoint::EpisodeEnd) => ReplayBudget::Exhaust,
            _ => ReplayBudget::Updates(0),
        }
    }
}

/// What one replay call did.
///
/// ```
/// use replay::ReplayReport;
/// let r = ReplayReport { updates: 2, sum_abs_td: 3.0 };
/// assert_eq!(r.mean_abs_td(), Some(1.5));
/// assert_eq!(ReplayReport::default().mean_abs_td(), None);
/// ```
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct ReplayReport {
    /// Number of replay updates applied.
    pub updates: usize,
    /// Sum of the |TD errors| of those updates.
    pub sum_abs_td: f64,
}

impl ReplayReport {
    /// Mean |TD error| of the replayed updates, `None` if there were none.
    pub fn mean_abs_td(&self) -> Option<f64> {
        (self.updates > 0).then(|| self.sum_abs_td / self.updates as f64)
    }

    pub(crate) fn add(&mut self, delta: f64) {
        self.updates += 1;
        self.sum_abs_td += delta.abs();
    }
}

/// A replay strategy, as a learner drives it.
///
/// The learner performs its own online update for each real transition,
/// then hands the transition and the TD error of that update to
/// [`observe`](Self::observe) (transition-sequence replay needs |delta|,
/// eq. 4.2), calls [`end_episode`](Self::end_episode) after the last step of
/// an episode, and calls [`replay`](Self::replay) whenever its schedule says
/// so. Replay applies `rl_core` Q-learning updates (eq. 2.4 / 4.7) to `q`.
///
/// The trait is object safe: randomness comes in as the workspace's one
/// generator type, [`RlRng`], so strategies can be compared behind
/// `Box<dyn Replay<S>>` (the `agents` crate does). Every seeded stream of
/// the workspace is an `RlRng` ([`rl_core::seed::Seed::rng`]).
///
/// ```
/// use replay::{Replay, ReplayBudget, StoredTransition, UniformReplay};
/// use rl_core::{EpisodeStatus, LinearQ};
/// use rl_core::features::{FeatureMap, Tabular};
/// use rl_core::learner::QLearning;
/// use rl_core::seed::Seed;
///
/// let f = Tabular::new(3)?;
/// let mut buffer = UniformReplay::new(100, 8)?;
/// let t = StoredTransition::new(1usize, f.features(&1)?, 1, 100.0, 2usize, f.features(&2)?, EpisodeStatus::Terminated)?;
/// buffer.observe(t, 0.0)?;
/// let mut q = LinearQ::zeros(2, 3)?;
/// let learner = QLearning::new(0.5, 0.9)?;
/// let report = buffer.replay(&mut q, &learner, ReplayBudget::Updates(2), &mut Seed::root(1).rng())?;
/// assert_eq!(report.updates, 2);
/// assert_eq!(q.q(&f.features(&1)?, 1)?, 75.0);
///
/// // The same through a trait object.
/// let mut boxed: Box<dyn Replay<usize>> = Box::new(UniformReplay::new(100, 8)?);
/// boxed.observe(StoredTransition::new(1usize, f.features(&1)?, 1, 100.0, 2usize, f.features(&2)?, EpisodeStatus::Terminated)?, 0.0)?;
/// assert_eq!(boxed.replay(&mut q, &learner, ReplayBudget::Updates(3), &mut Seed::root(1).rng())?.updates, 3);
/// # Ok::<(), replay::ReplayError>(())
/// ```
pub trait Replay<S> {
    /// Records a real transition and the TD error of its online update.
    fn observe(&mut self, transition: StoredTransition<S>, td_error: f64) -> Result<()>;

    /// Marks the end of an episode.
    fn end_episode(&mut self) -> Result<()>;

    /// Replays up to `budget` stored transitions into `q` with `learner`.
    fn replay(
        &mut self,
        q: &mut LinearQ,
        learner: &QLearning,
        budget: ReplayBudget,
        rng: &mut RlRng,
    ) -> Result<ReplayReport>;
}

/// The "Q-learning without experience replay" baseline: stores nothing and
/// replays nothing.
///
/// ```
/// use replay::{NoReplay, Replay, ReplayBudget};
/// use rl_core::LinearQ;
/// use rl_core::learner::QLearning;
/// let mut q = LinearQ::zeros(2, 2)?;
/// let r = Replay::<()>::replay(&mut NoReplay, &mut q, &QLearning::new(0.3, 0.9)?, ReplayBudget::Exhaust, &mut rl_core::seed::Seed::root(0).rng())?;
/// assert_eq!(r.updates, 0);
/// # Ok::<(), replay::ReplayError>(())
/// ```
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct NoReplay;

impl<S> Replay<S> for NoReplay {
    fn observe(&mut self, _transition: StoredTransition<S>, _td_error: f64) -> Result<()> {
        Ok(())
    }

    fn end_episode(&mut self) -> Result<()> {
        Ok(())
    }

    fn replay(
        &mut self,
        _q: &mut LinearQ,
        _learner: &QLearning,
        _budget: ReplayBudget,
        _rng: &mut RlRng,
    ) -> Result<ReplayReport> {
        Ok(ReplayReport::default())
    }
}
