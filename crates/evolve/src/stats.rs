//! What a generation did and what the population looks like: the metrics of
//! Fig. 6.1.

use serde::{Deserialize, Serialize};

/// Births and deaths of one generation (Algorithm 8, lines 5-13), before
/// any extinction event.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct StepCounts {
    /// Offspring born (one per replicating agent).
    pub births: u64,
    /// Mutated offspring among them.
    pub mutated: u64,
    /// Agents removed because they failed the replication rule.
    pub failed_rule: u64,
    /// Replicating agents removed because their lifetime reached 0.
    pub expired: u64,
}

impl StepCounts {
    /// Deaths of the generation: failed the rule plus expired.
    pub fn deaths(&self) -> u64 {
        self.failed_rule + self.expired
    }
}

/// Metrics of a population (complexity = genotype length).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Snapshot {
    /// Number of agents.
    pub population: u64,
    /// Mean genotype length over all agents (0 for an empty population).
    pub mean_complexity: f64,
    /// Length of the longest genotype present.
    pub max_complexity: usize,
    /// Length of the longest genotype present that satisfies the rule (the
    /// most complex agent that can go on replicating).
    pub max_viable_complexity: usize,
    /// Number of distinct genotypes (diversity).
    pub distinct_genotypes: u64,
    /// Shannon entropy of the genotype distribution, in bits.
    pub entropy_bits: f64,
    /// Whether a complete genotype is present.
    pub complete: bool,
}

/// One generation of a run: what it did and where it left the population.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GenerationStats {
    /// Generation number, from 1.
    pub generation: u32,
    /// Births and deaths.
    pub step: StepCounts,
    /// Population at the end of the generation, before any extinction.
    pub population_before_extinction: u64,
    /// Whether an extinction event happened.
    pub extinction: bool,
    /// Agents removed by it.
    pub extinct: u64,
    /// The population at the end of the generation.
    pub snapshot: Snapshot,
}

/// Accumulates a [`Snapshot`] from (genotype, count, viable, complete)
/// groups, one per distinct genotype.
#[derive(Debug, Default)]
pub(crate) struct SnapshotBuilder {
    population: u64,
    length_sum: f64,
    max_complexity: usize,
    max_viable: usize,
    distinct: u64,
    complete: bool,
    counts: Vec<u64>,
}

impl SnapshotBuilder {
    pub(crate) fn add(&mut self, len: usize, count: u64, viable: bool, complete: bool) {
        if count == 0 {
            return;
        }
        self.population += count;
        self.length_sum += len as f64 * count as f64;
        self.max_complexity = self.max_complexity.max(len);
        if viable {
            self.max_viable = self.max_viable.max(len);
        }
        self.complete |= complete;
        self.distinct += 1;
        self.counts.push(count);
    }

    pub(crate) fn finish(self) -> Snapshot {
        let total = self.population as f64;
        let entropy = if self.population == 0 {
            0.0
        } else {
            self.counts
                .iter()
                .map(|&c| {
                    let p = c as f64 / total;
                    -p * p.log2()
                })
                .sum::<f64>()
                .max(0.0)
        };
        Snapshot {
            population: self.population,
            mean_complexity: if self.population == 0 {
                0.0
            } else {
                self.length_sum / total
            },
            max_complexity: self.max_complexity,
            max_viable_complexity: self.max_viable,
            distinct_genotypes: self.distinct,
            entropy_bits: entropy,
            complete: self.complete,
        }
    }
}
