//! Typed errors of the replay strategies.
//!
//! Every constructor and every operation that takes outside input returns a
//! [`ReplayError`] instead of panicking. Errors raised by `rl-core` (bad
//! hyperparameters, mismatched feature dimensions, non-finite rewards, failed
//! save or load) are wrapped, not re-described.

use rl_core::{ParamError, PersistError, RlError};

/// Any error raised by the `replay` crate.
///
/// ```
/// use replay::{ReplayError, UniformReplay};
/// let err = UniformReplay::<()>::new(0, 32).unwrap_err();
/// assert!(matches!(err, ReplayError::Param(_)));
/// ```
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    /// An error from `rl-core` (dimensions, actions, non-finite values).
    #[error(transparent)]
    Rl(#[from] RlError),
    /// A rejected hyperparameter (capacity 0, alpha < 0, NaN, ...).
    #[error(transparent)]
    Param(#[from] ParamError),
    /// Saving or loading failed.
    #[error(transparent)]
    Persist(#[from] PersistError),
    /// A batch larger than the number of stored transitions was requested.
    #[error("batch of {batch} transitions requested from a buffer holding {len}")]
    BatchTooLarge {
        /// The requested batch size.
        batch: usize,
        /// The number of stored transitions.
        len: usize,
    },
    /// A batch of zero transitions was requested.
    #[error("batch size must be at least 1")]
    EmptyBatch,
    /// A priority or TD error that is NaN, infinite, or negative.
    #[error("invalid priority input {value}: must be finite (and the priority must not overflow)")]
    InvalidPriority {
        /// The rejected value.
        value: f64,
    },
    /// The number of TD errors does not match the batch they update.
    #[error("{actual} TD errors given for a batch of {expected}")]
    LengthMismatch {
        /// The batch size.
        expected: usize,
        /// The number of TD errors given.
        actual: usize,
    },
    /// [`ReplayBudget::Exhaust`](crate::ReplayBudget::Exhaust) was given to a
    /// strategy that samples with replacement and so never runs out.
    #[error("an unbounded budget cannot be used with {strategy}")]
    UnboundedBudget {
        /// The strategy that was asked.
        strategy: &'static str,
    },
    /// A transition sequence that breaks an invariant (empty, TD errors of
    /// the wrong length, not a chain).
    #[error("invalid transition sequence: {0}")]
    InvalidSequence(&'static str),
    /// A saved buffer or library decoded but is not internally consistent.
    #[error("inconsistent saved state: {0}")]
    Corrupt(String),
}

/// Result alias used throughout the crate.
pub type Result<T, E = ReplayError> = std::result::Result<T, E>;
