//! A value function that learns online and from a replay strategy, behind
//! an object-safe [`Replay`], and the equal-budget rule that ties several
//! together (thesis ch. 4: strategies are compared "for the same number of
//! replay updates").

use replay::{Replay, ReplayBudget, StoredTransition};
use rl_core::learner::{Experience, QLearning};
use rl_core::seed::RlRng;
use rl_core::value::LinearQ;

use crate::config::{BudgetRule, CheckedConfig, ReplayLearnerConfig};
use crate::error::Result;

/// One replay learner: its values, its strategy, its budget rule and the
/// replay updates it made.
pub struct ReplayLearner<K> {
    name: String,
    q: LinearQ,
    replay: Box<dyn Replay<K>>,
    budget: BudgetRule,
    updates: u64,
}

impl<K> std::fmt::Debug for ReplayLearner<K> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ReplayLearner")
            .field("name", &self.name)
            .field("budget", &self.budget)
            .field("updates", &self.updates)
            .finish_non_exhaustive()
    }
}

impl<K: Clone + Eq + std::hash::Hash + 'static> ReplayLearner<K> {
    /// The learner `spec` of `checked`, with initial values over
    /// `num_actions` x `dim`.
    pub fn from_config(
        checked: &CheckedConfig,
        spec: &ReplayLearnerConfig,
        num_actions: usize,
        dim: usize,
    ) -> Result<Self> {
        Ok(ReplayLearner {
            name: spec.name.clone(),
            q: checked.initial_values(num_actions, dim)?,
            replay: spec.strategy.build()?,
            budget: spec.budget,
            updates: 0,
        })
    }

    /// Every replay learner of `checked`, in order.
    pub fn all_from_config(
        checked: &CheckedConfig,
        num_actions: usize,
        dim: usize,
    ) -> Result<Vec<Self>> {
        checked
            .config()
            .replay
            .iter()
            .map(|spec| Self::from_config(checked, spec, num_actions, dim))
            .collect()
    }
}

impl<K> ReplayLearner<K> {
    /// The online update of eq. 2.4 for `exp`, then the transition (between
    /// the replay states `state` and `next_state`) handed to the strategy
    /// with the TD error of that update (eq. 4.2 needs it). Returns the TD
    /// error.
    pub fn learn(
        &mut self,
        learner: &QLearning,
        exp: &Experience<'_>,
        state: K,
        next_state: K,
    ) -> Result<f64> {
        let td = learner.update_weighted(&mut self.q, exp, 1.0)?;
        let t = StoredTransition::from_experience(state, exp, next_state)?;
        self.replay.observe(t, td)?;
        Ok(td)
    }

    /// Ends the episode for the strategy and replays under `budget`;
    /// returns the updates made.
    pub fn end_episode(
        &mut self,
        learner: &QLearning,
        budget: ReplayBudget,
        rng: &mut RlRng,
    ) -> Result<usize> {
        self.replay.end_episode()?;
        let made = self
            .replay
            .replay(&mut self.q, learner, budget, rng)?
            .updates;
        self.updates += made as u64;
        Ok(made)
    }

    /// The name the reports use.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The learner's values.
    pub fn q(&self) -> &LinearQ {
        &self.q
    }

    /// Mutable access to the values (a greedy behaviour acts on them).
    pub fn q_mut(&mut self) -> &mut LinearQ {
        &mut self.q
    }

    /// The budget rule.
    pub fn budget_rule(&self) -> BudgetRule {
        self.budget
    }

    /// Replay updates made so far.
    pub fn updates(&self) -> u64 {
        self.updates
    }
}

/// The budget of a learner whose rule is `rule`, given the updates the
/// earlier learners made at this episode end (`made[i]` for learner `i`).
///
/// ```
/// use agents::{BudgetRule, replay_learner::budget_for};
/// use replay::ReplayBudget;
/// assert_eq!(budget_for(BudgetRule::SameAs(0), &[120]), ReplayBudget::Updates(120));
/// assert_eq!(budget_for(BudgetRule::Exhaust, &[]), ReplayBudget::Exhaust);
/// ```
///
/// A `SameAs` index that is not an earlier learner is rejected by
/// [`AgentConfig::check`](crate::AgentConfig::check); here it gives no
/// budget.
pub fn budget_for(rule: BudgetRule, made: &[usize]) -> ReplayBudget {
    match rule {
        BudgetRule::Exhaust => ReplayBudget::Exhaust,
        BudgetRule::Updates(n) => ReplayBudget::Updates(n),
        BudgetRule::SameAs(i) => ReplayBudget::Updates(made.get(i).copied().unwrap_or(0)),
    }
}

/// Ends the episode for every learner of `learners` in order, each with
/// the budget its rule gives (equal budgets: a `SameAs` learner gets what
/// its leader just made). All draw from the one `rng`, in order.
pub fn end_episode_all<K>(
    learners: &mut [ReplayLearner<K>],
    learner: &QLearning,
    rng: &mut RlRng,
) -> Result<Vec<usize>> {
    let mut made = Vec::with_capacity(learners.len());
    for l in learners.iter_mut() {
        let budget = budget_for(l.budget, &made);
        made.push(l.end_episode(learner, budget, rng)?);
    }
    Ok(made)
}
