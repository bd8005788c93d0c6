//! The population as counts of distinct (genotype, lifetime) classes.
//!
//! Populations grow exponentially and are mostly identical copies, so a
//! class of `n` identical agents is stepped at once: its `n` offspring split
//! into `Binomial(n, Pm)` mutated ones, those into `Binomial(m, 1/2)`
//! additive ones, and the additive (subtractive) ones spread uniformly over
//! the elements of E (the positions of the genotype) by a multinomial draw.
//! A generation therefore costs time in the number of distinct classes, not
//! in the number of agents, and has exactly the distribution of the
//! per-agent loop ([`crate::NaivePopulation`]).
//!
//! **Exactness bound.** Counts are `u64`. A generation is run only from a
//! population of at most [`EXACT_LIMIT`] = 2^63 - 1 (about 9.2 x 10^18)
//! agents; it at most doubles the population, so every count stays exact.
//! A generation that would start above the limit is refused with
//! [`EvolveError::CountLimit`] (a run stops there with
//! [`crate::StopReason::CountLimit`]): there is no approximation, no
//! saturation and no silent overflow.

use std::collections::BTreeMap;

use rand::RngExt;
use rl_core::persist::Persist;
use rl_core::seed::RlRng;
use serde::{Deserialize, Serialize};

use crate::error::{EvolveError, Result};
use crate::model::{PopulationModel, binomial, hypergeometric, uniform_multinomial};
use crate::rule::{Genotype, ReplicationRule, check_alphabet};
use crate::stats::{Snapshot, SnapshotBuilder, StepCounts};

/// The largest population from which a generation is run exactly:
/// 2^63 - 1 agents.
pub const EXACT_LIMIT: u64 = (1 << 63) - 1;

/// The agents of one genotype: `counts[l - 1]` agents of lifetime `l`.
#[derive(Debug, Clone, PartialEq, Eq)]
struct Class {
    counts: Vec<u64>,
    /// The rule's verdict on the genotype, cached on first use.
    viable: Option<bool>,
}

/// A population stored as counts of distinct (genotype, lifetime) classes,
/// in genotype order.
///
/// ```
/// use evolve::{OneMax, Population, PopulationModel};
/// use rl_core::seed::Seed;
///
/// let rule = OneMax::new();
/// let mut rng = Seed::root(1).rng();
/// let mut pop = Population::seeded(&rule, 1_000_000, 4, &mut rng)?;
/// assert_eq!(pop.size(), 1_000_000);
/// // A million agents, but only two genotypes ([0] and [1]) of one lifetime.
/// assert_eq!(pop.classes().len(), 2);
/// let step = pop.generation(&rule, 0.2, &mut rng)?;
/// // The [0]s die, the [1]s replicate once each.
/// assert_eq!(pop.size(), 1_000_000 + step.births - step.deaths());
/// # Ok::<(), evolve::EvolveError>(())
/// ```
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(try_from = "SavedPopulation", into = "SavedPopulation")]
pub struct Population {
    lifetime: u32,
    total: u64,
    classes: BTreeMap<Box<[u32]>, Class>,
}

/// The serialised form of a [`Population`]: its lifetime L and its classes
/// as (genotype, counts by lifetime 1..=L), in strictly increasing genotype
/// order.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct SavedPopulation {
    lifetime: u32,
    classes: Vec<(Vec<u32>, Vec<u64>)>,
}

impl From<Population> for SavedPopulation {
    fn from(p: Population) -> Self {
        SavedPopulation {
            lifetime: p.lifetime,
            classes: p
                .classes
                .into_iter()
                .map(|(g, c)| (g.into_vec(), c.counts))
                .collect(),
        }
    }
}

impl TryFrom<SavedPopulation> for Population {
    type Error = EvolveError;
    fn try_from(s: SavedPopulation) -> Result<Self> {
        let bad = |m: String| EvolveError::InvalidPopulation(m);
        if s.lifetime == 0 {
            return Err(bad("lifetime L is 0".into()));
        }
        let mut total = 0u64;
        let mut classes = BTreeMap::new();
        let mut last: Option<&[u32]> = None;
        for (g, counts) in &s.classes {
            if last.is_some_and(|l| l >= g.as_slice()) {
                return Err(bad("genotypes not in strictly increasing order".into()));
            }
            last = Some(g);
            if counts.len() != s.lifetime as usize {
                return Err(bad(format!(
                    "{} lifetime counts for L = {}",
                    counts.len(),
                    s.lifetime
                )));
            }
            let sum = counts
                .iter()
                .try_fold(0u64, |a, &c| a.checked_add(c))
                .ok_or_else(|| bad("counts overflow u64".into()))?;
            if sum == 0 {
                return Err(bad("a class with no agents".into()));
            }
            total = total
                .checked_add(sum)
                .ok_or_else(|| bad("population overflows u64".into()))?;
        }
        for (g, counts) in s.classes {
            classes.insert(
                g.into_boxed_slice(),
                Class {
                    counts,
                    viable: None,
                },
            );
        }
        Ok(Population {
            lifetime: s.lifetime,
            total,
            classes,
        })
    }
}

impl Persist for Population {
    const KIND: &'static str = "evolve/Population";
    const SCHEMA: u16 = 1;
}

impl Population {
    /// An empty population of lifetime `lifetime`.
    pub fn empty(lifetime: u32) -> Result<Self> {
        rl_core::params::nonzero("lifetime L", lifetime as usize)?;
        Ok(Population {
            lifetime,
            total: 0,
            classes: BTreeMap::new(),
        })
    }

    /// Adds `count` agents of genotype `genotype` and lifetime `lifetime`
    /// (1..=L).
    pub fn add(&mut self, genotype: &[u32], lifetime: u32, count: u64) -> Result<()> {
        if lifetime == 0 || lifetime > self.lifetime {
            return Err(EvolveError::InvalidPopulation(format!(
                "lifetime {lifetime} outside 1..={}",
                self.lifetime
            )));
        }
        let total = self
            .total
            .checked_add(count)
            .ok_or_else(|| EvolveError::InvalidPopulation("population overflows u64".into()))?;
        if count == 0 {
            return Ok(());
        }
        let l = self.lifetime as usize;
        let class = self
            .classes
            .entry(genotype.into())
            .or_insert_with(|| Class {
                counts: vec![0; l],
                viable: None,
            });
        class.counts[lifetime as usize - 1] += count;
        self.total = total;
        Ok(())
    }

    /// L, the lifetime of newborn agents.
    pub fn lifetime(&self) -> u32 {
        self.lifetime
    }

    /// Number of distinct genotypes.
    pub fn distinct(&self) -> usize {
        self.classes.len()
    }

    fn insert_newborns(
        next: &mut BTreeMap<Box<[u32]>, Class>,
        rule: &(impl ReplicationRule + ?Sized),
        genotype: Box<[u32]>,
        l: usize,
        count: u64,
    ) {
        let class = next.entry(genotype).or_insert_with_key(|g| Class {
            counts: vec![0; l],
            viable: Some(rule.replicates(g)),
        });
        class.counts[l - 1] += count;
    }
}

impl PopulationModel for Population {
    fn seeded<R: ReplicationRule + ?Sized>(
        rule: &R,
        agents: u64,
        lifetime: u32,
        rng: &mut RlRng,
    ) -> Result<Self> {
        check_alphabet(rule)?;
        rl_core::params::nonzero("initial agents Na", usize::from(agents != 0))?;
        let mut pop = Population::empty(lifetime)?;
        let e = rule.alphabet();
        let mut split = Vec::new();
        uniform_multinomial(agents, e.len(), rng, &mut split);
        for (i, n) in split {
            pop.add(&[e[i]], lifetime, n)?;
        }
        Ok(pop)
    }

    fn generation<R: ReplicationRule + ?Sized>(
        &mut self,
        rule: &R,
        mutation: f64,
        rng: &mut RlRng,
    ) -> Result<StepCounts> {
        if self.total > EXACT_LIMIT {
            return Err(EvolveError::CountLimit {
                population: self.total,
                limit: EXACT_LIMIT,
            });
        }
        let e = rule.alphabet();
        let l = self.lifetime as usize;
        let mut step = StepCounts::default();
        let old = std::mem::take(&mut self.classes);
        let mut next: BTreeMap<Box<[u32]>, Class> = BTreeMap::new();
        let mut split = Vec::new();
        for (g, class) in old {
            let n: u64 = class.counts.iter().sum();
            let viable = class.viable.unwrap_or_else(|| rule.replicates(&g));
            if !viable {
                step.failed_rule += n;
                continue;
            }
            // Parents: one generation older; those at lifetime 1 expire.
            step.expired += class.counts[0];
            step.births += n;
            let mutated = binomial(n, mutation, rng);
            let additive = binomial(mutated, 0.5, rng);
            let subtractive = mutated - additive;
            step.mutated += mutated;
            let mut counts = vec![0; l];
            counts[..l - 1].copy_from_slice(&class.counts[1..]);
            // Identical offspring join their parent's genotype at lifetime L.
            counts[l - 1] += n - mutated;
            if counts.iter().any(|&c| c > 0) {
                let entry = next.entry(g.clone()).or_insert_with(|| Class {
                    counts: vec![0; l],
                    viable: Some(true),
                });
                for (a, b) in entry.counts.iter_mut().zip(&counts) {
                    *a += b;
                }
            }
            // Additive: a uniformly drawn element of E appended.
            uniform_multinomial(additive, e.len(), rng, &mut split);
            for &(i, k) in &split {
                let mut child = Vec::with_capacity(g.len() + 1);
                child.extend_from_slice(&g);
                child.push(e[i]);
                Self::insert_newborns(&mut next, rule, child.into_boxed_slice(), l, k);
            }
            // Subtractive: a uniformly drawn position removed.
            uniform_multinomial(subtractive, g.len(), rng, &mut split);
            for &(i, k) in &split {
                let mut child = Vec::with_capacity(g.len());
                child.extend_from_slice(&g[..i]);
                child.extend_from_slice(&g[i + 1..]);
                Self::insert_newborns(&mut next, rule, child.into_boxed_slice(), l, k);
            }
        }
        self.classes = next;
        // total <= 2^63 - 1, so total + births <= 2^64 - 2: no overflow.
        self.total = self.total + step.births - step.deaths();
        Ok(step)
    }

    /// Keeps the `survivors` most complex agents: whole lengths are kept
    /// from the longest down while they fit; at the first length that does
    /// not fit entirely (the boundary), the remaining places go to agents
    /// drawn uniformly at random without replacement among that length's
    /// agents (whatever their genotype or lifetime: successive
    /// hypergeometric draws over its classes); shorter agents are removed.
    fn extinction(&mut self, survivors: u64, rng: &mut RlRng) -> u64 {
        if self.total <= survivors {
            return 0;
        }
        let mut by_len: BTreeMap<usize, u64> = BTreeMap::new();
        for (g, c) in &self.classes {
            *by_len.entry(g.len()).or_default() += c.counts.iter().sum::<u64>();
        }
        let mut kept = 0u64;
        let mut boundary = (0usize, 0u64, 0u64); // (length, its agents, places left)
        for (&len, &n) in by_len.iter().rev() {
            if kept + n <= survivors {
                kept += n;
            } else {
                boundary = (len, n, survivors - kept);
                break;
            }
        }
        let (b_len, mut left_total, mut left_places) = boundary;
        let removed = self.total - survivors;
        self.classes.retain(|g, c| {
            if g.len() > b_len {
                return true;
            }
            if g.len() < b_len {
                return false;
            }
            for count in c.counts.iter_mut() {
                let keep = hypergeometric(left_total, *count, left_places, rng);
                left_total -= *count;
                left_places -= keep;
                *count = keep;
            }
            c.counts.iter().any(|&x| x > 0)
        });
        self.total = survivors;
        removed
    }

    fn snapshot<R: ReplicationRule + ?Sized>(&self, rule: &R) -> Snapshot {
        let mut b = SnapshotBuilder::default();
        for (g, c) in &self.classes {
            let viable = c.viable.unwrap_or_else(|| rule.replicates(g));
            let complete = viable && rule.is_complete(g);
            b.add(g.len(), c.counts.iter().sum(), viable, complete);
        }
        b.finish()
    }

    fn size(&self) -> u64 {
        self.total
    }

    fn classes(&self) -> Vec<(Genotype, u32, u64)> {
        let mut out = Vec::new();
        for (g, c) in &self.classes {
            for (i, &n) in c.counts.iter().enumerate() {
                if n > 0 {
                    out.push((g.to_vec(), i as u32 + 1, n));
                }
            }
        }
        out
    }
}

/// Draws an element of E uniformly (shared with the naive population).
pub(crate) fn random_element(e: &[u32], rng: &mut RlRng) -> u32 {
    e[rng.random_range(0..e.len())]
}
