//! Errors of the ch. 5 transfer learners: a bad configuration is told
//! apart from a source library that does not fit the task and from a
//! failure inside `rl-core`, `som-transfer` or the agents' own checks.

use rl_core::RlError;
use som_transfer::SomError;

use crate::error::{AgentError, ConfigError};

/// Why a [`TransferConfig`](super::TransferConfig) was rejected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TransferConfigError {
    /// The learner, episodes, step limit or evaluation (checked by the
    /// agents' [`AgentConfig::check`](crate::AgentConfig::check)).
    #[error(transparent)]
    Agent(#[from] ConfigError),
    /// A transfer hyperparameter outside its range.
    #[error("{name} must lie in {range}, got {value}")]
    OutOfRange {
        /// The parameter.
        name: &'static str,
        /// Its admissible range.
        range: &'static str,
        /// The rejected value.
        value: f64,
    },
    /// The advice trace needs room for at least two samples (it halves
    /// itself when full).
    #[error("the advice trace capacity must be at least 2, got {0}")]
    TraceCapacity(u32),
}

/// Why a transfer run could not be set up or run.
#[derive(Debug, thiserror::Error)]
pub enum TransferError {
    /// The configuration is invalid.
    #[error("invalid transfer configuration: {0}")]
    Config(#[from] TransferConfigError),
    /// The source library does not fit the task (no sources where some are
    /// needed, or weights of another shape than the target's).
    #[error("source library: {0}")]
    Library(String),
    /// An error from `rl-core` (dimensions, actions, non-finite values,
    /// no start state).
    #[error(transparent)]
    Rl(#[from] RlError),
    /// An error from the SOM knowledge base.
    #[error(transparent)]
    Som(#[from] SomError),
    /// The evaluation task given does not fit the configuration's
    /// [`EvalTask`](super::EvalTask): [`Separate`](super::EvalTask::Separate)
    /// but none given with
    /// [`TransferRun::evaluate_on`](super::TransferRun::evaluate_on), or one
    /// given for [`Learning`](super::EvalTask::Learning).
    #[error("evaluation task: {0}")]
    EvaluationTask(&'static str),
    /// An error from the agents' shared machinery.
    #[error(transparent)]
    Agent(#[from] AgentError),
}

impl From<rl_core::DimensionError> for TransferError {
    fn from(e: rl_core::DimensionError) -> Self {
        TransferError::Rl(e.into())
    }
}

/// `Result` with [`TransferError`].
pub type Result<T, E = TransferError> = std::result::Result<T, E>;
