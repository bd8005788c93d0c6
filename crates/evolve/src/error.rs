//! Error types of `evolve`.

use rl_core::{ParamError, PersistError};

/// Anything that can go wrong when configuring or running an evolution.
#[derive(Debug, thiserror::Error)]
pub enum EvolveError {
    /// A rejected hyperparameter (Pm outside [0, 1], L = 0, Na = 0, ...).
    #[error(transparent)]
    Param(#[from] ParamError),
    /// The set of fundamental elements E is empty.
    #[error("the set of fundamental elements E is empty")]
    EmptyAlphabet,
    /// The primes problem needs N >= 2 (there is no prime below 2).
    #[error("the primes problem needs N >= 2, got N = {n}")]
    PrimesBelowTwo {
        /// The rejected N.
        n: u32,
    },
    /// The extinction survivors must be at most the threshold.
    #[error(
        "extinction keeps {survivors} agents but triggers above {threshold}: survivors must be <= threshold"
    )]
    Extinction {
        /// Agents kept by an extinction event.
        survivors: u64,
        /// Population above which an event happens.
        threshold: u64,
    },
    /// A generation would start from a population larger than the exact
    /// limit [`crate::EXACT_LIMIT`]: its counts could overflow `u64`.
    #[error("population {population} exceeds the exact limit {limit} of u64 counts")]
    CountLimit {
        /// The population.
        population: u64,
        /// [`crate::EXACT_LIMIT`].
        limit: u64,
    },
    /// A saved population is inconsistent.
    #[error("invalid population: {0}")]
    InvalidPopulation(String),
    /// Failed save or load.
    #[error(transparent)]
    Persist(#[from] PersistError),
}

/// Result alias of `evolve`.
pub type Result<T, E = EvolveError> = std::result::Result<T, E>;
