//! The agents' errors, layered over the algorithm crates' own (linfa's
//! style): a bad configuration is told apart from a failure inside a
//! learner, a replay strategy or Algorithm 2.

use cluster::ClusterError;
use replay::ReplayError;
use rl_core::{ParamError, RlError};

/// Why an experiment could not be set up or run.
#[derive(Debug, thiserror::Error)]
pub enum AgentError {
    /// A hyperparameter of the configuration is invalid.
    #[error("invalid configuration: {0}")]
    Config(#[from] ConfigError),
    /// An error from `rl-core` (dimensions, actions, non-finite values).
    #[error(transparent)]
    Rl(#[from] RlError),
    /// An error from a replay strategy.
    #[error(transparent)]
    Replay(#[from] ReplayError),
    /// An error from Algorithm 1 or 2.
    #[error(transparent)]
    Cluster(#[from] ClusterError),
}

impl From<ParamError> for AgentError {
    fn from(e: ParamError) -> Self {
        AgentError::Config(ConfigError::Param(e))
    }
}

/// What is wrong with an [`AgentConfig`](crate::AgentConfig).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ConfigError {
    /// A value out of its range (checked by `rl-core`).
    #[error(transparent)]
    Param(#[from] ParamError),
    /// A replay setting the replay crate rejected.
    #[error("replay learner {learner:?}: {message}")]
    Replay {
        /// The learner's name.
        learner: String,
        /// The replay crate's error.
        message: String,
    },
    /// A budget that refers to a learner that is not an earlier one.
    #[error(
        "replay learner {learner:?} matches the budget of learner {leader}, which is not an earlier learner"
    )]
    BudgetLeader {
        /// The learner's name.
        learner: String,
        /// The index it refers to.
        leader: usize,
    },
    /// Something the experiment needs is missing or inconsistent.
    #[error("{0}")]
    Inconsistent(String),
}

/// `Result` with [`AgentError`].
pub type Result<T, E = AgentError> = std::result::Result<T, E>;
