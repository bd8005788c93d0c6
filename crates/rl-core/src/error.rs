//! Error types of `rl-core`.
//!
//! Errors are layered the way linfa layers them: each concern has its own
//! enum ([`ParamError`] for hyperparameters, [`PersistError`] for files) and
//! [`RlError`] wraps them for callers that do not care which layer failed.

use std::path::PathBuf;

/// A hyperparameter or constructor argument that was rejected.
///
/// Values are never clamped: a value outside its documented range, or NaN,
/// is an error.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ParamError {
    /// The value is NaN or infinite where a finite number is required.
    #[error("{name} must be finite, got {value}")]
    NotFinite {
        /// Name of the parameter.
        name: &'static str,
        /// The rejected value.
        value: f64,
    },
    /// The value lies outside its allowed range.
    #[error("{name} must lie in {range}, got {value}")]
    OutOfRange {
        /// Name of the parameter.
        name: &'static str,
        /// The allowed range, written as an interval such as `(0, 1]`.
        range: &'static str,
        /// The rejected value.
        value: f64,
    },
    /// A count that must be positive was zero.
    #[error("{name} must be at least 1")]
    Zero {
        /// Name of the parameter.
        name: &'static str,
    },
}

/// Two things that must agree in size do not.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{what}: expected {expected}, got {actual}")]
pub struct DimensionError {
    /// What was being compared.
    pub what: &'static str,
    /// The size that was required.
    pub expected: usize,
    /// The size that was given.
    pub actual: usize,
}

/// Reading or writing a saved model failed.
#[derive(Debug, thiserror::Error)]
pub enum PersistError {
    /// The operating system refused a read or write.
    #[error("i/o error on {path}: {source}")]
    Io {
        /// The file involved.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// The bytes do not start with this project's magic number.
    #[error("not an rl-core model file (bad magic)")]
    BadMagic,
    /// The file was written by an unsupported format version.
    #[error("unsupported container version {found} (this build reads {supported})")]
    UnsupportedVersion {
        /// Version found in the file.
        found: u16,
        /// Version this build reads.
        supported: u16,
    },
    /// The file holds a different kind of model than was asked for.
    #[error(
        "file holds a `{found}` (schema {found_schema}), expected `{expected}` (schema {expected_schema})"
    )]
    WrongKind {
        /// Kind recorded in the file.
        found: String,
        /// Schema version recorded in the file.
        found_schema: u16,
        /// Kind that was requested.
        expected: &'static str,
        /// Schema version that was requested.
        expected_schema: u16,
    },
    /// The file ends before the length recorded in its header.
    #[error("truncated file: expected {expected} bytes, got {actual}")]
    Truncated {
        /// Bytes the header promises.
        expected: usize,
        /// Bytes present.
        actual: usize,
    },
    /// The file is longer than its header says.
    #[error("{extra} unexpected trailing bytes")]
    TrailingBytes {
        /// Number of bytes after the checksum.
        extra: usize,
    },
    /// The checksum does not match: the file was corrupted.
    #[error("checksum mismatch: stored {stored:#010x}, computed {computed:#010x}")]
    Checksum {
        /// Checksum stored in the file.
        stored: u32,
        /// Checksum computed over the bytes read.
        computed: u32,
    },
    /// The payload could not be encoded.
    #[error("encoding failed: {0}")]
    Encode(String),
    /// The payload passed its checksum but does not decode to a valid model.
    #[error("decoding failed: {0}")]
    Decode(String),
    /// The file declares a structure larger than the load may allocate
    /// (see `persist::claim_allocation`): a crafted or corrupt length, or a
    /// model larger than the budget (load it with
    /// `persist::from_bytes_with_budget`).
    #[error(
        "the file declares {what} of {requested} bytes; this load may allocate {remaining} more"
    )]
    AllocationLimit {
        /// What it declares.
        what: String,
        /// Bytes that would be allocated.
        requested: u64,
        /// Bytes left in the load's budget.
        remaining: u64,
    },
}

/// Any error raised by `rl-core`.
#[derive(Debug, thiserror::Error)]
pub enum RlError {
    /// A rejected hyperparameter.
    #[error(transparent)]
    Param(#[from] ParamError),
    /// Mismatched sizes.
    #[error(transparent)]
    Dimension(#[from] DimensionError),
    /// Failed save or load.
    #[error(transparent)]
    Persist(#[from] PersistError),
    /// A reward, feature or weight that is NaN or infinite.
    #[error("{what} is not finite: {value}")]
    NonFinite {
        /// What carried the value.
        what: &'static str,
        /// The value.
        value: f64,
    },
    /// An action index outside `0..num_actions`.
    #[error("action {action} out of range for {num_actions} actions")]
    InvalidAction {
        /// The action given.
        action: usize,
        /// Number of actions available.
        num_actions: usize,
    },
    /// A feature index outside the feature space.
    #[error("feature index {index} out of range for dimension {dim}")]
    InvalidFeature {
        /// The index given.
        index: usize,
        /// Dimension of the feature space.
        dim: usize,
    },
    /// The same feature index was activated twice.
    #[error("feature index {index} is already active")]
    DuplicateFeature {
        /// The repeated index.
        index: usize,
    },
    /// A task index outside the Horde.
    #[error("task {index} out of range for {len} tasks")]
    InvalidTask {
        /// The index given.
        index: usize,
        /// Number of tasks.
        len: usize,
    },
    /// A policy was asked to choose among zero actions.
    #[error("no actions to choose from")]
    NoActions,
    /// `step` was called on an episode that already ended.
    #[error("step called after the episode ended; call reset first")]
    EpisodeOver,
    /// No start state satisfying the request was found.
    #[error("no non-goal start state found in {attempts} attempts")]
    NoStartState {
        /// Number of resets tried.
        attempts: usize,
    },
}

/// Result alias used throughout `rl-core`.
pub type Result<T, E = RlError> = std::result::Result<T, E>;
