//! Algorithm 8's outer loop: generations, extinction events, metrics and
//! stopping.

use rl_core::seed::{RlRng, Seed};
use serde::{Deserialize, Serialize};

use crate::config::EvolveConfig;
use crate::counts::{EXACT_LIMIT, Population};
use crate::error::{EvolveError, Result};
use crate::model::PopulationModel;
use crate::rule::{ReplicationRule, check_alphabet};
use crate::stats::{GenerationStats, Snapshot};

/// Why a run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum StopReason {
    /// Gmax generations were run.
    Generations,
    /// No agent was left.
    DiedOut,
    /// A complete genotype appeared (with `stop_when_complete`).
    Completed,
    /// The population exceeded `max_population`.
    PopulationBound,
    /// The population exceeded [`EXACT_LIMIT`]: the next generation could
    /// not be counted exactly in `u64`.
    CountLimit,
}

/// The record of a run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunOutcome {
    /// The population at generation 0.
    pub initial: Snapshot,
    /// One entry per generation run, from generation 1.
    pub history: Vec<GenerationStats>,
    /// Why it ended.
    pub stop: StopReason,
    /// The first generation with a complete genotype, if any.
    pub completed_at: Option<u32>,
    /// Extinction events.
    pub extinctions: u32,
}

impl RunOutcome {
    /// The last snapshot (the initial one if no generation ran).
    pub fn last(&self) -> Snapshot {
        self.history.last().map_or(self.initial, |g| g.snapshot)
    }

    /// The largest `max_viable_complexity` of any generation.
    pub fn best_viable_complexity(&self) -> usize {
        self.history
            .iter()
            .map(|g| g.snapshot.max_viable_complexity)
            .chain(std::iter::once(self.initial.max_viable_complexity))
            .max()
            .unwrap_or(0)
    }
}

/// A run of Algorithm 8 under rule `R` on a population model `P`
/// ([`Population`] unless stated).
///
/// ```
/// use evolve::{Evolution, EvolveConfig, Extinction, Primes, StopReason};
/// use rl_core::seed::Seed;
///
/// let rule = Primes::new(100)?;
/// let config = EvolveConfig { stop_when_complete: true, ..EvolveConfig::thesis() }
///     .with_extinction(Extinction::THESIS);
/// // Seed 2's initial population holds a [2]; see `RunOutcome::stop` otherwise.
/// let out = Evolution::new(&rule, &config, Seed::root(2))?.run()?;
/// assert_eq!(out.stop, StopReason::Completed);
/// assert_eq!(out.last().max_viable_complexity, 25);
/// # Ok::<(), evolve::EvolveError>(())
/// ```
pub struct Evolution<'r, R: ReplicationRule + ?Sized, P: PopulationModel = Population> {
    rule: &'r R,
    config: EvolveConfig,
    population: P,
    rng: RlRng,
    generation: u32,
}

impl<'r, R: ReplicationRule + ?Sized> Evolution<'r, R, Population> {
    /// A run on the counts representation, its random stream from `seed`.
    pub fn new(rule: &'r R, config: &EvolveConfig, seed: Seed) -> Result<Self> {
        Self::with_model(rule, config, seed)
    }
}

impl<'r, R: ReplicationRule + ?Sized, P: PopulationModel> Evolution<'r, R, P> {
    /// A run on population model `P`: checks `config`, then seeds the
    /// population from the stream `seed.child("evolve")`.
    pub fn with_model(rule: &'r R, config: &EvolveConfig, seed: Seed) -> Result<Self> {
        config.check()?;
        check_alphabet(rule)?;
        let mut rng = seed.child("evolve").rng();
        let population = P::seeded(rule, config.initial_agents, config.lifetime, &mut rng)?;
        Ok(Evolution {
            rule,
            config: config.clone(),
            population,
            rng,
            generation: 0,
        })
    }

    /// Resumes from a saved `population` (its lifetime must be
    /// `config.lifetime`), at generation `generation`, with a fresh stream.
    pub fn resume(
        rule: &'r R,
        config: &EvolveConfig,
        population: P,
        generation: u32,
        seed: Seed,
    ) -> Result<Self> {
        config.check()?;
        check_alphabet(rule)?;
        Ok(Evolution {
            rule,
            config: config.clone(),
            population,
            rng: seed
                .child("evolve-resume")
                .index(u64::from(generation))
                .rng(),
            generation,
        })
    }

    /// The population.
    pub fn population(&self) -> &P {
        &self.population
    }

    /// Generations run so far.
    pub fn generation(&self) -> u32 {
        self.generation
    }

    /// One generation: Algorithm 8's inner loop, then an extinction event
    /// if the population exceeds the threshold, then the metrics.
    pub fn step(&mut self) -> Result<GenerationStats> {
        let step = self
            .population
            .generation(self.rule, self.config.mutation, &mut self.rng)?;
        self.generation += 1;
        let before = self.population.size();
        let (extinction, extinct) = match self.config.extinction {
            Some(e) if before > e.threshold => {
                (true, self.population.extinction(e.survivors, &mut self.rng))
            }
            _ => (false, 0),
        };
        Ok(GenerationStats {
            generation: self.generation,
            step,
            population_before_extinction: before,
            extinction,
            extinct,
            snapshot: self.population.snapshot(self.rule),
        })
    }

    /// Runs until Gmax, extinction of the population, completion (if
    /// asked), the population bound or the exact limit of the counts.
    pub fn run(mut self) -> Result<RunOutcome> {
        let initial = self.population.snapshot(self.rule);
        let mut out = RunOutcome {
            initial,
            history: Vec::new(),
            stop: StopReason::Generations,
            completed_at: initial.complete.then_some(0),
            extinctions: 0,
        };
        if out.completed_at.is_some() && self.config.stop_when_complete {
            out.stop = StopReason::Completed;
            return Ok(out);
        }
        while self.generation < self.config.generations {
            if self.population.size() > EXACT_LIMIT {
                out.stop = StopReason::CountLimit;
                return Ok(out);
            }
            let g = match self.step() {
                Ok(g) => g,
                Err(EvolveError::CountLimit { .. }) => {
                    out.stop = StopReason::CountLimit;
                    return Ok(out);
                }
                Err(e) => return Err(e),
            };
            out.extinctions += u32::from(g.extinction);
            out.history.push(g);
            if g.snapshot.complete && out.completed_at.is_none() {
                out.completed_at = Some(g.generation);
                if self.config.stop_when_complete {
                    out.stop = StopReason::Completed;
                    return Ok(out);
                }
            }
            if g.snapshot.population == 0 {
                out.stop = StopReason::DiedOut;
                return Ok(out);
            }
            if self
                .config
                .max_population
                .is_some_and(|m| g.snapshot.population > m)
            {
                out.stop = StopReason::PopulationBound;
                return Ok(out);
            }
        }
        Ok(out)
    }
}
