//! # rl-core
//!
//! The trait layer and the learners shared by every crate of the reference
//! implementation of *Towards Experience-Efficient Reinforcement Learning*
//! (T. G. Karimpanal, 2019).
//!
//! - [`env`](mod@env): [`Environment`] (dynamics only) and [`EpisodeStatus`];
//!   [`task`]: [`Task`] (reward and goal), so one transition is scored under
//!   many tasks; [`time_limit`]: the only source of truncation; [`gym`]: a
//!   Gymnasium-shaped single-task view.
//! - [`features`]: sparse binary features (eq. 2.9), one-hot bins, tabular.
//! - [`value`]: linear action values [`LinearQ`]; [`similarity`]: cosine
//!   similarity of weight vectors (eq. 5.1).
//! - [`learner`]: Q-learning (eq. 2.4) and Q(lambda) with sparse replacing
//!   traces (eq. 2.5-2.8), optional Watkins cut; [`traces`].
//! - [`policy`]: greedy with uniform tie-break, epsilon-greedy, softmax,
//!   epsilon-beta-greedy advice.
//! - [`horde`]: many tasks learned off policy from one behaviour stream;
//!   [`batch_horde`]: the same for tasks sharing one set of Q(lambda)
//!   hyperparameters, with one shared trace list and task-interleaved
//!   weights (bit-identical to `horde`, several times cheaper per task
//!   from about ten tasks on).
//! - [`eval`]: greedy roll-out evaluation (eq. 3.6), `Ge`, steps to goal.
//! - [`seed`]: a tree of independent ChaCha streams from one root seed.
//! - [`params`]: checked hyperparameters; [`persist`]: save/load with a
//!   checksummed, versioned container written atomically.
//! - [`toy`]: small worlds for examples and tests.
//!
//! ```
//! use rl_core::prelude::*;
//!
//! // Learn "reach the right end" of a 5-cell corridor with Q(lambda).
//! let mut env = TimeLimit::new(Corridor::new(5)?, 50)?;
//! let features = Tabular::new(5)?;
//! let task = GoalTask::new(|s: &usize| *s == 4, GoalRewards::NAVIGATION);
//! let mut q = LinearQ::zeros(2, 5)?;
//! let mut learner = QLambda::new(QLambdaParams::new(0.3, 0.9, 0.9)?, &q);
//! let policy = EpsilonGreedy::new(0.2)?;
//! let mut rng = Seed::root(7).rng();
//! for _episode in 0..100 {
//!     let mut s = env.reset(&mut rng);
//!     loop {
//!         let x = features.features(&s)?;
//!         let a = policy.select(&q.q_values(&x)?, &mut rng)?;
//!         let step = env.step(a, &mut rng)?;
//!         let reward = task.reward(&Transition { state: &s, action: a, next_state: &step.state, events: step.events });
//!         let status = if task.is_goal(&step.state) { EpisodeStatus::Terminated } else { step.status };
//!         let x2 = features.features(&step.state)?;
//!         learner.update(&mut q, &Experience { x: &x, action: a, reward, x_next: &x2, status })?;
//!         s = step.state;
//!         if status.is_done() { break; }
//!     }
//! }
//! let start = features.features(&0)?;
//! assert_eq!(greedy(&q.q_values(&start)?, &mut rng)?, Corridor::RIGHT);
//! # Ok::<(), rl_core::RlError>(())
//! ```

pub mod batch_horde;
pub mod env;
pub mod error;
pub mod eval;
pub mod features;
pub mod gym;
pub mod horde;
pub mod learner;
pub mod params;
pub mod persist;
pub mod policy;
pub mod seed;
pub mod similarity;
pub mod task;
pub mod time_limit;
pub mod toy;
pub mod traces;
pub mod value;

pub use env::{Environment, EpisodeStatus, Events, Step, Transition};
pub use error::{DimensionError, ParamError, PersistError, Result, RlError};
pub use task::Task;
pub use value::LinearQ;

/// The items most programs need, for `use rl_core::prelude::*`.
pub mod prelude {
    pub use crate::batch_horde::BatchHorde;
    pub use crate::env::{Environment, EpisodeStatus, Events, Step, Transition};
    pub use crate::error::{Result, RlError};
    pub use crate::eval::{EvalParams, average_return, ge};
    pub use crate::features::{ActiveFeatures, BinSpec, FeatureMap, OneHotBins, Tabular};
    pub use crate::horde::{BehaviourStep, Horde};
    pub use crate::learner::{
        ColumnQLambda, Experience, Learner, QLambda, QLambdaParams, QLearning, StepScaling,
    };
    pub use crate::policy::{EpsilonBetaGreedy, EpsilonGreedy, Greedy, Policy, Softmax, greedy};
    pub use crate::seed::{RlRng, Seed};
    pub use crate::task::{GoalRewards, GoalTask, Task};
    pub use crate::time_limit::TimeLimit;
    pub use crate::toy::Corridor;
    pub use crate::value::LinearQ;
}
