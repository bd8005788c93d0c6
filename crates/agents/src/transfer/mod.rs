//! The ch. 5 transfer learners (sections 5.3.2 and 5.4.1): a target task
//! learned by Q-learning whose exploration is advised by a SOM knowledge
//! base (Algorithm 7), the thesis's epsilon-greedy comparison (Figs. 5.5,
//! 5.7), and the PPR baseline, PRQ-learning with pi-reuse (Fig. 5.8).
//! Generic over `rl-core` environments, tasks and feature maps.
//!
//! - [`config`]: [`TransferConfig`] with every hyperparameter, the thesis
//!   text's and the author's code's readings as presets, checked into a
//!   [`CheckedTransfer`];
//! - [`library`]: [`SourceLibrary`], the source value functions (a SOM's
//!   nodes or a policy library), the most similar one (eq. 5.1) and their
//!   greedy actions;
//! - [`som_advised`]: Algorithm 7's advice, with the advice record;
//! - [`trace`]: the bounded similarity/advising-node trace of Fig. 5.6;
//! - [`policy_reuse`]: PRQ-learning and pi-reuse (Fernandez and Veloso);
//! - [`run`](mod@run): [`TransferRun`] and [`run()`], producing a serde
//!   [`TransferOutput`].
//!
//! A target in a corridor, advised by a knowledge base that holds a related
//! task:
//!
//! ```
//! use agents::transfer::{self, Method, SomAdvice, SourceLibrary, TransferConfig};
//! use rl_core::prelude::*;
//!
//! // A source that always moves right, the target "reach cell 9".
//! let mut right = LinearQ::zeros(2, 10)?;
//! for cell in 0..10 {
//!     let i = right.index(cell, Corridor::RIGHT);
//!     right.weights_mut()[i] = 1.0;
//! }
//! let library = SourceLibrary::new(vec![right])?;
//! let task = GoalTask::new(|s: &usize| *s == 9, GoalRewards::NAVIGATION);
//! let mut cfg = TransferConfig::author(Method::SomAdvised(SomAdvice::author()));
//! cfg.episodes = 20;
//! cfg.eval.trials = 5;
//! let out = transfer::run(Corridor::new(10)?, &Tabular::new(10)?, &task, library, &cfg, Seed::root(1))?.output;
//! assert_eq!(out.episodes.len(), 20);
//! assert!(out.episodes.iter().all(|e| e.reached_goal));
//! assert_eq!(out.advice.unwrap().trace.lookups(), 20); // once per episode
//! # Ok::<(), agents::transfer::TransferError>(())
//! ```

pub mod config;
pub mod error;
pub mod library;
pub mod policy_reuse;
pub mod run;
pub mod som_advised;
pub mod trace;

pub use config::{
    CheckedTransfer, EvalTask, Method, PolicyReuse, Recompute, SomAdvice, TargetInit, TraceUpdate,
    TransferConfig,
};
pub use error::{Result, TransferConfigError, TransferError};
pub use library::SourceLibrary;
pub use policy_reuse::{ReuseOutput, reuse_probabilities};
pub use run::{EpisodeRecord, EvalPoint, Learned, MethodKind, TransferOutput, TransferRun, run};
pub use som_advised::{AdviceOutput, Choice};
pub use trace::{AdviceSample, AdviceTrace};
