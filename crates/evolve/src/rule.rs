//! Replication rules (Algorithm 8, line 7): which genotypes may
//! self-replicate. A rule is pluggable; the thesis's two ship here.
//!
//! A rule must be a deterministic function of the genotype: every copy of a
//! genotype shares its fate, which is what lets [`crate::Population`] treat a
//! class of identical agents at once.

use crate::error::{EvolveError, Result};

/// A genotype: a sequence of fundamental elements (elements of E).
pub type Genotype = Vec<u32>;

/// The rule that decides which agents self-replicate, and the set E of
/// fundamental elements their genotypes are made of.
///
/// A rule of your own: genotypes whose elements sum to at most 10.
///
/// ```
/// use evolve::ReplicationRule;
///
/// struct SmallSum;
/// impl ReplicationRule for SmallSum {
///     fn name(&self) -> &str { "small sum" }
///     fn alphabet(&self) -> &[u32] { &[1, 2, 3] }
///     fn replicates(&self, g: &[u32]) -> bool {
///         !g.is_empty() && g.iter().sum::<u32>() <= 10
///     }
/// }
/// assert!(SmallSum.replicates(&[3, 3, 3]));
/// assert!(!SmallSum.replicates(&[3, 3, 3, 3]));
/// assert!(!SmallSum.is_complete(&[1]));
/// ```
pub trait ReplicationRule: Sync {
    /// A short name for reports.
    fn name(&self) -> &str;

    /// The set E of fundamental elements, without repetition. Additive
    /// mutations append one of them, drawn uniformly.
    fn alphabet(&self) -> &[u32];

    /// Whether an agent with genotype `g` self-replicates. Must be a
    /// deterministic function of `g`.
    fn replicates(&self, g: &[u32]) -> bool;

    /// Whether `g` solves the problem completely (for the primes problem:
    /// the whole sequence of primes up to N). Defaults to never.
    fn is_complete(&self, g: &[u32]) -> bool {
        let _ = g;
        false
    }
}

impl<R: ReplicationRule + ?Sized> ReplicationRule for &R {
    fn name(&self) -> &str {
        (**self).name()
    }
    fn alphabet(&self) -> &[u32] {
        (**self).alphabet()
    }
    fn replicates(&self, g: &[u32]) -> bool {
        (**self).replicates(g)
    }
    fn is_complete(&self, g: &[u32]) -> bool {
        (**self).is_complete(g)
    }
}

/// The primes problem (thesis section 6.2): E = {1, ..., N}; an agent
/// replicates iff its genotype is the sequence of consecutive primes from 2
/// without repetition (2, 3, 5, ...), of any length up to the number of
/// primes <= N. The empty genotype does not replicate.
///
/// ```
/// use evolve::{Primes, ReplicationRule};
///
/// let rule = Primes::new(100)?;
/// assert_eq!(rule.primes().len(), 25);
/// assert!(rule.replicates(&[2, 3, 5]));
/// assert!(!rule.replicates(&[2, 5]));      // not consecutive
/// assert!(!rule.replicates(&[3, 5]));      // does not start at 2
/// assert!(!rule.replicates(&[2, 3, 3]));   // repetition
/// assert!(rule.is_complete(rule.primes()));
/// assert!(Primes::new(1).is_err());
/// # Ok::<(), evolve::EvolveError>(())
/// ```
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Primes {
    n: u32,
    primes: Vec<u32>,
    alphabet: Vec<u32>,
}

impl Primes {
    /// The problem for the primes up to `n` (thesis: N = 100). Fails for
    /// `n < 2`.
    pub fn new(n: u32) -> Result<Self> {
        if n < 2 {
            return Err(EvolveError::PrimesBelowTwo { n });
        }
        // Sieve of Eratosthenes.
        let mut is_prime = vec![true; n as usize + 1];
        is_prime[0] = false;
        is_prime[1] = false;
        let mut i = 2usize;
        while i * i <= n as usize {
            if is_prime[i] {
                for j in (i * i..=n as usize).step_by(i) {
                    is_prime[j] = false;
                }
            }
            i += 1;
        }
        let primes = (2..=n).filter(|&p| is_prime[p as usize]).collect();
        Ok(Primes {
            n,
            primes,
            alphabet: (1..=n).collect(),
        })
    }

    /// N.
    pub fn n(&self) -> u32 {
        self.n
    }

    /// The primes up to N, in order: the complete solution.
    pub fn primes(&self) -> &[u32] {
        &self.primes
    }
}

impl ReplicationRule for Primes {
    fn name(&self) -> &str {
        "primes"
    }
    fn alphabet(&self) -> &[u32] {
        &self.alphabet
    }
    fn replicates(&self, g: &[u32]) -> bool {
        !g.is_empty() && self.primes.starts_with(g)
    }
    fn is_complete(&self, g: &[u32]) -> bool {
        g == self.primes.as_slice()
    }
}

/// OneMax (Eshelman 1991; thesis section 6.2): E = {0, 1}; an agent
/// replicates iff every element of its genotype is 1 (and it has at least
/// one). With a target length, a genotype of that many 1s is complete.
///
/// ```
/// use evolve::{OneMax, ReplicationRule};
///
/// let rule = OneMax::new().with_target(3);
/// assert!(rule.replicates(&[1, 1]));
/// assert!(!rule.replicates(&[1, 0]));
/// assert!(!rule.replicates(&[]));
/// assert!(rule.is_complete(&[1, 1, 1]));
/// assert_eq!(rule.alphabet(), &[0, 1]);
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct OneMax {
    target: Option<usize>,
}

impl OneMax {
    /// OneMax without a target length (complexity can grow without bound).
    pub fn new() -> Self {
        OneMax { target: None }
    }

    /// The same rule, complete at `len` ones.
    pub fn with_target(self, len: usize) -> Self {
        OneMax { target: Some(len) }
    }
}

impl ReplicationRule for OneMax {
    fn name(&self) -> &str {
        "OneMax"
    }
    fn alphabet(&self) -> &[u32] {
        &[0, 1]
    }
    fn replicates(&self, g: &[u32]) -> bool {
        !g.is_empty() && g.iter().all(|&e| e == 1)
    }
    fn is_complete(&self, g: &[u32]) -> bool {
        self.target.is_some_and(|t| g.len() >= t) && self.replicates(g)
    }
}

/// Checks that a rule's alphabet is usable.
pub(crate) fn check_alphabet(rule: &(impl ReplicationRule + ?Sized)) -> Result<()> {
    if rule.alphabet().is_empty() {
        Err(EvolveError::EmptyAlphabet)
    } else {
        Ok(())
    }
}
