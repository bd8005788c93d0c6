//! The reference: one entry per agent, stepped by the thesis's loop over
//! all agents (Algorithm 8 as written). Its cost grows with the number of
//! agents; it exists to check [`crate::Population`] against (same
//! distribution of outcomes) and as the benchmarks' baseline.

use rand::RngExt;
use rl_core::seed::RlRng;

use crate::counts::random_element;
use crate::error::Result;
use crate::model::PopulationModel;
use crate::rule::{Genotype, ReplicationRule, check_alphabet};
use crate::stats::{Snapshot, SnapshotBuilder, StepCounts};

/// One agent: its genotype and its remaining generation lifetime.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Agent {
    /// The genotype.
    pub genotype: Genotype,
    /// Generations it may still replicate in.
    pub lifetime: u32,
}

/// A population stored agent by agent.
///
/// ```
/// use evolve::{NaivePopulation, Primes, PopulationModel};
/// use rl_core::seed::Seed;
///
/// let rule = Primes::new(100)?;
/// let mut rng = Seed::root(3).rng();
/// let mut pop = NaivePopulation::seeded(&rule, 100, 4, &mut rng)?;
/// let before = pop.size();
/// let step = pop.generation(&rule, 0.2, &mut rng)?;
/// assert_eq!(pop.size(), before + step.births - step.deaths());
/// // Only agents [2] replicate in generation 1.
/// assert!(pop.agents().iter().all(|a| a.genotype.first() == Some(&2) || a.genotype.len() <= 1));
/// # Ok::<(), evolve::EvolveError>(())
/// ```
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct NaivePopulation {
    lifetime: u32,
    agents: Vec<Agent>,
}

impl NaivePopulation {
    /// A population of these agents; every lifetime must lie in
    /// `1..=lifetime`.
    ///
    /// ```
    /// use evolve::{Agent, NaivePopulation, PopulationModel};
    /// let pop = NaivePopulation::from_agents(4, vec![Agent { genotype: vec![2], lifetime: 4 }])?;
    /// assert_eq!(pop.size(), 1);
    /// assert!(NaivePopulation::from_agents(4, vec![Agent { genotype: vec![2], lifetime: 5 }]).is_err());
    /// # Ok::<(), evolve::EvolveError>(())
    /// ```
    pub fn from_agents(lifetime: u32, agents: Vec<Agent>) -> Result<Self> {
        rl_core::params::nonzero("lifetime L", lifetime as usize)?;
        if let Some(a) = agents
            .iter()
            .find(|a| a.lifetime == 0 || a.lifetime > lifetime)
        {
            return Err(crate::EvolveError::InvalidPopulation(format!(
                "lifetime {} outside 1..={lifetime}",
                a.lifetime
            )));
        }
        Ok(NaivePopulation { lifetime, agents })
    }

    /// The agents.
    pub fn agents(&self) -> &[Agent] {
        &self.agents
    }
}

impl PopulationModel for NaivePopulation {
    fn seeded<R: ReplicationRule + ?Sized>(
        rule: &R,
        agents: u64,
        lifetime: u32,
        rng: &mut RlRng,
    ) -> Result<Self> {
        check_alphabet(rule)?;
        rl_core::params::nonzero("initial agents Na", usize::from(agents != 0))?;
        rl_core::params::nonzero("lifetime L", lifetime as usize)?;
        let e = rule.alphabet();
        let agents = (0..agents)
            .map(|_| Agent {
                genotype: vec![random_element(e, rng)],
                lifetime,
            })
            .collect();
        Ok(NaivePopulation { lifetime, agents })
    }

    fn generation<R: ReplicationRule + ?Sized>(
        &mut self,
        rule: &R,
        mutation: f64,
        rng: &mut RlRng,
    ) -> Result<StepCounts> {
        let e = rule.alphabet();
        let mut step = StepCounts::default();
        let mut next = Vec::with_capacity(self.agents.len() * 2);
        for mut agent in std::mem::take(&mut self.agents) {
            if !rule.replicates(&agent.genotype) {
                step.failed_rule += 1;
                continue;
            }
            let mut child = agent.genotype.clone();
            if rng.random_bool(mutation) {
                step.mutated += 1;
                if rng.random_bool(0.5) {
                    child.push(random_element(e, rng));
                } else {
                    child.remove(rng.random_range(0..child.len()));
                }
            }
            step.births += 1;
            next.push(Agent {
                genotype: child,
                lifetime: self.lifetime,
            });
            agent.lifetime -= 1;
            if agent.lifetime == 0 {
                step.expired += 1;
            } else {
                next.push(agent);
            }
        }
        self.agents = next;
        Ok(step)
    }

    /// Shuffles the agents (Fisher-Yates), sorts them by decreasing length
    /// (stable) and keeps the first `survivors`: the most complex, ties at
    /// the boundary length broken uniformly at random.
    fn extinction(&mut self, survivors: u64, rng: &mut RlRng) -> u64 {
        let n = self.agents.len() as u64;
        if n <= survivors {
            return 0;
        }
        for i in (1..self.agents.len()).rev() {
            let j = rng.random_range(0..=i);
            self.agents.swap(i, j);
        }
        self.agents
            .sort_by_key(|a| std::cmp::Reverse(a.genotype.len()));
        self.agents.truncate(survivors as usize);
        n - survivors
    }

    fn snapshot<R: ReplicationRule + ?Sized>(&self, rule: &R) -> Snapshot {
        let mut sorted: Vec<&Genotype> = self.agents.iter().map(|a| &a.genotype).collect();
        sorted.sort_unstable();
        let mut b = SnapshotBuilder::default();
        let mut i = 0;
        while i < sorted.len() {
            let mut j = i;
            while j < sorted.len() && sorted[j] == sorted[i] {
                j += 1;
            }
            let g = sorted[i];
            let viable = rule.replicates(g);
            b.add(
                g.len(),
                (j - i) as u64,
                viable,
                viable && rule.is_complete(g),
            );
            i = j;
        }
        b.finish()
    }

    fn size(&self) -> u64 {
        self.agents.len() as u64
    }

    fn classes(&self) -> Vec<(Genotype, u32, u64)> {
        let mut keys: Vec<(Genotype, u32)> = self
            .agents
            .iter()
            .map(|a| (a.genotype.clone(), a.lifetime))
            .collect();
        keys.sort_unstable();
        let mut out: Vec<(Genotype, u32, u64)> = Vec::new();
        for (g, l) in keys {
            match out.last_mut() {
                Some((lg, ll, n)) if *lg == g && *ll == l => *n += 1,
                _ => out.push((g, l, 1)),
            }
        }
        out
    }
}
