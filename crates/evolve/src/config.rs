//! The hyperparameters of Algorithm 8, checked.

use rl_core::ParamError;
use rl_core::params::{Probability, nonzero};
use serde::{Deserialize, Serialize};

use crate::error::{EvolveError, Result};

/// Periodic selective extinction (thesis section 6.2): whenever the
/// population exceeds `threshold` at the end of a generation, only the
/// `survivors` most complex agents are kept (see
/// [`crate::PopulationModel::extinction`] for the exact rule and its
/// tie-break).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Extinction {
    /// The population above which an event happens (thesis: 10^6).
    pub threshold: u64,
    /// How many agents an event keeps (thesis: silent; default
    /// `threshold / 10`).
    pub survivors: u64,
}

impl Extinction {
    /// The thesis's threshold 10^6, keeping 10^5 (our choice).
    pub const THESIS: Extinction = Extinction {
        threshold: 1_000_000,
        survivors: 100_000,
    };

    /// An event above `threshold` keeping `threshold / 10` (at least 1).
    pub fn above(threshold: u64) -> Self {
        Extinction {
            threshold,
            survivors: (threshold / 10).max(1),
        }
    }
}

/// Every hyperparameter of Algorithm 8. [`EvolveConfig::thesis`] holds the
/// thesis's values; [`EvolveConfig::check`] validates.
///
/// ```
/// use evolve::EvolveConfig;
///
/// let c = EvolveConfig::thesis();
/// assert_eq!((c.initial_agents, c.lifetime, c.generations), (100, 4, 500));
/// assert_eq!(c.mutation, 0.2);
/// assert!(c.check().is_ok());
/// let bad = EvolveConfig { mutation: 1.5, ..c.clone() };
/// assert!(bad.check().is_err());
/// let bad = EvolveConfig { lifetime: 0, ..c };
/// assert!(bad.check().is_err());
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EvolveConfig {
    /// Na: agents at generation 0, each a single random element of E
    /// (thesis: 100).
    pub initial_agents: u64,
    /// L: the generation lifetime of a newborn agent (thesis: 4).
    pub lifetime: u32,
    /// Pm: probability that an offspring is mutated (thesis: 0.2).
    pub mutation: f64,
    /// Gmax: generations to run (thesis: 500).
    pub generations: u32,
    /// Periodic selective extinction, or none.
    pub extinction: Option<Extinction>,
    /// Stop once the population exceeds this many agents (an explicit
    /// compute bound for runs without extinction); `None` runs until
    /// Gmax, extinction of the population or the exact limit of the counts.
    pub max_population: Option<u64>,
    /// Stop at the first generation in which a complete genotype (see
    /// [`crate::ReplicationRule::is_complete`]) is present.
    pub stop_when_complete: bool,
}

impl EvolveConfig {
    /// The thesis's hyperparameters: Na = 100, L = 4, Pm = 0.2,
    /// Gmax = 500, no extinction, no bound, run all generations.
    pub fn thesis() -> Self {
        EvolveConfig {
            initial_agents: 100,
            lifetime: 4,
            mutation: 0.2,
            generations: 500,
            extinction: None,
            max_population: None,
            stop_when_complete: false,
        }
    }

    /// The same configuration with the thesis's extinction (above 10^6).
    pub fn with_extinction(self, extinction: Extinction) -> Self {
        EvolveConfig {
            extinction: Some(extinction),
            ..self
        }
    }

    /// Validates every field.
    pub fn check(&self) -> Result<()> {
        nonzero("initial agents Na", usize::from(self.initial_agents != 0))?;
        nonzero("lifetime L", self.lifetime as usize)?;
        Probability::new(self.mutation).map_err(|e| match e {
            ParamError::OutOfRange { value, .. } => ParamError::OutOfRange {
                name: "mutation probability Pm",
                range: "[0, 1]",
                value,
            },
            ParamError::NotFinite { value, .. } => ParamError::NotFinite {
                name: "mutation probability Pm",
                value,
            },
            other => other,
        })?;
        if let Some(e) = self.extinction {
            nonzero("extinction survivors", usize::from(e.survivors != 0))?;
            if e.survivors > e.threshold {
                return Err(EvolveError::Extinction {
                    survivors: e.survivors,
                    threshold: e.threshold,
                });
            }
        }
        if self.max_population == Some(0) {
            return Err(ParamError::Zero {
                name: "max population",
            }
            .into());
        }
        Ok(())
    }
}

impl Default for EvolveConfig {
    fn default() -> Self {
        Self::thesis()
    }
}
