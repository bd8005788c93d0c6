//! The stored transition: what every buffer and sequence holds.

use crate::error::{ReplayError, Result};
use rl_core::EpisodeStatus;
use rl_core::features::ActiveFeatures;
use rl_core::learner::Experience;
use serde::{Deserialize, Serialize};

/// One transition `(s, x(s), a, r, s', x(s'), status)` as replay stores it.
///
/// The state type `S` is generic: tabular worlds keep the raw state (so that
/// transition-sequence replay can intersect state trajectories exactly,
/// Alg. 4), linear worlds may keep `S = ()` and intersect by features. The
/// features are stored because replay applies the linear Q-learning update
/// (eq. 2.4 / 4.7) to them. `status` is the status *for the task being
/// learned*: `Terminated` means "do not bootstrap" (the terminal flag),
/// `Truncated` bootstraps.
///
/// ```
/// use replay::StoredTransition;
/// use rl_core::EpisodeStatus;
/// use rl_core::features::{FeatureMap, Tabular};
///
/// let f = Tabular::new(5)?;
/// let t = StoredTransition::new(3usize, f.features(&3)?, 1, 100.0, 4usize, f.features(&4)?, EpisodeStatus::Terminated)?;
/// assert_eq!(t.experience().reward, 100.0);
/// # Ok::<(), replay::ReplayError>(())
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StoredTransition<S = ()> {
    /// The state the action was taken in.
    pub state: S,
    /// Active features of `state`.
    pub x: ActiveFeatures,
    /// The action taken.
    pub action: usize,
    /// The task's reward.
    pub reward: f64,
    /// The state reached.
    pub next_state: S,
    /// Active features of `next_state`.
    pub x_next: ActiveFeatures,
    /// The episode's status for the task after the step.
    pub status: EpisodeStatus,
}

/// Indices in range and distinct, without allocating (this runs on every
/// push; active sets are tiny, so the quadratic scan is the fast one).
fn check_indices(x: &ActiveFeatures) -> Result<()> {
    let idx = x.indices();
    for (k, &i) in idx.iter().enumerate() {
        if i as usize >= x.dim() {
            return Err(ReplayError::from(rl_core::RlError::InvalidFeature {
                index: i as usize,
                dim: x.dim(),
            }));
        }
        if idx[..k].contains(&i) {
            return Err(rl_core::RlError::DuplicateFeature { index: i as usize }.into());
        }
    }
    Ok(())
}

impl<S> StoredTransition<S> {
    /// A checked transition: finite reward, both feature buffers of the same
    /// dimension.
    pub fn new(
        state: S,
        x: ActiveFeatures,
        action: usize,
        reward: f64,
        next_state: S,
        x_next: ActiveFeatures,
        status: EpisodeStatus,
    ) -> Result<Self> {
        let t = StoredTransition {
            state,
            x,
            action,
            reward,
            next_state,
            x_next,
            status,
        };
        t.check()?;
        Ok(t)
    }

    /// The transition that `experience` describes, between the states
    /// `state` and `next_state` (copies of the feature buffers are kept).
    /// Checked as [`new`](Self::new) checks.
    ///
    /// ```
    /// use replay::StoredTransition;
    /// use rl_core::EpisodeStatus;
    /// use rl_core::features::{FeatureMap, Tabular};
    /// use rl_core::learner::Experience;
    ///
    /// let f = Tabular::new(5)?;
    /// let (x, x_next) = (f.features(&3)?, f.features(&4)?);
    /// let e = Experience { x: &x, action: 1, reward: 100.0, x_next: &x_next, status: EpisodeStatus::Terminated };
    /// let t = StoredTransition::from_experience(3usize, &e, 4usize)?;
    /// assert_eq!((t.action, t.reward, t.x_next.indices()), (1, 100.0, x_next.indices()));
    /// # Ok::<(), replay::ReplayError>(())
    /// ```
    pub fn from_experience(state: S, experience: &Experience<'_>, next_state: S) -> Result<Self> {
        Self::new(
            state,
            experience.x.clone(),
            experience.action,
            experience.reward,
            next_state,
            experience.x_next.clone(),
            experience.status,
        )
    }

    /// Checks the invariants [`new`](Self::new) enforces, plus that every
    /// feature index is in range and distinct (a deserialised
    /// `ActiveFeatures` is not checked by `rl-core`, and `LinearQ` trusts
    /// indices once the dimension matches).
    ///
    /// ```
    /// use replay::StoredTransition;
    /// use rl_core::EpisodeStatus;
    /// use rl_core::features::ActiveFeatures;
    /// let x = ActiveFeatures::from_indices(3, [0])?;
    /// let mut t = StoredTransition::new((), x.clone(), 0, 1.0, (), x, EpisodeStatus::Running)?;
    /// t.reward = f64::NAN;
    /// assert!(t.check().is_err());
    /// # Ok::<(), replay::ReplayError>(())
    /// ```
    pub fn check(&self) -> Result<()> {
        if !self.reward.is_finite() {
            return Err(rl_core::RlError::NonFinite {
                what: "reward",
                value: self.reward,
            }
            .into());
        }
        self.x_next
            .expect_dim(self.x.dim())
            .map_err(rl_core::RlError::from)?;
        for x in [&self.x, &self.x_next] {
            check_indices(x)?;
        }
        Ok(())
    }

    /// The transition as a learner sees it.
    ///
    /// ```
    /// use replay::StoredTransition;
    /// use rl_core::EpisodeStatus;
    /// use rl_core::features::ActiveFeatures;
    /// let x = ActiveFeatures::from_indices(3, [2])?;
    /// let t = StoredTransition::new((), x.clone(), 1, -10.0, (), x, EpisodeStatus::Running)?;
    /// assert_eq!(t.experience().action, 1);
    /// # Ok::<(), replay::ReplayError>(())
    /// ```
    #[inline]
    pub fn experience(&self) -> Experience<'_> {
        Experience {
            x: &self.x,
            action: self.action,
            reward: self.reward,
            x_next: &self.x_next,
            status: self.status,
        }
    }
}
