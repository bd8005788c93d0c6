//! Sparse replacing eligibility traces (thesis eq. 2.7-2.8).

use crate::error::{Result, RlError};
use serde::{Deserialize, Serialize};

/// Eligibility traces over a weight vector, stored sparsely.
///
/// With binary features only a few weights are eligible at a time, so the
/// trace keeps a dense value array (for O(1) replacement) and a list of the
/// indices that are non-zero (so decay and the weight update touch only
/// those). Entries that decay below a threshold are dropped, which bounds the
/// list length at about `active features x log(threshold) / log(gamma lambda)`.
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
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "RawTraces")]
pub struct SparseTraces {
    values: Vec<f64>,
    nonzero: Vec<u32>,
}

impl SparseTraces {
    /// Traces for a weight vector of length `len`, all zero.
    pub fn new(len: usize) -> Self {
        SparseTraces {
            values: vec![0.0; len],
            nonzero: Vec::new(),
        }
    }

    /// Length of the weight vector the traces cover.
    pub fn capacity(&self) -> usize {
        self.values.len()
    }

    /// Number of non-zero traces.
    #[inline]
    pub fn len(&self) -> usize {
        self.nonzero.len()
    }

    /// `true` when every trace is zero.
    #[inline]
    pub fn is_empty(&self) -> bool {
        self.nonzero.is_empty()
    }

    /// The trace of weight `index` (0 outside the range).
    pub fn get(&self, index: usize) -> f64 {
        self.values.get(index).copied().unwrap_or(0.0)
    }

    /// Sets the trace of weight `index` to 1 (a replacing trace).
    #[inline]
    pub fn replace(&mut self, index: usize) -> Result<()> {
        let capacity = self.values.len();
        let v = self
            .values
            .get_mut(index)
            .ok_or(RlError::InvalidFeature { index, dim: capacity })?;
        if *v == 0.0 {
            self.nonzero.push(index as u32);
        }
        *v = 1.0;
        Ok(())
    }

    /// Multiplies every trace by `factor` (gamma lambda, eq. 2.8) and drops
    /// the ones whose magnitude falls below `threshold`.
    #[inline]
    pub fn decay(&mut self, factor: f64, threshold: f64) {
        let values = &mut self.values;
        self.nonzero.retain(|&i| {
            let v = &mut values[i as usize];
            *v *= factor;
            if v.abs() >= threshold && *v != 0.0 {
                true
            } else {
                *v = 0.0;
                false
            }
        });
    }

    /// Sets every trace to zero.
    #[inline]
    pub fn clear(&mut self) {
        for &i in &self.nonzero {
            self.values[i as usize] = 0.0;
        }
        self.nonzero.clear();
    }

    /// The non-zero traces as `(weight index, trace)`.
    #[inline]
    pub fn iter(&self) -> impl Iterator<Item = (usize, f64)> + '_ {
        self.nonzero
            .iter()
            .map(|&i| (i as usize, self.values[i as usize]))
    }
}

/// The serialised form, checked on the way in so that a loaded trace keeps
/// the invariant "`nonzero` lists exactly the non-zero values, once each".
#[derive(Deserialize)]
struct RawTraces {
    values: Vec<f64>,
    nonzero: Vec<u32>,
}

impl TryFrom<RawTraces> for SparseTraces {
    type Error = String;

    fn try_from(raw: RawTraces) -> std::result::Result<Self, String> {
        let mut listed = vec![false; raw.values.len()];
        for &i in &raw.nonzero {
            let i = i as usize;
            match listed.get_mut(i) {
                Some(seen @ false) => *seen = true,
                Some(true) => return Err(format!("trace index {i} listed twice")),
                None => return Err(format!("trace index {i} out of range")),
            }
        }
        for (i, (&v, &l)) in raw.values.iter().zip(&listed).enumerate() {
            if !v.is_finite() || (v != 0.0) != l {
                return Err(format!("trace {i} inconsistent with its index list"));
            }
        }
        Ok(SparseTraces {
            values: raw.values,
            nonzero: raw.nonzero,
        })
    }
}
