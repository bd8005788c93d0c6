//! Linear action values over sparse binary features (thesis eq. 2.9).

use crate::error::{DimensionError, ParamError, Result, RlError};
use crate::features::ActiveFeatures;
use serde::{Deserialize, Serialize};

/// Action counts up to this use a stack accumulator for `max_a Q(s, a)`.
/// (`batch_horde` mirrors the choice to reproduce the same sums bit for bit.)
pub(crate) const SMALL_ACTIONS: usize = 16;

/// `Q(s, a) = sum of w[a][i] over the active features i of s` (eq. 2.9).
///
/// One weight per (feature, action) pair, stored feature-major in one flat
/// slice (`w[i * num_actions + a]`, see [`LinearQ::index`]), which is what
/// ch. 5's cosine similarity and SOM consume. Feature-major keeps the values
/// of all actions of one feature together, so `Q(s, .)` for a state reads
/// one short contiguous row per active feature. With
/// [`Tabular`](crate::features::Tabular) features this is exactly a Q-table
/// with one row per state.
///
/// ```
/// use rl_core::features::ActiveFeatures;
/// use rl_core::value::LinearQ;
///
/// // Rows are features, columns actions.
/// let q = LinearQ::from_weights(2, 3, vec![1.0, 10.0, 2.0, 20.0, 3.0, 30.0])?;
/// let x = ActiveFeatures::from_indices(3, [0, 2])?;
/// assert_eq!(q.q(&x, 0)?, 4.0);
/// assert_eq!(q.q(&x, 1)?, 40.0);
/// # Ok::<(), rl_core::RlError>(())
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "RawLinearQ")]
pub struct LinearQ {
    num_actions: usize,
    dim: usize,
    weights: Vec<f64>,
}

#[derive(Deserialize)]
struct RawLinearQ {
    num_actions: usize,
    dim: usize,
    weights: Vec<f64>,
}

impl TryFrom<RawLinearQ> for LinearQ {
    type Error = RlError;
    fn try_from(r: RawLinearQ) -> Result<Self> {
        LinearQ::from_weights(r.num_actions, r.dim, r.weights)
    }
}

impl LinearQ {
    /// All-zero weights for `num_actions >= 1` actions over `dim >= 1` features.
    ///
    /// ```
    /// use rl_core::value::LinearQ;
    /// let q = LinearQ::zeros(9, 204)?; // the ch. 3 agent: 9 actions, 204 features
    /// assert_eq!(q.weights().len(), 9 * 204);
    /// assert!(LinearQ::zeros(0, 204).is_err());
    /// # Ok::<(), rl_core::RlError>(())
    /// ```
    pub fn zeros(num_actions: usize, dim: usize) -> Result<Self> {
        Self::check_shape(num_actions, dim)?;
        Ok(LinearQ {
            num_actions,
            dim,
            weights: vec![0.0; num_actions * dim],
        })
    }

    /// A model from stored weights (`num_actions * dim` finite values,
    /// feature-major as in [`LinearQ::index`]).
    ///
    /// ```
    /// use rl_core::value::LinearQ;
    /// let q = LinearQ::from_weights(2, 2, vec![1.0, 2.0, 3.0, 4.0])?;
    /// assert_eq!(q.weights()[q.index(1, 0)], 3.0); // feature 1, action 0
    /// assert!(LinearQ::from_weights(2, 2, vec![0.0; 3]).is_err()); // wrong length
    /// assert!(LinearQ::from_weights(1, 1, vec![f64::NAN]).is_err());
    /// # Ok::<(), rl_core::RlError>(())
    /// ```
    pub fn from_weights(num_actions: usize, dim: usize, weights: Vec<f64>) -> Result<Self> {
        Self::check_shape(num_actions, dim)?;
        if weights.len() != num_actions * dim {
            return Err(DimensionError {
                what: "weights (num_actions * dim)",
                expected: num_actions * dim,
                actual: weights.len(),
            }
            .into());
        }
        if let Some(&w) = weights.iter().find(|w| !w.is_finite()) {
            return Err(RlError::NonFinite {
                what: "weight",
                value: w,
            });
        }
        Ok(LinearQ {
            num_actions,
            dim,
            weights,
        })
    }

    fn check_shape(num_actions: usize, dim: usize) -> Result<()> {
        crate::params::nonzero("num_actions", num_actions)?;
        crate::params::nonzero("feature dimension", dim)?;
        if num_actions
            .checked_mul(dim)
            .is_none_or(|n| n >= u32::MAX as usize)
        {
            return Err(ParamError::OutOfRange {
                name: "num_actions * dim",
                range: "[1, 2^32 - 1)",
                value: num_actions as f64 * dim as f64,
            }
            .into());
        }
        Ok(())
    }

    /// Number of actions.
    #[inline]
    pub fn num_actions(&self) -> usize {
        self.num_actions
    }

    /// Dimension of the state features.
    #[inline]
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// Position of the weight of feature `i` and action `a` in
    /// [`weights`](Self::weights): `i * num_actions + a`.
    ///
    /// ```
    /// use rl_core::value::LinearQ;
    /// let q = LinearQ::zeros(3, 10)?;
    /// assert_eq!(q.index(0, 2), 2);
    /// assert_eq!(q.index(4, 1), 13);
    /// # Ok::<(), rl_core::RlError>(())
    /// ```
    #[inline]
    pub fn index(&self, feature: usize, action: usize) -> usize {
        feature * self.num_actions + action
    }

    /// All weights, feature-major: `w[i * num_actions + a]`.
    #[inline]
    pub fn weights(&self) -> &[f64] {
        &self.weights
    }

    /// Mutable access to all weights, for algorithms that set them directly.
    ///
    /// ```
    /// use rl_core::features::ActiveFeatures;
    /// use rl_core::value::LinearQ;
    /// let mut q = LinearQ::zeros(2, 3)?;
    /// let i = q.index(2, 1);
    /// q.weights_mut()[i] = 5.0;
    /// assert_eq!(q.q(&ActiveFeatures::from_indices(3, [2])?, 1)?, 5.0);
    /// # Ok::<(), rl_core::RlError>(())
    /// ```
    #[inline]
    pub fn weights_mut(&mut self) -> &mut [f64] {
        &mut self.weights
    }

    /// The weights of one action over all features (a strided copy).
    ///
    /// ```
    /// use rl_core::value::LinearQ;
    /// let q = LinearQ::from_weights(2, 3, vec![1.0, 10.0, 2.0, 20.0, 3.0, 30.0])?;
    /// assert_eq!(q.action_weights(1)?, vec![10.0, 20.0, 30.0]);
    /// assert!(q.action_weights(2).is_err());
    /// # Ok::<(), rl_core::RlError>(())
    /// ```
    pub fn action_weights(&self, action: usize) -> Result<Vec<f64>> {
        self.check_action(action)?;
        Ok(self
            .weights
            .iter()
            .skip(action)
            .step_by(self.num_actions)
            .copied()
            .collect())
    }

    /// Checks that `x` indexes this model's feature space.
    #[inline]
    pub fn check_features(&self, x: &ActiveFeatures) -> Result<(), DimensionError> {
        x.expect_dim(self.dim)
    }

    #[inline]
    pub(crate) fn check_action(&self, action: usize) -> Result<()> {
        crate::env::check_action(action, self.num_actions)
    }

    /// `Q(s, a)` for the active features `x` of `s`.
    pub fn q(&self, x: &ActiveFeatures, action: usize) -> Result<f64> {
        self.check_features(x)?;
        self.check_action(action)?;
        Ok(self.q_unchecked(x, action))
    }

    /// Writes `Q(s, a)` for every action into `out` (length `num_actions`):
    /// the allocation-free form of [`q_values`](Self::q_values) for a
    /// learning loop.
    ///
    /// ```
    /// use rl_core::features::ActiveFeatures;
    /// use rl_core::value::LinearQ;
    /// let q = LinearQ::from_weights(2, 2, vec![1.0, 2.0, 3.0, 4.0])?;
    /// let mut out = vec![0.0; q.num_actions()];
    /// q.q_values_into(&ActiveFeatures::from_indices(2, [0, 1])?, &mut out)?;
    /// assert_eq!(out, [4.0, 6.0]);
    /// assert!(q.q_values_into(&ActiveFeatures::new(2), &mut [0.0; 3]).is_err());
    /// # Ok::<(), rl_core::RlError>(())
    /// ```
    pub fn q_values_into(&self, x: &ActiveFeatures, out: &mut [f64]) -> Result<()> {
        self.check_features(x)?;
        if out.len() != self.num_actions {
            return Err(DimensionError {
                what: "q-value buffer",
                expected: self.num_actions,
                actual: out.len(),
            }
            .into());
        }
        self.q_values_unchecked(x, out);
        Ok(())
    }

    /// `Q(s, a)` for every action in a new vector.
    ///
    /// ```
    /// use rl_core::features::ActiveFeatures;
    /// use rl_core::value::LinearQ;
    /// let q = LinearQ::from_weights(3, 1, vec![0.5, -1.0, 2.0])?;
    /// assert_eq!(q.q_values(&ActiveFeatures::from_indices(1, [0])?)?, vec![0.5, -1.0, 2.0]);
    /// // Features of another dimension are an error, not a panic.
    /// assert!(q.q_values(&ActiveFeatures::from_indices(2, [1])?).is_err());
    /// # Ok::<(), rl_core::RlError>(())
    /// ```
    pub fn q_values(&self, x: &ActiveFeatures) -> Result<Vec<f64>> {
        let mut out = vec![0.0; self.num_actions];
        self.q_values_into(x, &mut out)?;
        Ok(out)
    }

    /// `max_a Q(s, a)`.
    ///
    /// ```
    /// use rl_core::features::ActiveFeatures;
    /// use rl_core::value::LinearQ;
    /// let q = LinearQ::from_weights(3, 1, vec![0.5, -1.0, 2.0])?;
    /// assert_eq!(q.max_q(&ActiveFeatures::from_indices(1, [0])?)?, 2.0);
    /// // No active feature: every action's value is 0.
    /// assert_eq!(q.max_q(&ActiveFeatures::new(1))?, 0.0);
    /// # Ok::<(), rl_core::RlError>(())
    /// ```
    pub fn max_q(&self, x: &ActiveFeatures) -> Result<f64> {
        self.check_features(x)?;
        Ok(self.max_q_unchecked(x))
    }

    // The unchecked forms assume `x.dim() == self.dim` and
    // `action < num_actions`; `ActiveFeatures` guarantees its indices are
    // below its dim, so indexing stays in bounds.
    #[inline]
    pub(crate) fn q_unchecked(&self, x: &ActiveFeatures, action: usize) -> f64 {
        let n = self.num_actions;
        x.indices()
            .iter()
            .map(|&i| self.weights[i as usize * n + action])
            .sum()
    }

    /// `Q(s, .)` into `out` (`out.len() == num_actions`): one contiguous
    /// row per active feature, summed in feature order, so every action's
    /// value is the same sum `q_unchecked` computes, bit for bit.
    #[inline]
    pub(crate) fn q_values_unchecked(&self, x: &ActiveFeatures, out: &mut [f64]) {
        let n = self.num_actions;
        out.fill(0.0);
        for &i in x.indices() {
            let row = &self.weights[i as usize * n..(i as usize + 1) * n];
            for (o, w) in out.iter_mut().zip(row) {
                *o += w;
            }
        }
    }

    #[inline]
    pub(crate) fn max_q_unchecked(&self, x: &ActiveFeatures) -> f64 {
        let n = self.num_actions;
        if n <= SMALL_ACTIONS {
            // The thesis's action sets (2-9 actions) fit a fixed-size
            // accumulator, which the compiler keeps in registers.
            let mut acc = [0.0f64; SMALL_ACTIONS];
            for &i in x.indices() {
                let base = i as usize * n;
                let row = &self.weights[base..base + n];
                for (a, w) in acc.iter_mut().zip(row) {
                    *a += w;
                }
            }
            acc[..n].iter().copied().fold(f64::NEG_INFINITY, f64::max)
        } else {
            (0..n)
                .map(|a| self.q_unchecked(x, a))
                .fold(f64::NEG_INFINITY, f64::max)
        }
    }

    /// `true` when `action` attains `max_a Q(s, a)` (ties count as greedy).
    #[inline]
    pub(crate) fn is_greedy_unchecked(&self, x: &ActiveFeatures, action: usize) -> bool {
        self.q_unchecked(x, action) >= self.max_q_unchecked(x)
    }
}
