//! Sparse binary features (thesis eq. 2.9).
//!
//! A feature map writes the indices of a state's active binary features into
//! a reusable [`ActiveFeatures`] buffer, which knows the dimension of the
//! space it indexes. Tabular learning is linear learning with exactly one
//! active feature per state, so tabular and linear agents share one code
//! path (see [`Tabular`]).

use crate::error::{DimensionError, Result, RlError};
use serde::{Deserialize, Serialize};

/// The active (value 1) features of one state: distinct indices in `0..dim`.
///
/// ```
/// use rl_core::features::ActiveFeatures;
/// let mut x = ActiveFeatures::new(204);
/// x.push(3)?;
/// x.push(150)?;
/// assert_eq!(x.indices(), &[3, 150]);
/// assert!(x.push(204).is_err()); // out of range
/// assert!(x.push(3).is_err());   // duplicate
/// # Ok::<(), rl_core::RlError>(())
/// ```
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct ActiveFeatures {
    dim: usize,
    indices: Vec<u32>,
}

impl ActiveFeatures {
    /// An empty buffer for a space of `dim` features.
    pub fn new(dim: usize) -> Self {
        ActiveFeatures {
            dim,
            indices: Vec::with_capacity(8),
        }
    }

    /// A buffer holding `indices`, checked for range and distinctness.
    ///
    /// ```
    /// use rl_core::features::ActiveFeatures;
    /// let x = ActiveFeatures::from_indices(10, [2, 7])?;
    /// assert_eq!((x.dim(), x.len()), (10, 2));
    /// assert!(ActiveFeatures::from_indices(10, [2, 2]).is_err());
    /// assert!(ActiveFeatures::from_indices(10, [10]).is_err());
    /// # Ok::<(), rl_core::RlError>(())
    /// ```
    pub fn from_indices(dim: usize, indices: impl IntoIterator<Item = usize>) -> Result<Self> {
        let mut x = ActiveFeatures::new(dim);
        for i in indices {
            x.push(i)?;
        }
        Ok(x)
    }

    /// Dimension of the feature space.
    #[inline]
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// The active indices, in the order they were written.
    #[inline]
    pub fn indices(&self) -> &[u32] {
        &self.indices
    }

    /// Number of active features.
    #[inline]
    pub fn len(&self) -> usize {
        self.indices.len()
    }

    /// `true` when no feature is active.
    #[inline]
    pub fn is_empty(&self) -> bool {
        self.indices.is_empty()
    }

    /// Removes every active feature, keeping the allocation.
    ///
    /// ```
    /// use rl_core::features::ActiveFeatures;
    /// let mut x = ActiveFeatures::from_indices(4, [1, 3])?;
    /// x.clear();
    /// assert!(x.is_empty());
    /// x.push(1)?; // no longer a duplicate
    /// # Ok::<(), rl_core::RlError>(())
    /// ```
    #[inline]
    pub fn clear(&mut self) {
        self.indices.clear();
    }

    /// Marks feature `index` active.
    pub fn push(&mut self, index: usize) -> Result<()> {
        if index >= self.dim || index > u32::MAX as usize {
            return Err(RlError::InvalidFeature {
                index,
                dim: self.dim,
            });
        }
        let i = index as u32;
        // Active sets are tiny (the thesis's have 4 entries): a scan beats a set.
        if self.indices.contains(&i) {
            return Err(RlError::DuplicateFeature { index });
        }
        self.indices.push(i);
        Ok(())
    }

    /// Checks that this buffer indexes a space of `dim` features.
    ///
    /// ```
    /// use rl_core::features::ActiveFeatures;
    /// let x = ActiveFeatures::new(204);
    /// assert!(x.expect_dim(204).is_ok());
    /// let e = x.expect_dim(200).unwrap_err();
    /// assert_eq!((e.expected, e.actual), (200, 204));
    /// ```
    #[inline]
    pub fn expect_dim(&self, dim: usize) -> Result<(), DimensionError> {
        if self.dim == dim {
            Ok(())
        } else {
            Err(DimensionError {
                what: "feature dimension",
                expected: dim,
                actual: self.dim,
            })
        }
    }
}

/// Maps a state to its active binary features.
///
/// Implement [`dim`](Self::dim) and [`write`](Self::write);
/// [`features`](Self::features) comes with them. `write` reuses the
/// caller's buffer, so a learning loop allocates nothing per step.
///
/// ```
/// use rl_core::features::{ActiveFeatures, FeatureMap};
///
/// /// A 5 x 5 grid cell `(x, y)` as one x feature and one y feature.
/// struct Axes;
/// impl FeatureMap<(usize, usize)> for Axes {
///     fn dim(&self) -> usize { 10 }
///     fn write(&self, &(x, y): &(usize, usize), out: &mut ActiveFeatures) -> rl_core::Result<()> {
///         out.expect_dim(self.dim())?;
///         out.clear();
///         out.push(x)?;
///         out.push(5 + y)
///     }
/// }
/// let mut x = ActiveFeatures::new(Axes.dim());
/// Axes.write(&(1, 4), &mut x)?;
/// assert_eq!(x.indices(), &[1, 9]);
/// assert_eq!(Axes.features(&(0, 0))?.indices(), &[0, 5]);
/// assert!(Axes.features(&(5, 0)).is_err()); // x out of range
/// # Ok::<(), rl_core::RlError>(())
/// ```
pub trait FeatureMap<S: ?Sized> {
    /// Dimension of the feature space.
    fn dim(&self) -> usize;

    /// Clears `out` and writes the active features of `state` into it.
    fn write(&self, state: &S, out: &mut ActiveFeatures) -> Result<()>;

    /// The active features of `state` in a new buffer.
    fn features(&self, state: &S) -> Result<ActiveFeatures> {
        let mut out = ActiveFeatures::new(self.dim());
        self.write(state, &mut out)?;
        Ok(out)
    }
}

/// One discrete state per feature: the tabular case.
///
/// ```
/// use rl_core::features::{FeatureMap, Tabular};
/// let map = Tabular::new(10)?;
/// assert_eq!(map.features(&7)?.indices(), &[7]);
/// assert!(map.features(&10).is_err());
/// # Ok::<(), rl_core::RlError>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Tabular {
    n_states: usize,
}

impl Tabular {
    /// A table over states `0..n_states`.
    pub fn new(n_states: usize) -> Result<Self> {
        crate::params::nonzero("n_states", n_states)?;
        Ok(Tabular { n_states })
    }
}

impl FeatureMap<usize> for Tabular {
    fn dim(&self) -> usize {
        self.n_states
    }

    fn write(&self, state: &usize, out: &mut ActiveFeatures) -> Result<()> {
        out.expect_dim(self.n_states)?;
        out.clear();
        out.push(*state)
    }
}

/// The range and bin count of one state dimension.
///
/// ```
/// use rl_core::features::BinSpec;
/// let position = BinSpec::new(-1.2, 0.6, 18)?; // mountain car, 0.1 per bin
/// assert_eq!(position.bins(), 18);
/// assert!(BinSpec::new(1.0, 1.0, 10).is_err()); // empty range
/// assert!(BinSpec::new(0.0, 1.0, 0).is_err());
/// # Ok::<(), rl_core::RlError>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BinSpec {
    low: f64,
    high: f64,
    bins: usize,
}

impl BinSpec {
    /// `bins >= 1` equal bins over `[low, high]`, with `low < high` finite.
    pub fn new(low: f64, high: f64, bins: usize) -> Result<Self> {
        for (name, v) in [("bin low", low), ("bin high", high)] {
            if !v.is_finite() {
                return Err(crate::ParamError::NotFinite { name, value: v }.into());
            }
        }
        if low >= high {
            return Err(crate::ParamError::OutOfRange {
                name: "bin high",
                range: "(low, inf)",
                value: high,
            }
            .into());
        }
        crate::params::nonzero("bins", bins)?;
        Ok(BinSpec { low, high, bins })
    }

    /// Number of bins.
    pub fn bins(&self) -> usize {
        self.bins
    }

    /// The bin of `x`; values outside the range fall in the end bins.
    ///
    /// ```
    /// use rl_core::features::BinSpec;
    /// let b = BinSpec::new(0.0, 30.0, 100)?;
    /// assert_eq!(b.bin(0.0)?, 0);
    /// assert_eq!(b.bin(15.0)?, 50);
    /// assert_eq!(b.bin(30.0)?, 99); // the upper end is in the last bin
    /// assert_eq!(b.bin(-5.0)?, 0);  // outside: the end bins
    /// assert!(b.bin(f64::NAN).is_err());
    /// # Ok::<(), rl_core::RlError>(())
    /// ```
    #[inline]
    pub fn bin(&self, x: f64) -> Result<usize> {
        if !x.is_finite() {
            return Err(RlError::NonFinite {
                what: "state component",
                value: x,
            });
        }
        let t = (x - self.low) / (self.high - self.low) * self.bins as f64;
        // `as usize` saturates negatives to 0; the min keeps `high` in the last bin.
        Ok((t.floor().max(0.0) as usize).min(self.bins - 1))
    }
}

/// One-hot bins per state dimension, concatenated: the thesis's 100 bins per
/// axis (ch. 3 and 5). A state of `d` components activates exactly `d`
/// features, one per dimension.
///
/// ```
/// use rl_core::features::{BinSpec, FeatureMap, OneHotBins};
/// let axis = BinSpec::new(0.0, 30.0, 100)?;
/// let map = OneHotBins::new(vec![axis, axis])?;
/// assert_eq!(map.dim(), 200);
/// let x = map.features(&[15.0, 29.99])?;
/// assert_eq!(x.indices(), &[50, 199]);
/// # Ok::<(), rl_core::RlError>(())
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OneHotBins {
    specs: Vec<BinSpec>,
    dim: usize,
}

impl OneHotBins {
    /// One block of one-hot bins per entry of `specs` (at least one).
    pub fn new(specs: Vec<BinSpec>) -> Result<Self> {
        crate::params::nonzero("state dimensions", specs.len())?;
        let dim = specs.iter().map(|s| s.bins).sum();
        Ok(OneHotBins { specs, dim })
    }

    /// Dimension of the feature space: the sum of the bin counts.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// The per-dimension bin specifications.
    pub fn specs(&self) -> &[BinSpec] {
        &self.specs
    }
}

impl<S: AsRef<[f64]> + ?Sized> FeatureMap<S> for OneHotBins {
    fn dim(&self) -> usize {
        self.dim
    }

    fn write(&self, state: &S, out: &mut ActiveFeatures) -> Result<()> {
        let x = state.as_ref();
        if x.len() != self.specs.len() {
            return Err(DimensionError {
                what: "state components",
                expected: self.specs.len(),
                actual: x.len(),
            }
            .into());
        }
        out.expect_dim(self.dim)?;
        out.clear();
        let mut offset = 0;
        for (spec, &v) in self.specs.iter().zip(x) {
            out.push(offset + spec.bin(v)?)?;
            offset += spec.bins;
        }
        Ok(())
    }
}
