//! What a SOM user expects to ask of a trained map (MiniSom's users ask
//! for all of these): batch best-matching units, quantization and
//! topographic errors, the U-matrix, and per-node task labels (Fig. 5.4).

use crate::error::{Result, SomError};
use crate::params::Distance;
use crate::som::{Som, check_inputs, dot};
use rl_core::similarity::cosine_similarity;

/// How [`Som::u_matrix`] combines a node's distances to its neighbours.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum UScaling {
    /// The sum of the distances (MiniSom's default).
    Sum,
    /// Their mean.
    Mean,
}

impl Som {
    /// The best-matching unit of every input (ties to the lowest index),
    /// by the map's distance.
    ///
    /// ```
    /// use som_transfer::{Som, SomParams};
    /// let som = Som::from_weights(1, 2, 2, vec![1.0, 0.0, 0.0, 1.0], SomParams::author())?;
    /// assert_eq!(som.bmus(&[[2.0, 0.1], [0.1, 3.0]])?, vec![0, 1]);
    /// # Ok::<(), som_transfer::SomError>(())
    /// ```
    pub fn bmus<I: AsRef<[f64]>>(&self, inputs: &[I]) -> Result<Vec<usize>> {
        check_inputs(inputs, self.dim())?;
        Ok(inputs
            .iter()
            .map(|x| {
                let x = x.as_ref();
                self.winner_first(x, dot(x, x)).0
            })
            .collect())
    }

    /// The mean distance from each input to its best-matching unit: the
    /// Euclidean distance for a Euclidean map (MiniSom's
    /// `quantization_error`), `1 - cos` for a cosine map.
    ///
    /// ```
    /// use som_transfer::{Som, SomParams};
    /// let p = SomParams::minisom(1.0, 0.5, 10)?;
    /// let som = Som::from_weights(1, 2, 1, vec![0.0, 10.0], p)?;
    /// assert_eq!(som.quantization_error(&[[1.0], [7.0]])?, 2.0);
    /// # Ok::<(), som_transfer::SomError>(())
    /// ```
    pub fn quantization_error<I: AsRef<[f64]>>(&self, inputs: &[I]) -> Result<f64> {
        check_inputs(inputs, self.dim())?;
        let total: f64 = inputs
            .iter()
            .map(|x| {
                let x = x.as_ref();
                let (_, s) = self.winner_first(x, dot(x, x));
                match self.params().distance {
                    Distance::Cosine => 1.0 - s,
                    Distance::Euclidean => (-s).sqrt(),
                }
            })
            .sum();
        Ok(total / inputs.len() as f64)
    }

    /// The share of inputs whose best and second-best units are not grid
    /// neighbours (8-neighbourhood, as MiniSom's rectangular topology).
    ///
    /// ```
    /// use som_transfer::{Som, SomParams};
    /// let p = SomParams::minisom(1.0, 0.5, 10)?;
    /// // 1 x 3 map with values 0, 10, 1: for input 0.4 the two best are the
    /// // non-adjacent nodes 0 and 2.
    /// let som = Som::from_weights(1, 3, 1, vec![0.0, 10.0, 1.0], p)?;
    /// assert_eq!(som.topographic_error(&[[0.4], [9.0]])?, 0.5);
    /// # Ok::<(), som_transfer::SomError>(())
    /// ```
    pub fn topographic_error<I: AsRef<[f64]>>(&self, inputs: &[I]) -> Result<f64> {
        check_inputs(inputs, self.dim())?;
        if self.len() < 2 {
            return Err(SomError::TooFewNodes("the topographic error"));
        }
        let mut errors = 0usize;
        for x in inputs {
            let x = x.as_ref();
            let nx = dot(x, x);
            let (mut b1, mut b2) = ((0, f64::NEG_INFINITY), (0, f64::NEG_INFINITY));
            for j in 0..self.len() {
                let s = self.score(x, nx, j);
                if s > b1.1 {
                    b2 = b1;
                    b1 = (j, s);
                } else if s > b2.1 {
                    b2 = (j, s);
                }
            }
            let (p, q) = (self.coord(b1.0), self.coord(b2.0));
            if (p.0 - q.0).abs() > 1 || (p.1 - q.1).abs() > 1 {
                errors += 1;
            }
        }
        Ok(errors as f64 / inputs.len() as f64)
    }

    /// The U-matrix (distance map): for each node, the Euclidean distances
    /// to its existing 8-neighbours, summed or averaged, divided by the
    /// largest such value (as MiniSom's `distance_map`). All zeros if every
    /// node has the same weights.
    ///
    /// ```
    /// use som_transfer::{Som, SomParams, UScaling};
    /// let som = Som::from_weights(1, 3, 1, vec![0.0, 1.0, 3.0], SomParams::author())?;
    /// assert_eq!(som.u_matrix(UScaling::Sum), vec![1.0 / 3.0, 1.0, 2.0 / 3.0]);
    /// # Ok::<(), som_transfer::SomError>(())
    /// ```
    pub fn u_matrix(&self, scaling: UScaling) -> Vec<f64> {
        let mut u: Vec<f64> = (0..self.len())
            .map(|i| {
                let (r, c) = self.coord(i);
                let (mut sum, mut count) = (0.0, 0usize);
                for dr in -1..=1 {
                    for dc in -1..=1 {
                        if (dr, dc) == (0, 0) {
                            continue;
                        }
                        if let Some(k) = self.node_at((r + dr, c + dc)) {
                            sum += crate::som::dist_sq(self.node(i), self.node(k)).sqrt();
                            count += 1;
                        }
                    }
                }
                match scaling {
                    UScaling::Sum => sum,
                    UScaling::Mean if count > 0 => sum / count as f64,
                    UScaling::Mean => 0.0,
                }
            })
            .collect();
        let max = u.iter().copied().fold(0.0, f64::max);
        if max > 0.0 {
            u.iter_mut().for_each(|x| *x /= max);
        }
        u
    }

    /// For every node, the task of highest cosine similarity (eq. 5.1) to
    /// it and that similarity: the colour and intensity of Fig. 5.4. Ties
    /// go to the lower task index.
    ///
    /// ```
    /// use som_transfer::{Som, SomParams};
    /// let som = Som::from_weights(1, 2, 2, vec![1.0, 0.1, 0.0, 1.0], SomParams::author())?;
    /// let labels = som.most_similar_task(&[[0.0, 2.0], [3.0, 0.0]])?;
    /// assert_eq!(labels[0].0, 1);
    /// assert_eq!(labels[1], (0, 1.0));
    /// # Ok::<(), som_transfer::SomError>(())
    /// ```
    pub fn most_similar_task<I: AsRef<[f64]>>(&self, tasks: &[I]) -> Result<Vec<(usize, f64)>> {
        check_inputs(tasks, self.dim())?;
        (0..self.len())
            .map(|i| {
                let mut best = (0, f64::NEG_INFINITY);
                for (t, w) in tasks.iter().enumerate() {
                    let c = cosine_similarity(self.node(i), w.as_ref())?;
                    if c > best.1 {
                        best = (t, c);
                    }
                }
                Ok(best)
            })
            .collect()
    }

    /// How many nodes have each task as their most similar task
    /// ([`Som::most_similar_task`]); sums to `len()`.
    ///
    /// ```
    /// use som_transfer::{Som, SomParams};
    /// let som = Som::from_weights(1, 3, 2, vec![1.0, 0.0, 0.9, 0.1, 0.0, 1.0], SomParams::author())?;
    /// assert_eq!(som.nodes_per_task(&[[1.0, 0.0], [0.0, 1.0], [-1.0, -1.0]])?, vec![2, 1, 0]);
    /// # Ok::<(), som_transfer::SomError>(())
    /// ```
    pub fn nodes_per_task<I: AsRef<[f64]>>(&self, tasks: &[I]) -> Result<Vec<usize>> {
        let mut counts = vec![0; tasks.len()];
        for (t, _) in self.most_similar_task(tasks)? {
            counts[t] += 1;
        }
        Ok(counts)
    }

    /// The cosine similarity (eq. 5.1, rl-core's) of node `i` to `x`.
    pub fn similarity(&self, i: usize, x: &[f64]) -> Result<f64> {
        Ok(cosine_similarity(self.node(i), x)?)
    }
}
