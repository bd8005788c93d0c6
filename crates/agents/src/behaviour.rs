//! The behaviour side of an agent: its random streams and one
//! epsilon-greedy step in the world.

use rl_core::env::{Environment, EpisodeStatus, Step, Transition};
use rl_core::features::{ActiveFeatures, FeatureMap};
use rl_core::learner::Experience;
use rl_core::policy::{EpsilonGreedy, Policy};
use rl_core::seed::{RlRng, Seed};
use rl_core::value::LinearQ;

/// The independent random streams of one agent, derived from its seed:
/// the world's (starts and transitions), the behaviour policy's and the
/// replay strategies'. Keeping them apart means a change in one consumer
/// (say, replay sampling) never shifts the others' numbers.
#[derive(Debug, Clone)]
pub struct Streams {
    /// Starts and transitions: `seed/env`.
    pub env: RlRng,
    /// Action choices: `seed/policy`.
    pub policy: RlRng,
    /// Replay sampling: `seed/replay`.
    pub replay: RlRng,
}

impl Streams {
    /// The streams `seed/env`, `seed/policy` and `seed/replay`.
    ///
    /// ```
    /// use agents::Streams;
    /// use rl_core::seed::Seed;
    /// let a = Streams::from_seed(Seed::root(1));
    /// assert_eq!(a.env, Seed::root(1).child("env").rng());
    /// ```
    pub fn from_seed(seed: Seed) -> Self {
        Streams {
            env: seed.child("env").rng(),
            policy: seed.child("policy").rng(),
            replay: seed.child("replay").rng(),
        }
    }
}

/// One behaviour step: the features of the state acted in, the action, what
/// the world did and the features of the next state.
#[derive(Debug, Clone)]
pub struct Acted<S> {
    /// Features of the state acted in.
    pub x: ActiveFeatures,
    /// The action.
    pub action: usize,
    /// What the world did.
    pub step: Step<S>,
    /// Features of the next state.
    pub x_next: ActiveFeatures,
}

impl<S> Acted<S> {
    /// The transition from `state` (the state acted in), for a task's
    /// reward.
    pub fn transition<'a>(&'a self, state: &'a S) -> Transition<'a, S> {
        Transition {
            state,
            action: self.action,
            next_state: &self.step.state,
            events: self.step.events,
        }
    }

    /// The step as a learner sees it under a task with `reward` and
    /// `status` (that task's status, see [`rl_core::task::task_status`]).
    pub fn experience(&self, reward: f64, status: EpisodeStatus) -> Experience<'_> {
        Experience {
            x: &self.x,
            action: self.action,
            reward,
            x_next: &self.x_next,
            status,
        }
    }
}

/// An epsilon-greedy behaviour with a reusable buffer of action values.
#[derive(Debug, Clone)]
pub struct Actor {
    policy: EpsilonGreedy,
    qv: Vec<f64>,
}

impl Actor {
    /// Acts by `policy` over `num_actions` actions.
    pub fn new(policy: EpsilonGreedy, num_actions: usize) -> Self {
        Actor {
            policy,
            qv: vec![0.0; num_actions],
        }
    }

    /// One step from `s`: features, an action chosen on `q` (policy
    /// stream), the world's step (env stream), the next features.
    ///
    /// ```
    /// use agents::{Actor, Streams};
    /// use rl_core::prelude::*;
    ///
    /// let mut world = Corridor::new(5)?;
    /// let f = Tabular::new(5)?;
    /// let q = LinearQ::zeros(2, 5)?;
    /// let mut streams = Streams::from_seed(Seed::root(3));
    /// let s = world.reset(&mut streams.env);
    /// let mut actor = Actor::new(EpsilonGreedy::new(0.1)?, 2);
    /// let acted = actor.act(&mut world, &f, &q, &s, &mut streams)?;
    /// assert_eq!(acted.x_next.indices(), &[acted.step.state as u32]);
    /// # Ok::<(), rl_core::RlError>(())
    /// ```
    pub fn act<E, F>(
        &mut self,
        world: &mut E,
        features: &F,
        q: &LinearQ,
        s: &E::State,
        streams: &mut Streams,
    ) -> rl_core::Result<Acted<E::State>>
    where
        E: Environment,
        F: FeatureMap<E::State>,
    {
        let x = features.features(s)?;
        q.q_values_into(&x, &mut self.qv)?;
        let action = self.policy.select(&self.qv, &mut streams.policy)?;
        let step = world.step(action, &mut streams.env)?;
        let x_next = features.features(&step.state)?;
        Ok(Acted {
            x,
            action,
            step,
            x_next,
        })
    }
}
