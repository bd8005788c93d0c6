//! Errors of the `cluster` crate.

use rl_core::{DimensionError, ParamError, RlError};

/// Anything that can go wrong while clustering or discovering tasks.
#[derive(Debug, thiserror::Error)]
pub enum ClusterError {
    /// A rejected parameter (tolerance, seed variance, cap).
    #[error(transparent)]
    Param(#[from] ParamError),
    /// A feature vector of the wrong length.
    #[error(transparent)]
    Dimension(#[from] DimensionError),
    /// A feature value that is NaN or infinite.
    #[error("feature {index} is not finite: {value}")]
    NonFinite {
        /// Position in the feature vector.
        index: usize,
        /// The value.
        value: f64,
    },
    /// An error of the learning layer.
    #[error(transparent)]
    Rl(#[from] RlError),
    /// A cluster index that does not exist.
    #[error("cluster {index} out of range for {len} clusters")]
    InvalidCluster {
        /// The index given.
        index: usize,
        /// Number of clusters.
        len: usize,
    },
}

/// Result alias of this crate.
pub type Result<T, E = ClusterError> = std::result::Result<T, E>;
