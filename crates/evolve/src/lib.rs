//! # evolve
//!
//! Evolution by self-replication (thesis ch. 6, section 6.2, Algorithm 8):
//! a population of genotypes (sequences over a set E of fundamental
//! elements), each with a generation lifetime. Each generation every agent
//! that satisfies the replication rule self-replicates (one offspring of
//! lifetime L; with probability Pm mutated, additively or subtractively
//! with equal probability) and its own lifetime decreases by one; agents
//! that fail the rule are removed, and so are agents whose lifetime reaches
//! 0. Optional periodic selective extinction keeps the most complex agents
//! when the population exceeds a bound.
//!
//! - [`rule`]: the pluggable [`ReplicationRule`] and the thesis's two,
//!   [`Primes`] and [`OneMax`];
//! - [`config`]: the checked hyperparameters [`EvolveConfig`] (thesis
//!   defaults) and [`Extinction`];
//! - [`counts`]: [`Population`], counts of distinct (genotype, lifetime)
//!   classes: a generation costs time in the number of classes, not of
//!   agents; exact up to [`EXACT_LIMIT`] agents, saved with `rl_core::persist`;
//! - [`naive`]: [`NaivePopulation`], the thesis's per-agent loop, the
//!   reference the counts are tested against;
//! - [`run`]: [`Evolution`], the outer loop with metrics ([`stats`]) and
//!   stopping rules.
//!
//! Every random draw comes from an explicitly passed `RlRng`
//! (`rl_core::seed`); the same seed gives the same run on any machine and
//! thread count.
//!
//! ```
//! use evolve::{Evolution, EvolveConfig, Extinction, OneMax};
//! use rl_core::seed::Seed;
//!
//! // OneMax with the thesis's hyperparameters and extinction above 10^6:
//! // complexity keeps growing.
//! let config = EvolveConfig { generations: 100, ..EvolveConfig::thesis() }
//!     .with_extinction(Extinction::THESIS);
//! let out = Evolution::new(&OneMax::new(), &config, Seed::root(7))?.run()?;
//! assert_eq!(out.history.len(), 100);
//! assert!(out.extinctions > 0);
//! assert!(out.last().max_viable_complexity > 10);
//! # Ok::<(), evolve::EvolveError>(())
//! ```

pub mod config;
pub mod counts;
pub mod error;
pub mod model;
pub mod naive;
pub mod rule;
pub mod run;
pub mod stats;

pub use config::{EvolveConfig, Extinction};
pub use counts::{EXACT_LIMIT, Population};
pub use error::{EvolveError, Result};
pub use model::PopulationModel;
pub use naive::{Agent, NaivePopulation};
pub use rule::{Genotype, OneMax, Primes, ReplicationRule};
pub use run::{Evolution, RunOutcome, StopReason};
pub use stats::{GenerationStats, Snapshot, StepCounts};
