//! Stored transition sequences Theta_t (eq. 4.2) and the rule that decides
//! what counts as a high reward.

use crate::error::{ReplayError, Result};
use crate::transition::StoredTransition;
use rl_core::ParamError;
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// A successful transition sequence Theta_t: up to `m_t` consecutive
/// transitions ending at a high reward, with the |TD error| of each
/// (eq. 4.2, `Delta(x : y)`).
///
/// Invariants, checked on construction and on load: non-empty, one |delta|
/// per transition, every |delta| finite and `>= 0`, and a chain in feature
/// space (each transition's next features are the next transition's
/// features). The data sit behind `Arc`s, so virtual sequences built from a
/// sequence share it instead of copying it.
///
/// ```
/// use replay::{Sequence, StoredTransition};
/// use rl_core::EpisodeStatus;
/// use rl_core::features::{FeatureMap, Tabular};
/// let f = Tabular::new(3)?;
/// let step = |s: usize, r: f64| StoredTransition::new(s, f.features(&s).unwrap(), 1, r, s + 1, f.features(&(s + 1)).unwrap(), EpisodeStatus::Running);
/// let seq = Sequence::new(vec![step(0, -10.0)?, step(1, 100.0)?], vec![10.0, 100.0])?;
/// assert_eq!(seq.max_abs_td(), 100.0);
/// assert!(Sequence::new(vec![step(0, 1.0)?], vec![]).is_err());
/// # Ok::<(), replay::ReplayError>(())
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct Sequence<S = ()> {
    transitions: Arc<[StoredTransition<S>]>,
    abs_td: Arc<[f64]>,
    max_abs_td: f64,
}

pub(crate) fn check_feature_chain<S>(ts: &[StoredTransition<S>]) -> Result<()> {
    if ts.windows(2).all(|w| w[0].x_next == w[1].x) {
        Ok(())
    } else {
        Err(ReplayError::InvalidSequence(
            "not a chain: a transition's next features differ from the next transition's features",
        ))
    }
}

impl<S> Sequence<S> {
    /// A checked sequence; `abs_td` may hold signed TD errors, their
    /// magnitudes are stored.
    pub fn new(transitions: Vec<StoredTransition<S>>, abs_td: Vec<f64>) -> Result<Self> {
        if transitions.is_empty() {
            return Err(ReplayError::InvalidSequence("empty"));
        }
        if abs_td.len() != transitions.len() {
            return Err(ReplayError::LengthMismatch {
                expected: transitions.len(),
                actual: abs_td.len(),
            });
        }
        let mut max_abs_td = 0.0f64;
        let mut abs = Vec::with_capacity(abs_td.len());
        for d in abs_td {
            if !d.is_finite() {
                return Err(rl_core::RlError::NonFinite {
                    what: "TD error",
                    value: d,
                }
                .into());
            }
            max_abs_td = max_abs_td.max(d.abs());
            abs.push(d.abs());
        }
        for t in &transitions {
            t.check()?;
        }
        check_feature_chain(&transitions)?;
        Ok(Sequence {
            transitions: transitions.into(),
            abs_td: abs.into(),
            max_abs_td,
        })
    }

    /// The transitions, first to last.
    pub fn transitions(&self) -> &[StoredTransition<S>] {
        &self.transitions
    }

    pub(crate) fn shared(&self) -> &Arc<[StoredTransition<S>]> {
        &self.transitions
    }

    /// The |TD error| of each transition, `Delta` of eq. 4.2.
    pub fn abs_td(&self) -> &[f64] {
        &self.abs_td
    }

    /// `W = max(Delta)`, the score Algorithm 3 compares (lines 6-9).
    pub fn max_abs_td(&self) -> f64 {
        self.max_abs_td
    }

    /// Number of transitions.
    pub fn len(&self) -> usize {
        self.transitions.len()
    }

    /// Always `false`: a sequence holds at least one transition.
    pub fn is_empty(&self) -> bool {
        false
    }
}

impl<S: Serialize> Serialize for Sequence<S> {
    fn serialize<Se: serde::Serializer>(&self, s: Se) -> std::result::Result<Se::Ok, Se::Error> {
        #[derive(Serialize)]
        struct Borrowed<'a, S: Serialize> {
            transitions: &'a [StoredTransition<S>],
            abs_td: &'a [f64],
        }
        Borrowed {
            transitions: &self.transitions,
            abs_td: &self.abs_td,
        }
        .serialize(s)
    }
}

impl<'de, S: DeserializeOwned> Deserialize<'de> for Sequence<S> {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        #[derive(Deserialize)]
        #[serde(bound(deserialize = "S: DeserializeOwned"))]
        struct Raw<S> {
            transitions: Vec<StoredTransition<S>>,
            abs_td: Vec<f64>,
        }
        let r = Raw::<S>::deserialize(d)?;
        Sequence::new(r.transitions, r.abs_td).map_err(serde::de::Error::custom)
    }
}

/// What counts as a high reward: the trigger that snapshots Theta_t
/// (section 4.3.1, "if a high reward is observed in transition k").
///
/// ```
/// use replay::{HighReward, HighRewardRule};
/// let mut fixed = HighRewardRule::new(HighReward::AtLeast(100.0))?;
/// assert!(fixed.observe(100.0));
/// assert!(!fixed.observe(-10.0));
/// // Online: above mean + 3 standard deviations of the rewards seen so far.
/// let mut online = HighRewardRule::new(HighReward::AboveMean { k_sigma: 3.0, warmup: 10 })?;
/// for _ in 0..50 { assert!(!online.observe(-10.0 + 0.1)); assert!(!online.observe(-10.0 - 0.1)); }
/// assert!(online.observe(100.0));
/// # Ok::<(), replay::ReplayError>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum HighReward {
    /// A reward `>= threshold` is high (the thesis's worlds: the +100 goal).
    AtLeast(f64),
    /// A reward above `mean + k_sigma * std` of all rewards observed before
    /// it is high, once `warmup` rewards have been seen: section 4.4's
    /// suggestion of "tracking ... the mean and variance of the rewards ...
    /// in an online manner" (Welford's running moments, population
    /// variance).
    AboveMean {
        /// Number of standard deviations above the mean.
        k_sigma: f64,
        /// Rewards to observe before any can count as high (`>= 1`).
        warmup: u64,
    },
}

/// A [`HighReward`] rule with its running reward statistics.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "RawRule")]
pub struct HighRewardRule {
    rule: HighReward,
    count: u64,
    mean: f64,
    m2: f64,
}

#[derive(Deserialize)]
struct RawRule {
    rule: HighReward,
    count: u64,
    mean: f64,
    m2: f64,
}

impl TryFrom<RawRule> for HighRewardRule {
    type Error = ReplayError;
    fn try_from(r: RawRule) -> Result<Self> {
        let mut rule = HighRewardRule::new(r.rule)?;
        if !(r.mean.is_finite() && r.m2.is_finite() && r.m2 >= 0.0) {
            return Err(ReplayError::Corrupt("reward statistics not finite".into()));
        }
        rule.count = r.count;
        rule.mean = r.mean;
        rule.m2 = r.m2;
        Ok(rule)
    }
}

impl HighRewardRule {
    /// A checked rule: a finite threshold, or a finite `k_sigma >= 0` and
    /// `warmup >= 1`.
    pub fn new(rule: HighReward) -> Result<Self> {
        match rule {
            HighReward::AtLeast(t) if !t.is_finite() => {
                return Err(ParamError::NotFinite {
                    name: "high-reward threshold",
                    value: t,
                }
                .into());
            }
            HighReward::AboveMean { k_sigma, warmup } => {
                if !(k_sigma.is_finite() && k_sigma >= 0.0) {
                    return Err(ParamError::OutOfRange {
                        name: "high-reward k_sigma",
                        range: "[0, inf)",
                        value: k_sigma,
                    }
                    .into());
                }
                if warmup == 0 {
                    return Err(ParamError::Zero {
                        name: "high-reward warmup",
                    }
                    .into());
                }
            }
            HighReward::AtLeast(_) => {}
        }
        Ok(HighRewardRule {
            rule,
            count: 0,
            mean: 0.0,
            m2: 0.0,
        })
    }

    /// The rule.
    pub fn rule(&self) -> HighReward {
        self.rule
    }

    /// Tests `reward` against the statistics of the rewards before it, then
    /// adds it to them. Non-finite rewards are never high and are not added.
    pub fn observe(&mut self, reward: f64) -> bool {
        if !reward.is_finite() {
            return false;
        }
        let high = match self.rule {
            HighReward::AtLeast(t) => reward >= t,
            HighReward::AboveMean { k_sigma, warmup } => {
                let std = if self.count > 0 {
                    (self.m2 / self.count as f64).sqrt()
                } else {
                    0.0
                };
                self.count >= warmup && reward > self.mean + k_sigma * std
            }
        };
        self.count += 1;
        let d = reward - self.mean;
        self.mean += d / self.count as f64;
        self.m2 += d * (reward - self.mean);
        high
    }
}
