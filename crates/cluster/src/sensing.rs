//! Tasks over world states defined by what is sensed: a [`Sensor`] reads
//! the environment-feature vector `F_e` off a state, and a [`FeatureGoal`]
//! is the task "reach a state whose `F_e` matches a pattern" (the primary
//! task's `psi`, or a discovered task's rounded centroid `phi`), so that a
//! discovered task's values can be evaluated and reused in the world
//! itself.

use rl_core::Transition;
use rl_core::task::{GoalRewards, Task};

use crate::pattern::FeaturePattern;

/// Reads the environment-feature vector `F_e` (what Algorithm 1
/// clusters) off a world state.
///
/// ```
/// use cluster::sensing::Sensor;
/// struct Fe;
/// impl Sensor<[f64; 2]> for Fe {
///     fn sense<'s>(&self, s: &'s [f64; 2]) -> &'s [f64] { s }
/// }
/// assert_eq!(Fe.sense(&[1.0, 0.0]), &[1.0, 0.0]);
/// ```
pub trait Sensor<S> {
    /// `F_e` of `state`.
    fn sense<'s>(&self, state: &'s S) -> &'s [f64];
}

/// A task over world states: reach a state whose sensed features match
/// `pattern`, scored by `rewards`.
///
/// ```
/// use cluster::pattern::{FeaturePattern, Want};
/// use cluster::sensing::{FeatureGoal, Sensor};
/// use rl_core::task::{GoalRewards, Task};
///
/// #[derive(Clone, Copy)]
/// struct Fe;
/// impl Sensor<[f64; 2]> for Fe {
///     fn sense<'s>(&self, s: &'s [f64; 2]) -> &'s [f64] { s }
/// }
/// let light = FeatureGoal {
///     pattern: FeaturePattern::new(vec![Want::On, Want::DontCare]),
///     rewards: GoalRewards::NAVIGATION,
///     sensor: Fe,
/// };
/// assert!(light.is_goal(&[1.0, 0.0]) && !light.is_goal(&[0.0, 1.0]));
/// ```
#[derive(Debug, Clone)]
pub struct FeatureGoal<Se> {
    /// The goal pattern.
    pub pattern: FeaturePattern,
    /// Goal, bump and step rewards.
    pub rewards: GoalRewards,
    /// How a state is sensed.
    pub sensor: Se,
}

impl<S, Se: Sensor<S>> Task<S> for FeatureGoal<Se> {
    fn reward(&self, t: &Transition<'_, S>) -> f64 {
        self.rewards.score(self.is_goal(t.next_state), t.events)
    }

    fn is_goal(&self, s: &S) -> bool {
        self.pattern.matches(self.sensor.sense(s))
    }
}
