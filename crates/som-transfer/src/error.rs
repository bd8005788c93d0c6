//! Error type of `som-transfer`.

use rl_core::{DimensionError, ParamError, PersistError, RlError};

/// Everything that can go wrong in this crate.
#[derive(Debug, thiserror::Error)]
pub enum SomError {
    /// A rejected hyperparameter (never clamped).
    #[error(transparent)]
    Param(#[from] ParamError),
    /// Two sizes that must agree do not (an input of the wrong length).
    #[error(transparent)]
    Dimension(#[from] DimensionError),
    /// A weight or input that is NaN or infinite.
    #[error("{what} must be finite, got {value}")]
    NonFinite {
        /// What held the value.
        what: &'static str,
        /// The rejected value.
        value: f64,
    },
    /// Training or analysis was given no inputs.
    #[error("no input vectors")]
    NoInputs,
    /// An input order refers to an input that does not exist.
    #[error("input index {index} out of range for {len} inputs")]
    BadIndex {
        /// The index given.
        index: usize,
        /// Number of inputs.
        len: usize,
    },
    /// An operation that needs a full square map (square growth) was asked
    /// of a map that is not one.
    #[error("the map is not a full square ({nodes} nodes)")]
    NotSquare {
        /// Number of nodes of the map.
        nodes: usize,
    },
    /// Growth would take the map past its node limit.
    #[error("growth to {requested} nodes exceeds the limit of {limit}")]
    TooManyNodes {
        /// Nodes the growth would produce.
        requested: usize,
        /// The map's limit.
        limit: usize,
    },
    /// A map (built or loaded) that breaks one of its invariants.
    #[error("invalid map: {0}")]
    InvalidMap(String),
    /// An analysis that needs at least two nodes (topographic error).
    #[error("{0} needs a map of at least two nodes")]
    TooFewNodes(&'static str),
    /// A thread of a split training run ([`crate::Som::train_threads`])
    /// stopped (it panicked, or another part stopped) or stalled.
    #[error("split training run: {0}")]
    Thread(String),
    /// Saving or loading failed.
    #[error(transparent)]
    Persist(#[from] PersistError),
    /// An error from `rl-core`.
    #[error(transparent)]
    Core(#[from] RlError),
}

/// `Result` with [`SomError`].
pub type Result<T, E = SomError> = std::result::Result<T, E>;
