//! Sparse replacing eligibility traces (thesis eq. 2.7-2.8).

use crate::error::{DimensionError, Result, RlError};
use serde::{Deserialize, Serialize};

const ABSENT: u32 = u32::MAX;

/// Replacing eligibility traces over a weight vector, stored sparsely.
///
/// With binary features only a few weights are eligible at a time, so the
/// non-zero traces are kept as a compact list of `(weight index, trace)`
/// plus a position map for O(1) replacement. The weight update and the decay
/// walk only the list ([`apply_and_advance`](Self::apply_and_advance)).
/// Entries that decay below
/// the threshold are dropped, which bounds the list at about
/// `active features x ln(threshold) / ln(gamma lambda)` entries.
///
/// ```
/// use rl_core::traces::SparseTraces;
/// let mut e = SparseTraces::new(10, 0.5, 0.3)?;
/// e.replace(3)?;
/// e.advance();
/// assert_eq!(e.get(3), 0.5);
/// e.advance(); // 0.25 < 0.3: dropped
/// assert!(e.is_empty());
/// # Ok::<(), rl_core::RlError>(())
/// ```
#[derive(Debug, Clone)]
pub struct SparseTraces {
    factor: f64,
    threshold: f64,
    /// Weight index of each non-zero trace.
    index: Vec<u32>,
    /// Its trace, parallel to `index`.
    value: Vec<f64>,
    /// Position in the list of each weight's trace, or `ABSENT`.
    position: Vec<u32>,
    /// Scratch: list slots that expired in this step, ascending.
    expired: Vec<u32>,
}

impl SparseTraces {
    /// Traces for a weight vector of `len` weights (below 2^32 - 1), decayed
    /// by `factor` (gamma lambda, in [0, 1]) per step and dropped once below
    /// `threshold` (in [0, 1)).
    pub fn new(len: usize, factor: f64, threshold: f64) -> Result<Self> {
        let factor = crate::params::TraceDecay::new(factor)?.get();
        let threshold = crate::params::TraceThreshold::new(threshold)?.get();
        if len >= ABSENT as usize {
            return Err(crate::ParamError::OutOfRange {
                name: "trace length",
                range: "[0, 2^32 - 1)",
                value: len as f64,
            }
            .into());
        }
        Ok(SparseTraces {
            factor,
            threshold,
            index: Vec::new(),
            value: Vec::new(),
            position: vec![ABSENT; len],
            expired: Vec::new(),
        })
    }

    /// Length of the weight vector the traces cover.
    pub fn capacity(&self) -> usize {
        self.position.len()
    }

    /// The per-step decay factor (gamma lambda).
    pub fn factor(&self) -> f64 {
        self.factor
    }

    /// The magnitude below which an entry is dropped.
    pub fn threshold(&self) -> f64 {
        self.threshold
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
        let p = self
            .position
            .get_mut(index)
            .ok_or(RlError::InvalidFeature {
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

    /// Sets the trace of weight `index` (below [`capacity`](Self::capacity))
    /// to `value` (in (0, 1]): how `batch_horde` hands a task a private copy
    /// of its share of the shared traces.
    pub(crate) fn insert(&mut self, index: usize, value: f64) {
        let p = &mut self.position[index];
        if *p == ABSENT {
            *p = self.index.len() as u32;
            self.index.push(index as u32);
            self.value.push(value);
        } else {
            self.value[*p as usize] = value;
        }
    }

    /// Moves one step forward: every trace is multiplied by the factor
    /// (eq. 2.8), and those that fall below the threshold are dropped.
    #[inline]
    pub fn advance(&mut self) {
        // The multiply is one straight pass that notes the few entries that
        // expire; only those are removed, by swap-remove (highest first, so
        // no noted slot is moved before its turn), and the positions of the
        // others are left alone. List order never matters: each weight
        // appears once, so the weight update is order-independent.
        self.decay(None);
        self.remove_expired();
    }

    /// Multiplies every trace by the factor, after adding `step` times the
    /// trace to its weight if `apply` is given (eq. 2.7 then 2.8), and
    /// notes the entries that fall below the threshold in `expired`,
    /// ascending.
    ///
    /// The decay goes eight entries at a time: multiply them and note
    /// branch-free whether any expired, and only then look for which. Few
    /// entries expire per step, so most blocks are never scanned; the
    /// values and the expired slots are those of the one-entry-at-a-time
    /// loop.
    #[inline]
    fn decay(&mut self, apply: Option<(&mut [f64], f64)>) {
        let (factor, threshold) = (self.factor, self.threshold);
        let expires = |v: f64| !(v != 0.0 && v >= threshold);
        self.expired.clear();
        if let Some((weights, step)) = apply {
            for (&i, &v) in self.index.iter().zip(&self.value) {
                weights[i as usize] += step * v;
            }
        }
        let len = self.value.len();
        for (b, block) in self.value.chunks_exact_mut(8).enumerate() {
            // A fixed eight lanes, so the multiply and the test unroll.
            let mut any = false;
            for v in block.iter_mut() {
                *v *= factor;
                any |= expires(*v);
            }
            if any {
                for (k, &v) in block.iter().enumerate() {
                    if expires(v) {
                        self.expired.push((b * 8 + k) as u32);
                    }
                }
            }
        }
        for k in len - len % 8..len {
            let v = &mut self.value[k];
            *v *= factor;
            if expires(*v) {
                self.expired.push(k as u32);
            }
        }
    }

    /// Drops the entries noted by [`decay`](Self::decay).
    #[inline]
    fn remove_expired(&mut self) {
        while let Some(k) = self.expired.pop() {
            let k = k as usize;
            self.position[self.index[k] as usize] = ABSENT;
            self.index.swap_remove(k);
            self.value.swap_remove(k);
            if let Some(&moved) = self.index.get(k) {
                self.position[moved as usize] = k as u32;
            }
        }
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

    /// `w += step * e` restricted to one column of a weight matrix laid out
    /// feature-major with `columns` columns (weight `i` is in column
    /// `i % columns`, as in [`LinearQ`](crate::value::LinearQ), whose
    /// columns are the actions): the weights of the other columns are left
    /// alone, whatever their traces. `columns` must be at least 1 and
    /// `column` below it.
    ///
    /// ```
    /// use rl_core::traces::SparseTraces;
    /// // Two features x three actions: weight index = feature * 3 + action.
    /// let mut e = SparseTraces::new(6, 0.5, 1e-3)?;
    /// e.replace(0 * 3 + 1)?; // feature 0, action 1
    /// e.replace(1 * 3 + 2)?; // feature 1, action 2
    /// let mut w = vec![0.0; 6];
    /// e.apply_column(&mut w, 2.0, 1, 3)?;
    /// assert_eq!(w, [0.0, 2.0, 0.0, 0.0, 0.0, 0.0]); // only column 1 moved
    /// assert!(e.apply_column(&mut w, 2.0, 3, 3).is_err());
    /// # Ok::<(), rl_core::RlError>(())
    /// ```
    #[inline]
    pub fn apply_column(
        &self,
        weights: &mut [f64],
        step: f64,
        column: usize,
        columns: usize,
    ) -> Result<()> {
        self.check_len(weights)?;
        if column >= columns {
            return Err(RlError::InvalidAction {
                action: column,
                num_actions: columns,
            });
        }
        // `i % columns` is an integer division per entry; with a power of
        // two columns (the four actions of chapter 5's worlds) the same
        // column is `i & (columns - 1)`, without the division.
        if columns.is_power_of_two() {
            let mask = columns - 1;
            for (&i, &v) in self.index.iter().zip(&self.value) {
                if i as usize & mask == column {
                    weights[i as usize] += step * v;
                }
            }
        } else {
            for (&i, &v) in self.index.iter().zip(&self.value) {
                if i as usize % columns == column {
                    weights[i as usize] += step * v;
                }
            }
        }
        Ok(())
    }

    /// [`apply`](Self::apply) then [`advance`](Self::advance): eq. 2.7 and
    /// 2.8 together.
    #[inline]
    pub fn apply_and_advance(&mut self, weights: &mut [f64], step: f64) -> Result<()> {
        self.check_len(weights)?;
        self.decay(Some((weights, step)));
        self.remove_expired();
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
    pub fn iter(&self) -> impl Iterator<Item = (usize, f64)> + '_ {
        self.index
            .iter()
            .zip(&self.value)
            .map(|(&i, &v)| (i as usize, v))
    }
}

impl PartialEq for SparseTraces {
    /// Equal when they decay alike and hold the same traces, in any order.
    fn eq(&self, other: &Self) -> bool {
        self.factor.to_bits() == other.factor.to_bits()
            && self.threshold.to_bits() == other.threshold.to_bits()
            && self.position.len() == other.position.len()
            && self.len() == other.len()
            && self
                .iter()
                .all(|(i, v)| other.get(i).to_bits() == v.to_bits())
    }
}

/// The serialised form: parameters and the non-zero traces.
#[derive(Serialize, Deserialize)]
struct RawTraces {
    len: u64,
    factor: f64,
    threshold: f64,
    entries: Vec<(u32, f64)>,
}

impl Serialize for SparseTraces {
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        RawTraces {
            len: self.position.len() as u64,
            factor: self.factor,
            threshold: self.threshold,
            entries: self.iter().map(|(i, v)| (i as u32, v)).collect(),
        }
        .serialize(s)
    }
}

impl<'de> Deserialize<'de> for SparseTraces {
    /// Checked on the way in: parameters in range, indices in range and
    /// distinct, traces in [threshold, 1] and non-zero.
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        use serde::de::Error;
        let raw = RawTraces::deserialize(d)?;
        let len = usize::try_from(raw.len).map_err(D::Error::custom)?;
        if raw.entries.len() > len {
            return Err(D::Error::custom("more trace entries than weights"));
        }
        // The position table is declared (len), not held, by the file.
        crate::persist::claim_allocation(
            "a trace table",
            (len as u64).saturating_mul(std::mem::size_of::<u32>() as u64),
        )
        .map_err(D::Error::custom)?;
        let mut t = SparseTraces::new(len, raw.factor, raw.threshold).map_err(D::Error::custom)?;
        for (i, v) in raw.entries {
            if !(v > 0.0 && v <= 1.0 && v >= t.threshold) {
                return Err(D::Error::custom(format!("trace of weight {i} is {v}")));
            }
            match t.position.get(i as usize) {
                None => return Err(D::Error::custom(format!("trace index {i} out of range"))),
                Some(&p) if p != ABSENT => {
                    return Err(D::Error::custom(format!("trace index {i} listed twice")));
                }
                Some(_) => {}
            }
            t.position[i as usize] = t.index.len() as u32;
            t.index.push(i);
            t.value.push(v);
        }
        Ok(t)
    }
}
