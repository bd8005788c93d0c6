//! What the ch. 6 targets share: the problems, one run's per-generation
//! series, and curves averaged over runs.

use evolve::{EvolveError, OneMax, Primes, ReplicationRule, RunOutcome, StopReason};
use serde::{Deserialize, Serialize};

/// The thesis's two problems (section 6.2).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Problem {
    /// Consecutive primes from 2, E = {1..=100}.
    Primes,
    /// OneMax, E = {0, 1}.
    OneMax,
}

impl Problem {
    /// Both, in report order.
    pub const ALL: [Problem; 2] = [Problem::Primes, Problem::OneMax];

    /// The thesis's name.
    pub fn label(self) -> &'static str {
        match self {
            Problem::Primes => "prime number problem",
            Problem::OneMax => "OneMax problem",
        }
    }

    /// The id fragment of its cells.
    pub fn key(self) -> &'static str {
        match self {
            Problem::Primes => "primes",
            Problem::OneMax => "onemax",
        }
    }

    /// The replication rule (N = 100 for the primes).
    pub fn rule(self) -> Result<Box<dyn ReplicationRule>, EvolveError> {
        Ok(match self {
            Problem::Primes => Box::new(Primes::new(100)?),
            Problem::OneMax => Box::new(OneMax::new()),
        })
    }
}

/// One run's per-generation series, from generation 0.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunSeries {
    /// Why the run ended.
    pub stop: StopReason,
    /// First generation with a complete genotype.
    pub completed_at: Option<u32>,
    /// Extinction events.
    pub extinctions: u32,
    /// Mean genotype length.
    pub mean_complexity: Vec<f64>,
    /// Longest genotype that satisfies the rule.
    pub max_complexity: Vec<f64>,
    /// Agents, at the end of each generation.
    pub population: Vec<f64>,
    /// Distinct genotypes.
    pub distinct: Vec<f64>,
    /// Shannon entropy of the genotypes, bits.
    pub entropy: Vec<f64>,
    /// Generations with an extinction event.
    pub extinction_at: Vec<u32>,
}

impl RunSeries {
    /// The series of `out`.
    pub fn of(out: &RunOutcome) -> Self {
        let snaps: Vec<evolve::Snapshot> = std::iter::once(out.initial)
            .chain(out.history.iter().map(|g| g.snapshot))
            .collect();
        RunSeries {
            stop: out.stop,
            completed_at: out.completed_at,
            extinctions: out.extinctions,
            mean_complexity: snaps.iter().map(|s| s.mean_complexity).collect(),
            max_complexity: snaps
                .iter()
                .map(|s| s.max_viable_complexity as f64)
                .collect(),
            population: snaps.iter().map(|s| s.population as f64).collect(),
            distinct: snaps.iter().map(|s| s.distinct_genotypes as f64).collect(),
            entropy: snaps.iter().map(|s| s.entropy_bits).collect(),
            extinction_at: out
                .history
                .iter()
                .filter(|g| g.extinction)
                .map(|g| g.generation)
                .collect(),
        }
    }

    /// Whether the population died out (for the primes: no initial `[2]`,
    /// or every `[2]` lost in the first generations).
    pub fn died_out(&self) -> bool {
        self.stop == StopReason::DiedOut
    }

    /// The first generation whose population exceeds `bound`.
    pub fn first_above(&self, bound: f64) -> Option<usize> {
        self.population.iter().position(|&p| p > bound)
    }
}

/// The mean over `runs` at each generation that at least half of them
/// reached (runs end at different generations), as `(generation, mean)`.
pub fn mean_curve(runs: &[&[f64]]) -> Vec<(f64, f64)> {
    let half = runs.len().div_ceil(2).max(1);
    let len = runs.iter().map(|r| r.len()).max().unwrap_or(0);
    (0..len)
        .map_while(|g| {
            let vals: Vec<f64> = runs.iter().filter_map(|r| r.get(g).copied()).collect();
            (vals.len() >= half).then(|| (g as f64, vals.iter().sum::<f64>() / vals.len() as f64))
        })
        .collect()
}
