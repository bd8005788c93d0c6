//! Evolved priors for a learner (thesis section 6.3, the Baldwin effect;
//! beyond the thesis): a genotype of Algorithm 8 ([`evolve`]) encodes
//! innate action biases of a Q-learner, and the replication rule is
//! lifetime learning success.
//!
//! - [`PriorCode`]: element `e` of E means "in the states of group
//!   `e / A`, prefer action `e % A`": it adds `bonus` to the initial weight
//!   of action `e % A` on every feature of that group (`A` actions);
//!   repeated elements add up.
//! - [`lifetime`]: one lifetime of Q-learning (epsilon-greedy, episodes
//!   ending at the task's goal or after `max_steps`), from given initial
//!   weights; returns the steps of each episode (the learning curve).
//! - [`LearningSuccess`]: the replication rule: an agent replicates iff a
//!   lifetime from its priors takes at most `budget` steps in all. The
//!   lifetime's random stream is derived from the genotype, so the rule is a
//!   deterministic function of the genotype, as Algorithm 8's counts need.
//! - [`off_policy_prior`]: the ch. 3 comparison: initial weights for the
//!   task learned off policy while behaving for another task.
//!
//! ```
//! use agents::baldwin::{Lifetime, PriorCode, lifetime};
//! use rl_core::prelude::*;
//!
//! // A corridor of 8 cells, goal at the right end; one group per cell.
//! let code = PriorCode::new(2, 8, (0..8).map(|c| vec![c]).collect(), 20.0)?;
//! // "prefer RIGHT (action 1) everywhere": elements 2c + 1.
//! let priors: Vec<u32> = (0..8).map(|c| 2 * c + 1).collect();
//! let q0 = code.decode(&priors)?;
//! let life = Lifetime { alpha: 0.3, gamma: 0.9, epsilon: 0.0, episodes: 1, max_steps: 100 };
//! let task = GoalTask::new(|s: &usize| *s == 7, GoalRewards::NAVIGATION);
//! let mut env = Corridor::new(8)?.with_start(0);
//! let steps = lifetime(&mut env, &Tabular::new(8)?, &task, q0, &life, Seed::root(1))?;
//! assert_eq!(steps, vec![7]); // straight to the goal
//! # Ok::<(), agents::baldwin::BaldwinError>(())
//! ```

use std::collections::HashMap;
use std::sync::Mutex;

use evolve::ReplicationRule;
use rl_core::env::{Environment, EpisodeStatus};
use rl_core::features::FeatureMap;
use rl_core::learner::{Learner, QLearning};
use rl_core::policy::EpsilonGreedy;
use rl_core::seed::Seed;
use rl_core::task::Task;
use rl_core::value::LinearQ;
use rl_core::{ParamError, RlError};
use serde::{Deserialize, Serialize};

use crate::behaviour::{Actor, Streams};

/// Why a Baldwin run failed.
#[derive(Debug, thiserror::Error)]
pub enum BaldwinError {
    /// An error from `rl-core` (dimensions, parameters).
    #[error(transparent)]
    Rl(#[from] RlError),
    /// An error from `evolve`.
    #[error(transparent)]
    Evolve(#[from] evolve::EvolveError),
    /// A prior code that does not fit the learner.
    #[error("prior code: {0}")]
    Code(String),
}

impl From<ParamError> for BaldwinError {
    fn from(e: ParamError) -> Self {
        BaldwinError::Rl(e.into())
    }
}

/// How a genotype decodes to initial weights (see the module docs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PriorCode {
    num_actions: usize,
    dim: usize,
    groups: Vec<Vec<usize>>,
    bonus: f64,
    alphabet: Vec<u32>,
}

impl PriorCode {
    /// A code over `groups` of features (each a list of feature indices
    /// below `dim`) for `num_actions` actions, adding `bonus` per element.
    pub fn new(
        num_actions: usize,
        dim: usize,
        groups: Vec<Vec<usize>>,
        bonus: f64,
    ) -> Result<Self, BaldwinError> {
        rl_core::params::nonzero("actions", num_actions)?;
        rl_core::params::nonzero("prior groups", groups.len())?;
        if !bonus.is_finite() {
            return Err(RlError::NonFinite {
                what: "prior bonus",
                value: bonus,
            }
            .into());
        }
        if let Some(f) = groups.iter().flatten().find(|&&f| f >= dim) {
            return Err(BaldwinError::Code(format!(
                "feature {f} outside dimension {dim}"
            )));
        }
        let n = u32::try_from(groups.len() * num_actions)
            .map_err(|_| BaldwinError::Code("too many elements".into()))?;
        Ok(PriorCode {
            num_actions,
            dim,
            groups,
            bonus,
            alphabet: (0..n).collect(),
        })
    }

    /// E: the elements `0..groups * actions`.
    pub fn alphabet(&self) -> &[u32] {
        &self.alphabet
    }

    /// The (group, action) of element `e`.
    pub fn element(&self, e: u32) -> (usize, usize) {
        let e = e as usize;
        (e / self.num_actions, e % self.num_actions)
    }

    /// The initial weights of a genotype (zeros plus its biases).
    pub fn decode(&self, genotype: &[u32]) -> Result<LinearQ, BaldwinError> {
        let mut q = LinearQ::zeros(self.num_actions, self.dim)?;
        for &e in genotype {
            if e as usize >= self.alphabet.len() {
                return Err(BaldwinError::Code(format!("element {e} outside E")));
            }
            let (g, a) = self.element(e);
            for &f in &self.groups[g] {
                let i = q.index(f, a);
                q.weights_mut()[i] += self.bonus;
            }
        }
        Ok(q)
    }
}

/// One lifetime of learning: Q-learning with `alpha`, `gamma`, an
/// epsilon-greedy behaviour, `episodes` episodes of at most `max_steps`
/// steps, each ending when the task's goal is reached.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Lifetime {
    /// Step size.
    pub alpha: f64,
    /// Discount.
    pub gamma: f64,
    /// Exploration.
    pub epsilon: f64,
    /// Episodes in a lifetime.
    pub episodes: u32,
    /// Step limit of an episode.
    pub max_steps: u32,
}

/// Runs one lifetime from initial weights `q` and returns the steps of each
/// episode (`max_steps` for an episode that did not reach the goal). The
/// streams are `seed/env` and `seed/policy` ([`Streams`]).
pub fn lifetime<E, F, T>(
    env: &mut E,
    features: &F,
    task: &T,
    mut q: LinearQ,
    life: &Lifetime,
    seed: Seed,
) -> Result<Vec<u32>, BaldwinError>
where
    E: Environment,
    F: FeatureMap<E::State>,
    T: Task<E::State>,
{
    let learner = QLearning::new(life.alpha, life.gamma)?;
    let mut learner_mut = learner;
    let mut actor = Actor::new(EpsilonGreedy::new(life.epsilon)?, env.num_actions());
    let mut streams = Streams::from_seed(seed);
    let mut curve = Vec::with_capacity(life.episodes as usize);
    for _ in 0..life.episodes {
        let mut s = env.reset(&mut streams.env);
        let mut steps = 0;
        while steps < life.max_steps {
            let acted = actor.act(env, features, &q, &s, &mut streams)?;
            steps += 1;
            let reward = task.reward(&acted.transition(&s));
            let goal = task.is_goal(&acted.step.state);
            let status = if goal {
                EpisodeStatus::Terminated
            } else if steps == life.max_steps {
                EpisodeStatus::Truncated
            } else {
                EpisodeStatus::Running
            };
            learner_mut.update(&mut q, &acted.experience(reward, status))?;
            s = acted.step.state;
            if goal {
                break;
            }
        }
        curve.push(steps);
    }
    Ok(curve)
}

/// Initial weights for `task` learned off policy (ch. 3): a behaviour
/// epsilon-greedy on its own task `behaviour` learns both tasks by
/// Q-learning from the same transitions for `life.episodes` episodes (each
/// ending at the behaviour's goal or after `life.max_steps`); returns the
/// weights learned for `task`.
pub fn off_policy_prior<E, F, B, T>(
    env: &mut E,
    features: &F,
    behaviour: &B,
    task: &T,
    life: &Lifetime,
    seed: Seed,
) -> Result<LinearQ, BaldwinError>
where
    E: Environment,
    F: FeatureMap<E::State>,
    B: Task<E::State>,
    T: Task<E::State>,
{
    let mut learner = QLearning::new(life.alpha, life.gamma)?;
    let mut qb = LinearQ::zeros(env.num_actions(), features.dim())?;
    let mut qt = qb.clone();
    let mut actor = Actor::new(EpsilonGreedy::new(life.epsilon)?, env.num_actions());
    let mut streams = Streams::from_seed(seed);
    for _ in 0..life.episodes {
        let mut s = env.reset(&mut streams.env);
        for steps in 1..=life.max_steps {
            let acted = actor.act(env, features, &qb, &s, &mut streams)?;
            let t = acted.transition(&s);
            let (rb, rt) = (behaviour.reward(&t), task.reward(&t));
            let end = |goal: bool| {
                if goal {
                    EpisodeStatus::Terminated
                } else if steps == life.max_steps {
                    EpisodeStatus::Truncated
                } else {
                    EpisodeStatus::Running
                }
            };
            let b_goal = behaviour.is_goal(&acted.step.state);
            learner.update(&mut qb, &acted.experience(rb, end(b_goal)))?;
            let t_goal = task.is_goal(&acted.step.state);
            learner.update(&mut qt, &acted.experience(rt, end(t_goal)))?;
            s = acted.step.state;
            if b_goal {
                break;
            }
        }
    }
    Ok(qt)
}

/// The replication rule "lifetime learning success": a genotype replicates
/// iff a [`lifetime`] from its decoded priors takes at most `budget` steps
/// over all its episodes. The lifetime's stream is
/// `seed.index(hash of the genotype)`, so the verdict is a deterministic
/// function of the genotype; verdicts are cached.
pub struct LearningSuccess<'a, E, F, T> {
    env: E,
    features: &'a F,
    task: &'a T,
    code: &'a PriorCode,
    life: Lifetime,
    budget: u64,
    seed: Seed,
    cache: Mutex<HashMap<Vec<u32>, bool>>,
}

impl<'a, E, F, T> LearningSuccess<'a, E, F, T>
where
    E: Environment + Clone + Sync,
    F: FeatureMap<E::State> + Sync,
    T: Task<E::State> + Sync,
{
    /// The rule for `task` in (a copy of) `env` per lifetime.
    pub fn new(
        env: E,
        features: &'a F,
        task: &'a T,
        code: &'a PriorCode,
        life: Lifetime,
        budget: u64,
        seed: Seed,
    ) -> Result<Self, BaldwinError> {
        if code.dim != features.dim() || code.num_actions != env.num_actions() {
            return Err(BaldwinError::Code(format!(
                "code for {} features x {} actions, learner has {} x {}",
                code.dim,
                code.num_actions,
                features.dim(),
                env.num_actions()
            )));
        }
        QLearning::new(life.alpha, life.gamma)?;
        EpsilonGreedy::new(life.epsilon)?;
        Ok(LearningSuccess {
            env,
            features,
            task,
            code,
            life,
            budget,
            seed,
            cache: Mutex::new(HashMap::new()),
        })
    }

    /// The steps of a lifetime from `genotype`'s priors (its own stream).
    pub fn lifetime_steps(&self, genotype: &[u32]) -> Result<u64, BaldwinError> {
        let q0 = self.code.decode(genotype)?;
        let mut env = self.env.clone();
        let curve = lifetime(
            &mut env,
            self.features,
            self.task,
            q0,
            &self.life,
            self.seed.index(genotype_hash(genotype)),
        )?;
        Ok(curve.iter().map(|&s| u64::from(s)).sum())
    }

    /// Distinct genotypes judged so far.
    pub fn evaluations(&self) -> usize {
        self.cache.lock().map_or(0, |c| c.len())
    }
}

/// FNV-1a over the genotype's elements: the index of its lifetime stream.
pub fn genotype_hash(genotype: &[u32]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for e in genotype {
        for b in e.to_le_bytes() {
            h ^= u64::from(b);
            h = h.wrapping_mul(0x0100_0000_01b3);
        }
    }
    h
}

impl<E, F, T> ReplicationRule for LearningSuccess<'_, E, F, T>
where
    E: Environment + Clone + Sync,
    F: FeatureMap<E::State> + Sync,
    T: Task<E::State> + Sync,
{
    fn name(&self) -> &str {
        "lifetime learning success"
    }

    fn alphabet(&self) -> &[u32] {
        self.code.alphabet()
    }

    /// A lifetime that fails (it cannot once the rule is built: the code
    /// fits the learner) counts as no success.
    fn replicates(&self, g: &[u32]) -> bool {
        if g.is_empty() {
            return false;
        }
        if let Some(&v) = self
            .cache
            .lock()
            .ok()
            .and_then(|c| c.get(g).copied())
            .as_ref()
        {
            return v;
        }
        let ok = self.lifetime_steps(g).is_ok_and(|s| s <= self.budget);
        if let Ok(mut c) = self.cache.lock() {
            c.insert(g.to_vec(), ok);
        }
        ok
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rl_core::prelude::{Corridor, GoalRewards, GoalTask, Tabular};

    fn setup() -> (Tabular, PriorCode, Lifetime) {
        let code = PriorCode::new(2, 10, (0..10).map(|c| vec![c]).collect(), 20.0).expect("code");
        let life = Lifetime {
            alpha: 0.3,
            gamma: 0.9,
            epsilon: 0.1,
            episodes: 3,
            max_steps: 60,
        };
        (Tabular::new(10).expect("features"), code, life)
    }

    #[test]
    fn bad_codes_are_errors() {
        assert!(PriorCode::new(2, 4, vec![vec![4]], 1.0).is_err());
        assert!(PriorCode::new(0, 4, vec![vec![0]], 1.0).is_err());
        assert!(PriorCode::new(2, 4, vec![], 1.0).is_err());
        assert!(PriorCode::new(2, 4, vec![vec![0]], f64::NAN).is_err());
        let code = PriorCode::new(2, 4, vec![vec![0, 1]], 1.5).expect("code");
        assert!(code.decode(&[2]).is_err());
        let q = code.decode(&[1, 1]).expect("decode");
        assert_eq!(q.weights()[q.index(0, 1)], 3.0);
        assert_eq!(q.weights()[q.index(1, 1)], 3.0);
        assert_eq!(q.weights()[q.index(2, 1)], 0.0);
    }

    #[test]
    fn good_priors_pass_and_verdicts_are_deterministic() {
        let (features, code, life) = setup();
        let task = GoalTask::new(|s: &usize| *s == 9, GoalRewards::NAVIGATION);
        let env = Corridor::new(10).expect("corridor").with_start(0);
        let rule = LearningSuccess::new(env, &features, &task, &code, life, 40, Seed::root(3))
            .expect("rule");
        let right: Vec<u32> = (0..10).map(|c| 2 * c + 1).collect();
        let left: Vec<u32> = (0..10).map(|c| 2 * c).collect();
        assert!(rule.replicates(&right));
        assert!(!rule.replicates(&left));
        assert!(!rule.replicates(&[]));
        assert_eq!(rule.evaluations(), 2);
        assert!(rule.replicates(&right));
        assert_eq!(rule.evaluations(), 2);
        assert_eq!(
            rule.lifetime_steps(&left).ok(),
            rule.lifetime_steps(&left).ok()
        );
        // A code for another learner is refused.
        let other = PriorCode::new(3, 10, vec![vec![0]], 1.0).expect("code");
        let env = Corridor::new(10).expect("corridor");
        assert!(
            LearningSuccess::new(env, &features, &task, &other, life, 40, Seed::root(3)).is_err()
        );
    }

    #[test]
    fn off_policy_priors_learn_the_other_task() {
        let (features, _, life) = setup();
        let right = GoalTask::new(|s: &usize| *s == 9, GoalRewards::NAVIGATION);
        let left = GoalTask::new(|s: &usize| *s == 0, GoalRewards::NAVIGATION);
        let mut env = Corridor::new(10).expect("corridor").with_start(5);
        let life = Lifetime {
            episodes: 30,
            epsilon: 0.5,
            ..life
        };
        let q = off_policy_prior(&mut env, &features, &right, &left, &life, Seed::root(1))
            .expect("prior");
        // Next to the left goal, moving left is worth more.
        let x = features.features(&1).expect("x");
        let v = q.q_values(&x).expect("q");
        assert!(v[Corridor::LEFT] > v[Corridor::RIGHT], "{v:?}");
    }
}
