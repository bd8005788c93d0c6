//! Sparse replacing eligibility traces (thesis eq. 2.7-2.8).

use crate::error::{DimensionError, Result, RlError};
use serde::{Deserialize, Serialize};

const ABSENT: u32 = u32::MAX;

/// Eligibility traces over a weight vector, stored sparsely.
///
/// With binary features only a few weights are eligible at a time, so the
/// non-zero traces are kept as a compact list of `(weight index, trace)`
/// plus a position map for O(1) replacement. Decay and the weight update
/// walk only the list, in one pass ([`apply_and_decay`](Self::apply_and_decay)).
/// Entries that decay below a threshold are dropped, which bounds the list
/// at about `active features x ln(threshold) / ln(gamma lambda)` entries.
///
/// ```
/// use rl_core::traces::SparseTraces;
/// let mut e = SparseTraces::new(10);
/// e.replace(3)?;
/// e.decay(0.5, 0.3);
/// assert_eq!(e.get(3), 0.5);
/// e.decay(0.5, 0.3); // 0.25 < 0.3: dropped
/// assert!(e.is_empty());
/// # Ok::<(), rl_core::RlError>(())
/// ```
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(try_from = "RawTraces", into = "RawTraces")]
pub struct SparseTraces {
    /// Weight index of each non-zero trace.
    index: Vec<u32>,
    /// Its trace, parallel to `index`.
    value: Vec<f64>,
    /// Position in the list of each weight's trace, or `ABSENT`.
    position: Vec<u32>,
}

impl PartialEq for SparseTraces {
    /// Equal when they hold the same traces, whatever the list order.
    fn eq(&self, other: &Self) -> bool {
        self.position.len() == other.position.len()
            && self.len() == other.len()
            && self.iter().all(|(i, v)| other.get(i) == v)
    }
}

impl SparseTraces {
    /// Traces for a weight vector of length `len` (below 2^32 - 1), all zero.
    pub fn new(len: usize) -> Self {
        SparseTraces {
            index: Vec::new(),
            value: Vec::new(),
            position: vec![ABSENT; len],
        }
    }

    /// Length of the weight vector the traces cover.
    pub fn capacity(&self) -> usize {
        self.position.len()
    }

    /// Number of non-zero traces.
    #[inline]
    pub fn len(&self) -> usize {
        self.index.len()
    }

    /// `true` when every trace is zero.
    #[inline]
    pub fn is_empty(&self) -> bool {
        self.index.is_empty()
    }

    /// The trace of weight `index` (0 if none, or outside the range).
    pub fn get(&self, index: usize) -> f64 {
        match self.position.get(index) {
            Some(&p) if p != ABSENT => self.value[p as usize],
            _ => 0.0,
        }
    }

    /// Sets the trace of weight `index` to 1 (a replacing trace).
    #[inline]
    pub fn replace(&mut self, index: usize) -> Result<()> {
        let capacity = self.position.len();
        let p = self.position.get_mut(index).ok_or(RlError::InvalidFeature {
            index,
            dim: capacity,
        })?;
        if *p == ABSENT {
            *p = self.index.len() as u32;
            self.index.push(index as u32);
            self.value.push(1.0);
        } else {
            self.value[*p as usize] = 1.0;
        }
        Ok(())
    }

    /// Keeps the entries whose trace `f(weight index, trace)` returns
    /// `Some(new trace)` for, compacting the list in order.
    #[inline]
    fn retain_map(&mut self, mut f: impl FnMut(usize, f64) -> Option<f64>) {
        let mut kept = 0;
        for k in 0..self.index.len() {
            let i = self.index[k];
            match f(i as usize, self.value[k]) {
                Some(v) => {
                    self.index[kept] = i;
                    self.value[kept] = v;
                    self.position[i as usize] = kept as u32;
                    kept += 1;
                }
                None => self.position[i as usize] = ABSENT,
            }
        }
        self.index.truncate(kept);
        self.value.truncate(kept);
    }

    /// Multiplies every trace by `factor` (gamma lambda, eq. 2.8) and drops
    /// the ones whose magnitude falls below `threshold` (or to zero).
    #[inline]
    pub fn decay(&mut self, factor: f64, threshold: f64) {
        self.retain_map(|_, v| {
            let v = v * factor;
            (v.abs() >= threshold && v != 0.0).then_some(v)
        });
    }

    fn check_len(&self, weights: &[f64]) -> Result<()> {
        if weights.len() == self.position.len() {
            Ok(())
        } else {
            Err(DimensionError {
                what: "weights covered by traces",
                expected: self.position.len(),
                actual: weights.len(),
            }
            .into())
        }
    }

    /// `w += step * e` (eq. 2.7 with `step = alpha delta`).
    #[inline]
    pub fn apply(&self, weights: &mut [f64], step: f64) -> Result<()> {
        self.check_len(weights)?;
        for (&i, &v) in self.index.iter().zip(&self.value) {
            weights[i as usize] += step * v;
        }
        Ok(())
    }

    /// `w += step * e`, then `e *= factor` dropping entries below
    /// `threshold`: eq. 2.7 and 2.8 in a single pass over the list.
    #[inline]
    pub fn apply_and_decay(
        &mut self,
        weights: &mut [f64],
        step: f64,
        factor: f64,
        threshold: f64,
    ) -> Result<()> {
        self.check_len(weights)?;
        self.retain_map(|i, v| {
            weights[i] += step * v;
            let v = v * factor;
            (v.abs() >= threshold && v != 0.0).then_some(v)
        });
        Ok(())
    }

    /// Sets every trace to zero.
    #[inline]
    pub fn clear(&mut self) {
        for &i in &self.index {
            self.position[i as usize] = ABSENT;
        }
        self.index.clear();
        self.value.clear();
    }

    /// The non-zero traces as `(weight index, trace)`.
    #[inline]
    pub fn iter(&self) -> impl Iterator<Item = (usize, f64)> + '_ {
        self.index
            .iter()
            .zip(&self.value)
            .map(|(&i, &v)| (i as usize, v))
    }
}

/// The serialised form: the weight-vector length and the non-zero entries.
/// Checked on the way in: indices in range and distinct, traces finite and
/// non-zero.
#[derive(Serialize, Deserialize)]
struct RawTraces {
    len: u64,
    entries: Vec<(u32, f64)>,
}

impl From<SparseTraces> for RawTraces {
    fn from(t: SparseTraces) -> Self {
        RawTraces {
            len: t.position.len() as u64,
            entries: t.index.into_iter().zip(t.value).collect(),
        }
    }
}

impl TryFrom<RawTraces> for SparseTraces {
    type Error = String;

    fn try_from(raw: RawTraces) -> std::result::Result<Self, String> {
        let len = usize::try_from(raw.len)
            .ok()
            .filter(|&l| l < ABSENT as usize)
            .ok_or("trace length too large")?;
        if raw.entries.len() > len {
            return Err("more trace entries than weights".into());
        }
        let mut t = SparseTraces::new(len);
        for (i, v) in raw.entries {
            if !v.is_finite() || v == 0.0 {
                return Err(format!("trace of weight {i} is {v}"));
            }
            match t.position.get(i as usize) {
                None => return Err(format!("trace index {i} out of range")),
                Some(&p) if p != ABSENT => return Err(format!("trace index {i} listed twice")),
                Some(_) => {}
            }
            t.position[i as usize] = t.index.len() as u32;
            t.index.push(i);
            t.value.push(v);
        }
        Ok(t)
    }
}
