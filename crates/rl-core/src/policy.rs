//! Action selection from action values.
//!
//! Policies see the Q-values of the current state (rurel's mistake was
//! exploration that could not) and draw every random choice from the
//! generator passed in (no global RNG).

use crate::error::{Result, RlError};
use crate::params::{Probability, Temperature};
use rand::{Rng, RngExt};
use serde::{Deserialize, Serialize};

fn non_empty(q: &[f64]) -> Result<()> {
    if q.is_empty() {
        Err(RlError::NoActions)
    } else {
        Ok(())
    }
}

fn finite(q: &[f64]) -> Result<()> {
    match q.iter().find(|v| !v.is_finite()) {
        Some(&value) => Err(RlError::NonFinite {
            what: "action value",
            value,
        }),
        None => Ok(()),
    }
}

/// A greedy action, ties broken uniformly at random.
///
/// One pass with reservoir sampling: the k-th maximum seen replaces the
/// current choice with probability 1/k, so each of the tied actions is
/// chosen with probability 1/(number of ties). With a unique maximum no
/// random number is drawn.
///
/// ```
/// use rl_core::policy::greedy;
/// use rl_core::seed::Seed;
/// let mut rng = Seed::root(0).rng();
/// assert_eq!(greedy(&[0.0, 3.0, 1.0], &mut rng)?, 1);
/// let a = greedy(&[2.0, 2.0, 1.0], &mut rng)?;
/// assert!(a == 0 || a == 1);
/// # Ok::<(), rl_core::RlError>(())
/// ```
pub fn greedy<R: Rng + ?Sized>(q: &[f64], rng: &mut R) -> Result<usize> {
    non_empty(q)?;
    finite(q)?;
    let mut best = 0;
    let mut ties = 1u32;
    for (a, &v) in q.iter().enumerate().skip(1) {
        if v > q[best] {
            best = a;
            ties = 1;
        } else if v == q[best] {
            ties += 1;
            if rng.random_range(0..ties) == 0 {
                best = a;
            }
        }
    }
    Ok(best)
}

/// Chooses an action given the Q-values of the current state.
///
/// Policies are generic over the caller's generator, so every draw comes
/// from a seeded stream. A policy of your own:
///
/// ```
/// use rand::{Rng, RngExt};
/// use rl_core::policy::{greedy, Policy};
/// use rl_core::seed::Seed;
///
/// /// Greedy, except that action 0 ("hold") is never chosen at random.
/// struct NoisyMover(f64);
/// impl Policy for NoisyMover {
///     fn select<R: Rng + ?Sized>(&self, q: &[f64], rng: &mut R) -> rl_core::Result<usize> {
///         if q.len() > 1 && rng.random_bool(self.0) {
///             Ok(rng.random_range(1..q.len()))
///         } else {
///             greedy(q, rng)
///         }
///     }
/// }
/// let mut rng = Seed::root(0).rng();
/// let a = NoisyMover(0.5).select(&[1.0, 0.0, 0.0], &mut rng)?;
/// assert!(a < 3);
/// assert_eq!(NoisyMover(0.0).select(&[1.0, 0.0, 0.0], &mut rng)?, 0);
/// # Ok::<(), rl_core::RlError>(())
/// ```
pub trait Policy {
    /// An action in `0..q.len()`.
    fn select<R: Rng + ?Sized>(&self, q: &[f64], rng: &mut R) -> Result<usize>;
}

/// Always greedy, ties broken uniformly.
///
/// ```
/// use rl_core::policy::{Greedy, Policy};
/// use rl_core::seed::Seed;
/// let mut rng = Seed::root(0).rng();
/// assert_eq!(Greedy.select(&[-1.0, 4.0, 2.0], &mut rng)?, 1);
/// assert!(Greedy.select(&[], &mut rng).is_err());
/// assert!(Greedy.select(&[0.0, f64::NAN], &mut rng).is_err());
/// # Ok::<(), rl_core::RlError>(())
/// ```
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Greedy;

impl Policy for Greedy {
    fn select<R: Rng + ?Sized>(&self, q: &[f64], rng: &mut R) -> Result<usize> {
        greedy(q, rng)
    }
}

/// With probability epsilon a uniformly random action (possibly the greedy
/// one), otherwise greedy.
///
/// ```
/// use rl_core::policy::{EpsilonGreedy, Policy};
/// use rl_core::seed::Seed;
/// let policy = EpsilonGreedy::new(0.0)?;
/// assert_eq!(policy.select(&[0.0, 1.0], &mut Seed::root(1).rng())?, 1);
/// assert!(EpsilonGreedy::new(1.2).is_err());
/// # Ok::<(), rl_core::RlError>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EpsilonGreedy {
    epsilon: Probability,
}

impl EpsilonGreedy {
    /// Exploration probability `epsilon` in [0, 1].
    pub fn new(epsilon: f64) -> Result<Self> {
        Ok(EpsilonGreedy {
            epsilon: Probability::new(epsilon)?,
        })
    }

    /// The exploration probability.
    pub fn epsilon(&self) -> Probability {
        self.epsilon
    }
}

impl Policy for EpsilonGreedy {
    fn select<R: Rng + ?Sized>(&self, q: &[f64], rng: &mut R) -> Result<usize> {
        non_empty(q)?;
        if rng.random_bool(self.epsilon.get()) {
            finite(q)?;
            Ok(rng.random_range(0..q.len()))
        } else {
            greedy(q, rng)
        }
    }
}

/// Boltzmann exploration: `P(a) = exp(Q(a)/T) / sum exp(Q(b)/T)`.
///
/// ```
/// use rl_core::policy::{Policy, Softmax};
/// use rl_core::seed::Seed;
/// let policy = Softmax::new(1e-3)?; // nearly greedy
/// assert_eq!(policy.select(&[0.0, 1.0, 0.5], &mut Seed::root(1).rng())?, 1);
/// # Ok::<(), rl_core::RlError>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Softmax {
    temperature: Temperature,
}

impl Softmax {
    /// Temperature `T > 0`.
    pub fn new(temperature: f64) -> Result<Self> {
        Ok(Softmax {
            temperature: Temperature::new(temperature)?,
        })
    }

    /// The action probabilities for `q`, written into `out`.
    ///
    /// ```
    /// use rl_core::policy::Softmax;
    /// let mut p = Vec::new();
    /// Softmax::new(1.0)?.probabilities_into(&[0.0, 0.0], &mut p)?;
    /// assert_eq!(p, [0.5, 0.5]);
    /// // Large values do not overflow: only differences matter.
    /// Softmax::new(1.0)?.probabilities_into(&[1000.0, 1000.0 + 2f64.ln()], &mut p)?;
    /// assert!((p[1] - 2.0 / 3.0).abs() < 1e-12);
    /// # Ok::<(), rl_core::RlError>(())
    /// ```
    pub fn probabilities_into(&self, q: &[f64], out: &mut Vec<f64>) -> Result<()> {
        non_empty(q)?;
        finite(q)?;
        // Subtracting the maximum keeps every exponent <= 0: no overflow,
        // and the maximum's term is exactly 1, so the sum is >= 1.
        let max = q.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let t = self.temperature.get();
        out.clear();
        out.extend(q.iter().map(|&v| ((v - max) / t).exp()));
        let sum: f64 = out.iter().sum();
        out.iter_mut().for_each(|p| *p /= sum);
        Ok(())
    }
}

impl Policy for Softmax {
    fn select<R: Rng + ?Sized>(&self, q: &[f64], rng: &mut R) -> Result<usize> {
        let mut p = Vec::with_capacity(q.len());
        self.probabilities_into(q, &mut p)?;
        let u: f64 = rng.random();
        let mut acc = 0.0;
        for (a, &pa) in p.iter().enumerate() {
            acc += pa;
            if u < acc {
                return Ok(a);
            }
        }
        // Rounding left `acc` a hair below 1: the last action with mass.
        Ok(p.iter().rposition(|&pa| pa > 0.0).unwrap_or(0))
    }
}

/// The advised policy of ch. 5 (epsilon-beta-greedy): a random action with
/// probability epsilon, the advisor's action with probability beta, the
/// greedy action otherwise.
///
/// ```
/// use rl_core::policy::EpsilonBetaGreedy;
/// use rl_core::seed::Seed;
/// let policy = EpsilonBetaGreedy::new(0.0, 1.0)?; // always follow advice
/// assert_eq!(policy.select(&[5.0, 0.0, 0.0], 2, &mut Seed::root(0).rng())?, 2);
/// assert!(EpsilonBetaGreedy::new(0.6, 0.6).is_err()); // epsilon + beta > 1
/// # Ok::<(), rl_core::RlError>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EpsilonBetaGreedy {
    epsilon: Probability,
    beta: Probability,
}

impl EpsilonBetaGreedy {
    /// Probabilities `epsilon` and `beta` with `epsilon + beta <= 1`.
    pub fn new(epsilon: f64, beta: f64) -> Result<Self> {
        let epsilon = Probability::new(epsilon)?;
        let beta = Probability::new(beta)?;
        Probability::new(epsilon.get() + beta.get()).map_err(|_| {
            crate::ParamError::OutOfRange {
                name: "epsilon + beta",
                range: "[0, 1]",
                value: epsilon.get() + beta.get(),
            }
        })?;
        Ok(EpsilonBetaGreedy { epsilon, beta })
    }

    /// The exploration probability.
    pub fn epsilon(&self) -> Probability {
        self.epsilon
    }

    /// The probability of following advice.
    pub fn beta(&self) -> Probability {
        self.beta
    }

    /// An action for values `q`, given the advisor's action `advice`.
    pub fn select<R: Rng + ?Sized>(&self, q: &[f64], advice: usize, rng: &mut R) -> Result<usize> {
        non_empty(q)?;
        crate::env::check_action(advice, q.len())?;
        let u: f64 = rng.random();
        if u < self.epsilon.get() {
            Ok(rng.random_range(0..q.len()))
        } else if u < self.epsilon.get() + self.beta.get() {
            Ok(advice)
        } else {
            greedy(q, rng)
        }
    }
}
