//! The library L of successful transition sequences, kept by Algorithm 3.

use crate::error::{ReplayError, Result};
use crate::sequence::Sequence;
use rl_core::ParamError;
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

/// What [`SequenceLibrary::offer`] did with a sequence.
///
/// ```
/// use replay::Admission;
/// assert!(Admission::Admitted { evicted: false }.is_admitted());
/// assert!(!Admission::Rejected.is_admitted());
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Admission {
    /// The sequence joined the library; `evicted` says whether the oldest
    /// sequence was dropped to keep at most `l`.
    Admitted {
        /// Whether the oldest sequence was dropped.
        evicted: bool,
    },
    /// The sequence failed the test `W_new * tau > max(W)`.
    Rejected,
}

impl Admission {
    /// `true` for [`Admission::Admitted`].
    pub fn is_admitted(self) -> bool {
        matches!(self, Admission::Admitted { .. })
    }
}

/// The replay library L (Algorithm 3): at most `l` transition sequences,
/// oldest first.
///
/// A new sequence with score `W_new = max(Delta_new)` is admitted when
/// `W_new * tau > max_j W_j` (line 10) and appended; if the library then
/// holds more than `l` sequences the oldest are dropped (lines 12-14), so
/// the library keeps the latest admitted sequences. The rule is implemented
/// as written (DESIGN.md open point 5): with `tau = 1` (the thesis's value)
/// a sequence is admitted only if its largest |TD error| *strictly beats*
/// the best in the library, and the maximum over an empty library is taken
/// as `-inf`, so an empty library admits anything. `tau > 1` makes the
/// library less exclusive ("tau-close"), `tau < 1` more.
///
/// Algorithm 3 line 13 writes the kept range as `Theta_{nt-l} ... Theta_nt`,
/// which is `l + 1` sequences; we keep exactly `l`, as the text says ("we
/// maintain a fixed number (l)").
///
/// ```
/// use replay::{SequenceLibrary, Sequence, StoredTransition};
/// use rl_core::EpisodeStatus;
/// use rl_core::features::ActiveFeatures;
///
/// let seq = |td: f64| {
///     let x = ActiveFeatures::from_indices(1, [0]).unwrap();
///     Sequence::new(vec![StoredTransition::new((), x.clone(), 0, 1.0, (), x, EpisodeStatus::Running).unwrap()], vec![td]).unwrap()
/// };
/// let mut lib = SequenceLibrary::new(1.0, 2)?;
/// assert!(lib.offer(seq(5.0)).is_admitted());   // empty library admits
/// assert!(!lib.offer(seq(5.0)).is_admitted());  // ties do not beat the best
/// assert!(lib.offer(seq(6.0)).is_admitted());
/// assert!(lib.offer(seq(7.0)).is_admitted());   // evicts the oldest
/// assert_eq!(lib.len(), 2);
/// # Ok::<(), replay::ReplayError>(())
/// ```
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(bound(serialize = "S: Serialize"))]
pub struct SequenceLibrary<S = ()> {
    tau: f64,
    capacity: usize,
    sequences: VecDeque<Sequence<S>>,
}

impl<'de, S: DeserializeOwned> Deserialize<'de> for SequenceLibrary<S> {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        #[derive(Deserialize)]
        #[serde(bound(deserialize = "S: DeserializeOwned"))]
        struct Raw<S> {
            tau: f64,
            capacity: usize,
            sequences: VecDeque<Sequence<S>>,
        }
        let r = Raw::<S>::deserialize(d)?;
        let mut lib = SequenceLibrary::new(r.tau, r.capacity).map_err(serde::de::Error::custom)?;
        if r.sequences.len() > r.capacity {
            return Err(serde::de::Error::custom(ReplayError::Corrupt(format!(
                "library holds {} sequences, more than l = {}",
                r.sequences.len(),
                r.capacity
            ))));
        }
        lib.sequences = r.sequences;
        Ok(lib)
    }
}

impl<S> SequenceLibrary<S> {
    /// A library with exclusivity `tau` (finite, `> 0`) holding at most
    /// `l >= 1` sequences.
    pub fn new(tau: f64, l: usize) -> Result<Self> {
        if !(tau.is_finite() && tau > 0.0) {
            return Err(ParamError::OutOfRange {
                name: "library exclusivity tau",
                range: "(0, inf)",
                value: tau,
            }
            .into());
        }
        rl_core::params::nonzero("library size l", l)?;
        Ok(SequenceLibrary {
            tau,
            capacity: l,
            // A hint only (l may be a declared, huge size): grows as needed.
            sequences: VecDeque::with_capacity(l.saturating_add(1).min(1024)),
        })
    }

    /// `max_j W_j` over the library, `-inf` when empty (Alg. 3 lines 7-9).
    pub fn best_score(&self) -> f64 {
        self.sequences
            .iter()
            .map(Sequence::max_abs_td)
            .fold(f64::NEG_INFINITY, f64::max)
    }

    /// Whether a sequence scoring `w_new` would be admitted now (line 10).
    pub fn would_admit(&self, w_new: f64) -> bool {
        w_new * self.tau > self.best_score()
    }

    /// Algorithm 3: admits `seq` if `W_new * tau > max(W)`, then trims the
    /// library to its `l` latest sequences.
    pub fn offer(&mut self, seq: Sequence<S>) -> Admission {
        if !self.would_admit(seq.max_abs_td()) {
            return Admission::Rejected;
        }
        self.sequences.push_back(seq);
        let evicted = self.sequences.len() > self.capacity;
        if evicted {
            self.sequences.pop_front();
        }
        Admission::Admitted { evicted }
    }

    /// The sequences, oldest first.
    pub fn iter(&self) -> impl DoubleEndedIterator<Item = &Sequence<S>> + ExactSizeIterator {
        self.sequences.iter()
    }

    /// Number of sequences held.
    pub fn len(&self) -> usize {
        self.sequences.len()
    }

    /// `true` when no sequence is held.
    pub fn is_empty(&self) -> bool {
        self.sequences.is_empty()
    }

    /// The exclusivity parameter tau.
    pub fn tau(&self) -> f64 {
        self.tau
    }

    /// The maximum number of sequences `l`.
    pub fn capacity(&self) -> usize {
        self.capacity
    }
}
