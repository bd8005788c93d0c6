//! The map: nodes on an integer grid, their weight vectors and errors, and
//! training (Algorithm 6).

use crate::error::{Result, SomError};
use crate::euclidean::EuclideanState;
use crate::growth::Growth;
use crate::params::{Distance, Neighbourhood, Schedule, SomParams, TieBreak};
use rand::RngExt;
use rl_core::DimensionError;
use rl_core::seed::RlRng;
use rl_core::similarity::cosine_similarity;
use serde::{Deserialize, Serialize};
use std::collections::HashMap;

/// A grid position `(row, column)`. Rows grow southwards, columns
/// eastwards.
pub type Coord = (i32, i32);

/// A self-organising map whose nodes sit at distinct integer grid
/// positions: a full rectangle for a plain SOM or the thesis's square
/// growth, any connected shape for GSOM growth.
///
/// ```
/// use som_transfer::{Som, SomParams};
/// use rl_core::seed::Seed;
///
/// let mut rng = Seed::root(1).child("som").rng();
/// let params = SomParams::author().with_iterations(50)?;
/// let mut som = Som::random(2, 2, 3, params, &mut rng)?;
/// let tasks = vec![vec![1.0, 0.0, 0.0], vec![0.0, 1.0, 0.0], vec![0.0, 0.0, 1.0]];
/// let report = som.train(&tasks, &mut rng)?;
/// assert!(som.len() >= 4 && som.is_full_square().is_some());
/// assert_eq!(report.nodes_after, som.len());
/// // Every task now has a node pointing its way.
/// for t in &tasks {
///     let (_, cos) = som.best_match(t)?;
///     assert!(cos > 0.5);
/// }
/// # Ok::<(), som_transfer::SomError>(())
/// ```
#[derive(Debug, Clone)]
pub struct Som {
    dim: usize,
    coords: Vec<Coord>,
    weights: Vec<f64>,
    errors: Vec<f64>,
    params: SomParams,
    index: HashMap<Coord, usize>,
    norms_sq: Vec<f64>,
    /// Bumped whenever nodes are added (precomputed scores go stale).
    generation: u64,
}

impl PartialEq for Som {
    /// Equal nodes (positions, weights, errors) and parameters; caches are
    /// not compared.
    fn eq(&self, other: &Self) -> bool {
        self.dim == other.dim
            && self.coords == other.coords
            && self.weights == other.weights
            && self.errors == other.errors
            && self.params == other.params
    }
}

/// What a training run did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrainReport {
    /// Iterations run.
    pub iterations: usize,
    /// Single-input steps run.
    pub steps: usize,
    /// Growth events.
    pub growth_events: usize,
    /// Nodes before training.
    pub nodes_before: usize,
    /// Nodes after training.
    pub nodes_after: usize,
    /// The total node error `E` at the end.
    pub total_error: f64,
}

/// Sum of products with eight independent accumulators (vectorises).
#[inline]
pub(crate) fn dot(a: &[f64], b: &[f64]) -> f64 {
    let (ca, cb) = (a.chunks_exact(8), b.chunks_exact(8));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    let mut acc = [0.0f64; 8];
    for (x, y) in ca.zip(cb) {
        for i in 0..8 {
            acc[i] += x[i] * y[i];
        }
    }
    let mut s = ((acc[0] + acc[4]) + (acc[1] + acc[5])) + ((acc[2] + acc[6]) + (acc[3] + acc[7]));
    for (x, y) in ra.iter().zip(rb) {
        s += x * y;
    }
    s
}

/// Squared Euclidean distance with eight accumulators.
#[inline]
pub(crate) fn dist_sq(a: &[f64], b: &[f64]) -> f64 {
    let (ca, cb) = (a.chunks_exact(8), b.chunks_exact(8));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    let mut acc = [0.0f64; 8];
    for (x, y) in ca.zip(cb) {
        for i in 0..8 {
            let d = x[i] - y[i];
            acc[i] += d * d;
        }
    }
    let mut s = ((acc[0] + acc[4]) + (acc[1] + acc[5])) + ((acc[2] + acc[6]) + (acc[3] + acc[7]));
    for (x, y) in ra.iter().zip(rb) {
        let d = x - y;
        s += d * d;
    }
    s
}

/// `w += c (x - w)`, returning the new `|w|^2`.
#[inline]
fn update_norm(w: &mut [f64], x: &[f64], c: f64) -> f64 {
    let mut acc = [0.0f64; 8];
    let split = w.len() - w.len() % 8;
    let (wh, wt) = w.split_at_mut(split);
    let (xh, xt) = x.split_at(split);
    for (wc, xc) in wh.chunks_exact_mut(8).zip(xh.chunks_exact(8)) {
        for i in 0..8 {
            let v = wc[i] + c * (xc[i] - wc[i]);
            wc[i] = v;
            acc[i] += v * v;
        }
    }
    let mut s = ((acc[0] + acc[4]) + (acc[1] + acc[5])) + ((acc[2] + acc[6]) + (acc[3] + acc[7]));
    for (wv, xv) in wt.iter_mut().zip(xt) {
        *wv += c * (xv - *wv);
        s += *wv * *wv;
    }
    s
}

/// The fast cosine of eq. 5.1 from a dot product and squared norms, with
/// rl-core's [`cosine_similarity`] as the fallback wherever the fast form
/// could lose range (so the two agree to rounding everywhere).
#[inline]
fn cosine_fast(x: &[f64], w: &[f64], d: f64, nx: f64, nw: f64) -> f64 {
    if nx == 0.0 || nw == 0.0 {
        return 0.0;
    }
    let c = d / (nx.sqrt() * nw.sqrt());
    if c.is_finite() && nx.is_normal() && nw.is_normal() && nx < 1e300 && nw < 1e300 {
        c.clamp(-1.0, 1.0)
    } else {
        cosine_similarity(x, w).unwrap_or(0.0)
    }
}

pub(crate) fn check_finite(what: &'static str, v: &[f64]) -> Result<()> {
    match v.iter().find(|x| !x.is_finite()) {
        Some(&value) => Err(SomError::NonFinite { what, value }),
        None => Ok(()),
    }
}

pub(crate) fn check_inputs<I: AsRef<[f64]>>(inputs: &[I], dim: usize) -> Result<()> {
    if inputs.is_empty() {
        return Err(SomError::NoInputs);
    }
    for x in inputs {
        let x = x.as_ref();
        if x.len() != dim {
            return Err(DimensionError {
                what: "input vector length",
                expected: dim,
                actual: x.len(),
            }
            .into());
        }
        check_finite("an input weight", x)?;
    }
    Ok(())
}

/// The best score (largest) and its node; ties to the first, or uniformly
/// at random (reservoir sampling over the tied nodes).
fn select(scores: &[f64], tie_break: TieBreak, rng: &mut RlRng) -> (usize, f64) {
    if tie_break == TieBreak::First {
        return first_best(scores);
    }
    let mut best = (0, f64::NEG_INFINITY);
    let mut ties = 0u32;
    for (j, &s) in scores.iter().enumerate() {
        if s > best.1 {
            best = (j, s);
            ties = 1;
        } else if s == best.1 {
            ties += 1;
            if rng.random_range(0..ties) == 0 {
                best.0 = j;
            }
        }
    }
    best
}

/// The best score and its node, ties to the first; `(0, -inf)` if no
/// score exceeds `-inf`.
pub(crate) fn first_best(scores: &[f64]) -> (usize, f64) {
    let mut best = (0, f64::NEG_INFINITY);
    for (j, &s) in scores.iter().enumerate() {
        if s > best.1 {
            best = (j, s);
        }
    }
    best
}

/// A map's node data, borrowed apart so that module `split` can hand
/// disjoint runs of nodes to threads.
pub(crate) struct MapParts<'a> {
    pub dim: usize,
    pub coords: &'a [Coord],
    pub weights: &'a mut [f64],
    pub norms: &'a mut [f64],
    pub errors: &'a mut [f64],
}

/// The cached neighbourhood factors of [`Som::coefficients`], valid for
/// one `(node generation, sigma)`.
#[derive(Debug, Default)]
pub(crate) struct NeighbourTable {
    key: Option<(u64, u64)>,
    values: Vec<f64>,
}

/// What [`Som::coefficients`] needs of the map besides the nodes'
/// positions: its parameters, its node generation and its extent (the
/// table's length). Copied out of the map, so that threads owning disjoint
/// parts of the weights (module `split`) can compute their nodes'
/// coefficients with the same expressions.
#[derive(Debug, Clone, Copy)]
pub(crate) struct MapGeometry {
    params: SomParams,
    generation: u64,
    /// `None`: the `coords` given are the whole map, and the extent is
    /// taken from them when the table must be rebuilt (only then: the
    /// serial step does not pay for it every step).
    extent: Option<usize>,
}

/// The table length for nodes at `coords`: the larger side of their
/// bounding box.
fn extent_of(coords: &[Coord]) -> usize {
    let (r0, c0, r1, c1) = bounds_of(coords);
    (r1 - r0).max(c1 - c0) as usize + 1
}

/// `(min row, min col, max row, max col)` over `coords`.
fn bounds_of(coords: &[Coord]) -> (i32, i32, i32, i32) {
    coords.iter().fold(
        (i32::MAX, i32::MAX, i32::MIN, i32::MIN),
        |(a, b, c, d), &(r, k)| (a.min(r), b.min(k), c.max(r), d.max(k)),
    )
}

impl MapGeometry {
    /// The geometry of `som`, its extent taken now (for callers that pass
    /// part of the nodes to [`MapGeometry::coefficients`]).
    pub(crate) fn of(som: &Som) -> Self {
        MapGeometry {
            params: som.params,
            generation: som.generation,
            extent: Some(extent_of(&som.coords)),
        }
    }

    /// The map's parameters.
    pub(crate) fn params(&self) -> &SomParams {
        &self.params
    }

    /// The step sizes of the nodes at `coords` for a winner at `win`
    /// (see [`Som::coefficients`]).
    pub(crate) fn coefficients(
        &self,
        coords: &[Coord],
        win: Coord,
        sigma: f64,
        kappa: f64,
        table: &mut NeighbourTable,
        out: &mut Vec<f64>,
    ) {
        let p = &self.params;
        let (wr, wc) = win;
        let d2s = 2.0 * sigma * sigma;
        if p.neighbourhood == Neighbourhood::GaussianSquared {
            let key = (self.generation, sigma.to_bits());
            if table.key != Some(key) {
                let extent = self.extent.unwrap_or_else(|| extent_of(coords));
                table.values.clear();
                table
                    .values
                    .extend((0..extent).map(|k| (-((k * k) as f64) / d2s).exp()));
                table.key = Some(key);
            }
        }
        let table = &table.values;
        out.clear();
        out.extend(coords.iter().map(|&(r, c)| {
            let (dr, dc) = (
                (r - wr).unsigned_abs() as usize,
                (c - wc).unsigned_abs() as usize,
            );
            let h = match p.neighbourhood {
                Neighbourhood::GaussianSquared => table[dr] * table[dc],
                Neighbourhood::GaussianLinear => {
                    (-(((dr * dr + dc * dc) as f64).sqrt()) / d2s).exp()
                }
            };
            if h < p.cutoff { 0.0 } else { h * kappa }
        }));
    }
}

/// How the inputs of a run are drawn.
pub(crate) enum Plan<'a> {
    Random,
    Fixed(&'a [usize]),
}

impl Som {
    /// A `rows x cols` map with weights uniform in [0, 1) (the author's
    /// `rand(s_x(1), p.N_SOM)`), nodes in row-major order.
    pub fn random(
        rows: usize,
        cols: usize,
        dim: usize,
        params: SomParams,
        rng: &mut RlRng,
    ) -> Result<Self> {
        let n = rows
            .checked_mul(cols)
            .and_then(|n| n.checked_mul(dim))
            .ok_or(SomError::TooManyNodes {
                requested: usize::MAX,
                limit: params.max_nodes,
            })?;
        let weights: Vec<f64> = (0..n).map(|_| rng.random::<f64>()).collect();
        Som::from_weights(rows, cols, dim, weights, params)
    }

    /// A `rows x cols` map with the given weights, node `(r, c)` at
    /// `weights[(r * cols + c) * dim..][..dim]`.
    ///
    /// ```
    /// use som_transfer::{Som, SomParams};
    /// let som = Som::from_weights(1, 2, 2, vec![1.0, 0.0, 0.0, 1.0], SomParams::author())?;
    /// assert_eq!(som.node(1), &[0.0, 1.0]);
    /// assert_eq!(som.coord(1), (0, 1));
    /// assert!(Som::from_weights(1, 2, 2, vec![1.0; 3], SomParams::author()).is_err());
    /// # Ok::<(), som_transfer::SomError>(())
    /// ```
    pub fn from_weights(
        rows: usize,
        cols: usize,
        dim: usize,
        weights: Vec<f64>,
        params: SomParams,
    ) -> Result<Self> {
        rl_core::params::nonzero("rows", rows)?;
        rl_core::params::nonzero("cols", cols)?;
        let coords = (0..rows)
            .flat_map(|r| (0..cols).map(move |c| (r as i32, c as i32)))
            .collect();
        Som::from_nodes(dim, coords, weights, params)
    }

    /// A map of nodes at arbitrary distinct grid positions.
    pub fn from_nodes(
        dim: usize,
        coords: Vec<Coord>,
        weights: Vec<f64>,
        params: SomParams,
    ) -> Result<Self> {
        let errors = vec![0.0; coords.len()];
        Som::assemble(dim, coords, weights, errors, params)
    }

    fn assemble(
        dim: usize,
        coords: Vec<Coord>,
        weights: Vec<f64>,
        errors: Vec<f64>,
        params: SomParams,
    ) -> Result<Self> {
        params.check()?;
        rl_core::params::nonzero("weight vector length", dim)?;
        rl_core::params::nonzero("nodes", coords.len())?;
        if coords.len() > params.max_nodes {
            return Err(SomError::TooManyNodes {
                requested: coords.len(),
                limit: params.max_nodes,
            });
        }
        let expected = coords
            .len()
            .checked_mul(dim)
            .ok_or_else(|| SomError::InvalidMap("nodes x dimension overflows".into()))?;
        if weights.len() != expected {
            return Err(DimensionError {
                what: "map weights (nodes x dimension)",
                expected,
                actual: weights.len(),
            }
            .into());
        }
        if errors.len() != coords.len() {
            return Err(SomError::InvalidMap(format!(
                "{} errors for {} nodes",
                errors.len(),
                coords.len()
            )));
        }
        check_finite("a node weight", &weights)?;
        if let Some(&e) = errors.iter().find(|e| !(e.is_finite() && **e >= 0.0)) {
            return Err(SomError::InvalidMap(format!("node error {e}")));
        }
        let mut index = HashMap::with_capacity(coords.len());
        for (i, &c) in coords.iter().enumerate() {
            if index.insert(c, i).is_some() {
                return Err(SomError::InvalidMap(format!("two nodes at {c:?}")));
            }
        }
        let norms_sq = weights.chunks_exact(dim).map(|w| dot(w, w)).collect();
        Ok(Som {
            dim,
            coords,
            weights,
            errors,
            params,
            index,
            norms_sq,
            generation: 0,
        })
    }

    /// Number of nodes `N`.
    pub fn len(&self) -> usize {
        self.coords.len()
    }

    /// Always false: a map has at least one node.
    pub fn is_empty(&self) -> bool {
        self.coords.is_empty()
    }

    /// Length of every weight vector.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// The weight vector of node `i` (panics if `i >= len()`).
    pub fn node(&self, i: usize) -> &[f64] {
        &self.weights[i * self.dim..(i + 1) * self.dim]
    }

    /// All weights, node after node.
    pub fn weights(&self) -> &[f64] {
        &self.weights
    }

    /// The grid position of node `i`.
    pub fn coord(&self, i: usize) -> Coord {
        self.coords[i]
    }

    /// Every node's grid position.
    pub fn coords(&self) -> &[Coord] {
        &self.coords
    }

    /// The node at grid position `c`, if any.
    pub fn node_at(&self, c: Coord) -> Option<usize> {
        self.index.get(&c).copied()
    }

    /// The accumulated errors `e_i` (eq. 5.2) of the last training run.
    pub fn errors(&self) -> &[f64] {
        &self.errors
    }

    /// Mutable errors, for growth rules (GSOM's error distribution).
    pub fn errors_mut(&mut self) -> &mut [f64] {
        &mut self.errors
    }

    /// The total error `E = sum_i e_i`.
    pub fn total_error(&self) -> f64 {
        self.errors.iter().sum()
    }

    /// The map's parameters.
    pub fn params(&self) -> &SomParams {
        &self.params
    }

    /// Replaces the parameters (checked; the nodes are kept).
    pub fn set_params(&mut self, params: SomParams) -> Result<()> {
        params.check()?;
        if self.len() > params.max_nodes {
            return Err(SomError::TooManyNodes {
                requested: self.len(),
                limit: params.max_nodes,
            });
        }
        self.params = params;
        Ok(())
    }

    /// Overwrites node `j`'s weights (crate-internal: the caller keeps the
    /// norm cache current).
    pub(crate) fn set_node_weights(&mut self, j: usize, w: &[f64]) {
        let dim = self.dim;
        self.weights[j * dim..(j + 1) * dim].copy_from_slice(w);
    }

    /// The cached squared norms `|w_j|^2` (crate-internal).
    pub(crate) fn norms(&self) -> &[f64] {
        &self.norms_sq
    }

    /// The weights, the norm cache and the dimension, for a step that keeps
    /// the cache current itself.
    pub(crate) fn weights_and_norms_mut(&mut self) -> (&mut [f64], &mut [f64], usize) {
        (&mut self.weights, &mut self.norms_sq, self.dim)
    }

    /// The node data borrowed apart (module `split`).
    pub(crate) fn parts_mut(&mut self) -> MapParts<'_> {
        MapParts {
            dim: self.dim,
            coords: &self.coords,
            weights: &mut self.weights,
            norms: &mut self.norms_sq,
            errors: &mut self.errors,
        }
    }

    /// The side `s` if the nodes are exactly the square `(0..s) x (0..s)`.
    pub fn is_full_square(&self) -> Option<usize> {
        let n = self.len();
        let s = n.isqrt();
        (s * s == n
            && self
                .coords
                .iter()
                .all(|&(r, c)| r >= 0 && c >= 0 && (r as usize) < s && (c as usize) < s))
        .then_some(s)
    }

    /// `(min row, min col, max row, max col)` over the nodes.
    pub fn bounds(&self) -> (i32, i32, i32, i32) {
        bounds_of(&self.coords)
    }

    /// Adds a node at a free grid position (for growth rules).
    pub fn push_node(&mut self, at: Coord, weights: &[f64], error: f64) -> Result<usize> {
        if weights.len() != self.dim {
            return Err(DimensionError {
                what: "new node weights",
                expected: self.dim,
                actual: weights.len(),
            }
            .into());
        }
        check_finite("a new node weight", weights)?;
        if !(error.is_finite() && error >= 0.0) {
            return Err(SomError::InvalidMap(format!("new node error {error}")));
        }
        if self.len() >= self.params.max_nodes {
            return Err(SomError::TooManyNodes {
                requested: self.len() + 1,
                limit: self.params.max_nodes,
            });
        }
        if self.index.contains_key(&at) {
            return Err(SomError::InvalidMap(format!("position {at:?} is taken")));
        }
        let i = self.len();
        self.generation += 1;
        self.index.insert(at, i);
        self.coords.push(at);
        self.weights.extend_from_slice(weights);
        self.errors.push(error);
        self.norms_sq.push(dot(weights, weights));
        Ok(i)
    }

    /// Square growth (section 5.3.1): a full `s x s` map gains a column to
    /// the east and a row to the south (`N' = (sqrt N + 1)^2`). Each new
    /// node starts at the mean of its old 8-neighbours and with error
    /// `new_error` (the author's `GSOM_add_new.m`); old nodes keep their
    /// positions, weights and errors; nodes are renumbered row-major.
    ///
    /// ```
    /// use som_transfer::{Som, SomParams};
    /// let mut som = Som::from_weights(1, 1, 2, vec![1.0, 2.0], SomParams::author())?;
    /// som.grow_square(0.0)?;
    /// assert_eq!(som.len(), 4);
    /// for i in 0..4 {
    ///     assert_eq!(som.node(i), &[1.0, 2.0]); // each new node's one old neighbour
    /// }
    /// # Ok::<(), som_transfer::SomError>(())
    /// ```
    pub fn grow_square(&mut self, new_error: f64) -> Result<()> {
        let s = self
            .is_full_square()
            .ok_or(SomError::NotSquare { nodes: self.len() })?;
        let t = s + 1;
        if t * t > self.params.max_nodes {
            return Err(SomError::TooManyNodes {
                requested: t * t,
                limit: self.params.max_nodes,
            });
        }
        if !(new_error.is_finite() && new_error >= 0.0) {
            return Err(SomError::InvalidMap(format!("new node error {new_error}")));
        }
        let dim = self.dim;
        let mut weights = vec![0.0; t * t * dim];
        let mut errors = vec![new_error; t * t];
        for (i, &(r, c)) in self.coords.iter().enumerate() {
            let j = r as usize * t + c as usize;
            weights[j * dim..(j + 1) * dim].copy_from_slice(&self.weights[i * dim..(i + 1) * dim]);
            errors[j] = self.errors[i];
        }
        let mut mean = vec![0.0; dim];
        for r in 0..t {
            for c in 0..t {
                if r < s && c < s {
                    continue;
                }
                mean.iter_mut().for_each(|m| *m = 0.0);
                let mut count = 0usize;
                for dr in -1i64..=1 {
                    for dc in -1i64..=1 {
                        let (nr, nc) = (r as i64 + dr, c as i64 + dc);
                        if (dr, dc) == (0, 0)
                            || nr < 0
                            || nc < 0
                            || nr >= s as i64
                            || nc >= s as i64
                        {
                            continue;
                        }
                        let k = nr as usize * t + nc as usize;
                        for (m, w) in mean.iter_mut().zip(&weights[k * dim..(k + 1) * dim]) {
                            *m += w;
                        }
                        count += 1;
                    }
                }
                let j = r * t + c;
                for (w, m) in weights[j * dim..(j + 1) * dim].iter_mut().zip(&mean) {
                    *w = m / count as f64;
                }
            }
        }
        let coords: Vec<Coord> = (0..t)
            .flat_map(|r| (0..t).map(move |c| (r as i32, c as i32)))
            .collect();
        self.generation += 1;
        self.index = coords.iter().enumerate().map(|(i, &c)| (c, i)).collect();
        self.coords = coords;
        self.norms_sq = weights.chunks_exact(dim).map(|w| dot(w, w)).collect();
        self.weights = weights;
        self.errors = errors;
        Ok(())
    }

    /// The node most similar to `x` and its score: the cosine (eq. 5.1)
    /// for a cosine map, the Euclidean distance for a Euclidean one. Ties
    /// go to the lowest index.
    pub fn best_match(&self, x: &[f64]) -> Result<(usize, f64)> {
        check_inputs(&[x], self.dim)?;
        let nx = dot(x, x);
        let (i, s) = self.winner_first(x, nx);
        Ok(match self.params.distance {
            Distance::Cosine => (i, s),
            Distance::Euclidean => (i, (-s).sqrt()),
        })
    }

    /// Score of node `j` for `x`: larger is better (cosine, or minus the
    /// squared distance).
    #[inline]
    pub(crate) fn score(&self, x: &[f64], nx: f64, j: usize) -> f64 {
        let w = self.node(j);
        match self.params.distance {
            Distance::Cosine => cosine_fast(x, w, dot(x, w), nx, self.norms_sq[j]),
            Distance::Euclidean => -dist_sq(x, w),
        }
    }

    /// The cosine (eq. 5.1) of node `j` to `x` (`nx = |x|^2`) from the
    /// cached norm, whatever the map's distance.
    #[inline]
    pub(crate) fn cosine_to(&self, x: &[f64], nx: f64, j: usize) -> f64 {
        let w = self.node(j);
        cosine_fast(x, w, dot(x, w), nx, self.norms_sq[j])
    }

    pub(crate) fn winner_first(&self, x: &[f64], nx: f64) -> (usize, f64) {
        let mut best = (0, f64::NEG_INFINITY);
        for j in 0..self.len() {
            let s = self.score(x, nx, j);
            if s > best.1 {
                best = (j, s);
            }
        }
        best
    }

    /// Trains on `inputs` with the map's own growth rule
    /// ([`SomParams::growth`]); see [`Som::train_with`].
    pub fn train<I: AsRef<[f64]>>(&mut self, inputs: &[I], rng: &mut RlRng) -> Result<TrainReport> {
        let growth = self.params.growth;
        if self.span_applies(inputs.len()) {
            check_inputs(inputs, self.dim)?;
            return self.run_span(inputs, Plan::Random, rng);
        }
        self.train_with(inputs, &growth, rng)
    }

    /// Algorithm 6 with any growth rule: node errors start at 0; each step
    /// draws an input `x` (uniformly, with replacement), finds the winner,
    /// adds its error (`1 - cos`, eq. 5.2, or the squared distance), moves
    /// every node `w_j += kappa h(d_j) (x - w_j)`, and asks `growth` after
    /// the step and after each iteration whether to grow.
    pub fn train_with<I: AsRef<[f64]>, G: Growth + ?Sized>(
        &mut self,
        inputs: &[I],
        growth: &G,
        rng: &mut RlRng,
    ) -> Result<TrainReport> {
        self.run(inputs, Plan::Random, growth, rng)
    }

    /// One step per entry of `order` (input `order[k]` at iteration `k`),
    /// as MiniSom's `train(data, n, random_order=False)` does with
    /// `order[k] = k % len`. Growth follows the map's rule; a random
    /// tie-break draws from `rng`.
    pub fn train_in_order<I: AsRef<[f64]>>(
        &mut self,
        inputs: &[I],
        order: &[usize],
        rng: &mut RlRng,
    ) -> Result<TrainReport> {
        if let Some(&index) = order.iter().find(|&&i| i >= inputs.len()) {
            return Err(SomError::BadIndex {
                index,
                len: inputs.len(),
            });
        }
        rl_core::params::nonzero("order length", order.len())?;
        let growth = self.params.growth;
        if self.span_applies(inputs.len()) {
            check_inputs(inputs, self.dim)?;
            return self.run_span(inputs, Plan::Fixed(order), rng);
        }
        self.run(inputs, Plan::Fixed(order), &growth, rng)
    }

    /// [`Som::train`] with the nodes split between `threads` threads, one
    /// contiguous run of nodes each, for the Euclidean job of MiniSom's
    /// users (a fixed map). The result is [`Som::train`]'s, bit for bit,
    /// for any thread count: each node's update and score are the same
    /// operations in the same order, the threads agree on each step's
    /// winner by comparing their parts' best scores in node order (ties to
    /// the first node, as [`TieBreak::First`]), and every thread draws the
    /// inputs from its own copy of `rng`'s stream, so `rng` ends where
    /// [`Som::train`] leaves it.
    ///
    /// The split applies to Euclidean maps with [`GrowthKind::Off`] and
    /// [`TieBreak::First`] (MiniSom's setting); any other map, or
    /// `threads == 1`, trains on the calling thread exactly as
    /// [`Som::train`]. At most one thread per node and 64 threads in all
    /// are started (the result is the same for any count). The threads wait for each other once per step
    /// (spinning, then yielding), so they pay off only when each has a core
    /// of its own: docs/performance.md has the measurements.
    ///
    /// ```
    /// use som_transfer::{Som, SomParams};
    /// use rl_core::seed::Seed;
    ///
    /// let mut rng = Seed::root(3).rng();
    /// let params = SomParams::minisom(1.0, 0.5, 200)?;
    /// let base = Som::random(6, 5, 4, params, &mut rng)?;
    /// let data: Vec<Vec<f64>> = (0..50).map(|i| vec![(i % 7) as f64, 1.0, 0.5, (i % 3) as f64]).collect();
    /// let (mut one, mut two) = (base.clone(), base);
    /// let (mut r1, mut r2) = (Seed::root(4).rng(), Seed::root(4).rng());
    /// one.train(&data, &mut r1)?;
    /// two.train_threads(&data, 2, &mut r2)?;
    /// assert_eq!(one, two); // the same weights and errors, bit for bit
    /// # Ok::<(), som_transfer::SomError>(())
    /// ```
    ///
    /// [`GrowthKind::Off`]: crate::GrowthKind::Off
    pub fn train_threads<I: AsRef<[f64]> + Sync>(
        &mut self,
        inputs: &[I],
        threads: usize,
        rng: &mut RlRng,
    ) -> Result<TrainReport> {
        rl_core::params::nonzero("threads", threads)?;
        if !self.splits(threads) {
            return self.train(inputs, rng);
        }
        check_inputs(inputs, self.dim)?;
        self.run_split(inputs, Plan::Random, threads, rng)
    }

    /// [`Som::train_in_order`] with the nodes split between `threads`
    /// threads, as [`Som::train_threads`]: the same result, bit for bit.
    pub fn train_in_order_threads<I: AsRef<[f64]> + Sync>(
        &mut self,
        inputs: &[I],
        order: &[usize],
        threads: usize,
        rng: &mut RlRng,
    ) -> Result<TrainReport> {
        rl_core::params::nonzero("threads", threads)?;
        if !self.splits(threads) {
            return self.train_in_order(inputs, order, rng);
        }
        if let Some(&index) = order.iter().find(|&&i| i >= inputs.len()) {
            return Err(SomError::BadIndex {
                index,
                len: inputs.len(),
            });
        }
        rl_core::params::nonzero("order length", order.len())?;
        check_inputs(inputs, self.dim)?;
        self.run_split(inputs, Plan::Fixed(order), threads, rng)
    }

    /// Whether [`Som::train_threads`] splits this map between `threads`
    /// threads.
    fn splits(&self, threads: usize) -> bool {
        let p = &self.params;
        threads > 1
            && self.len() > 1
            && p.distance == Distance::Euclidean
            && p.growth == crate::GrowthKind::Off
            && p.tie_break == TieBreak::First
    }

    /// The schedule of a run: `(iterations, steps per iteration)`.
    pub(crate) fn schedule_of(&self, plan: &Plan<'_>, m: usize) -> (usize, usize) {
        let p = &self.params;
        match (plan, p.schedule) {
            (Plan::Fixed(order), _) => (order.len(), 1),
            (Plan::Random, Schedule::Passes) => (p.iterations, m),
            (Plan::Random, Schedule::Samples) => (p.iterations, 1),
        }
    }

    fn run<I: AsRef<[f64]>, G: Growth + ?Sized>(
        &mut self,
        inputs: &[I],
        plan: Plan<'_>,
        growth: &G,
        rng: &mut RlRng,
    ) -> Result<TrainReport> {
        check_inputs(inputs, self.dim)?;
        let input_norms: Vec<f64> = inputs.iter().map(|x| dot(x.as_ref(), x.as_ref())).collect();
        let nodes_before = self.len();
        self.errors.iter_mut().for_each(|e| *e = 0.0);
        let p = self.params;
        let m = inputs.len();
        let (iterations, per_iteration) = self.schedule_of(&plan, m);
        let mut growth_events = 0;
        let mut steps = 0;
        let (mut table, mut coefs) = (NeighbourTable::default(), Vec::new());
        // Scores of every node for the next input, computed while the
        // current step updates the nodes (one pass over the weights per
        // step); valid for `(input, generation)`.
        let mut scores: Vec<f64> = Vec::new();
        let mut scored: Option<(usize, u64)> = None;
        let total = iterations * per_iteration;
        let draw = |k: usize, rng: &mut RlRng| match plan {
            Plan::Fixed(order) => order[k],
            Plan::Random => rng.random_range(0..m),
        };
        let mut next = None;
        // Euclidean maps score from cached norms and skip proven no-op
        // updates (module `euclidean`); the cache starts exact.
        let mut euclid = (p.distance == Distance::Euclidean).then(|| {
            self.refresh_norms();
            EuclideanState::new(inputs)
        });
        for t in 0..iterations {
            let sigma = p.sigma_decay.at(p.sigma0, t, iterations);
            let kappa = p.kappa_decay.at(p.kappa0, t, iterations);
            let e_before = self.total_error();
            for _ in 0..per_iteration {
                let i = match next.take() {
                    Some(i) => i,
                    None => draw(steps, rng),
                };
                let x = inputs[i].as_ref();
                if scored != Some((i, self.generation)) {
                    match euclid.as_mut() {
                        Some(e) => e.score_all(self, x, &mut scores),
                        None => {
                            scores.clear();
                            scores
                                .extend((0..self.len()).map(|j| self.score(x, input_norms[i], j)));
                        }
                    }
                }
                let (win, score) = select(&scores, p.tie_break, rng);
                let err = match p.distance {
                    Distance::Cosine => 1.0 - score,
                    // The exact squared distance, as the direct score was.
                    Distance::Euclidean => dist_sq(x, self.node(win)),
                };
                self.errors[win] += err;
                self.coefficients(win, sigma, kappa, &mut table, &mut coefs);
                steps += 1;
                let k = (steps < total).then(|| draw(steps, rng));
                next = k;
                match (euclid.as_mut(), k) {
                    (Some(e), k) => {
                        let y = k.map(|k| inputs[k].as_ref());
                        e.step(self, (x, i, input_norms[i]), &coefs, y, &mut scores);
                    }
                    (None, Some(k)) => self.update_and_score(
                        x,
                        &coefs,
                        inputs[k].as_ref(),
                        input_norms[k],
                        &mut scores,
                    ),
                    (None, None) => self.update_only(x, &coefs),
                }
                if let Some(k) = k {
                    scored = Some((k, self.generation));
                }
                if growth.after_step(self, win)? {
                    growth_events += 1;
                }
            }
            if growth.after_iteration(self, e_before)? {
                growth_events += 1;
            }
        }
        if p.distance == Distance::Euclidean {
            self.refresh_norms();
        }
        Ok(TrainReport {
            iterations,
            steps,
            growth_events,
            nodes_before,
            nodes_after: self.len(),
            total_error: self.total_error(),
        })
    }

    /// Moves every node of a cosine map with a non-zero coefficient
    /// towards `x`, keeping the norm cache current (Euclidean maps step in
    /// module `euclidean`).
    fn update_only(&mut self, x: &[f64], coefs: &[f64]) {
        let dim = self.dim;
        for (j, &coef) in coefs.iter().enumerate() {
            if coef == 0.0 {
                continue;
            }
            let w = &mut self.weights[j * dim..(j + 1) * dim];
            self.norms_sq[j] = update_norm(w, x, coef);
        }
    }

    /// [`Som::update_only`], scoring every node for the next input `y` in
    /// the same pass.
    fn update_and_score(
        &mut self,
        x: &[f64],
        coefs: &[f64],
        y: &[f64],
        ny: f64,
        scores: &mut Vec<f64>,
    ) {
        let dim = self.dim;
        scores.resize(self.len(), 0.0);
        for (j, &coef) in coefs.iter().enumerate() {
            if coef == 0.0 {
                scores[j] = self.score(y, ny, j);
                continue;
            }
            let w = &mut self.weights[j * dim..(j + 1) * dim];
            // Two passes over one node's weights while they are in L1.
            let nw = update_norm(w, x, coef);
            self.norms_sq[j] = nw;
            scores[j] = cosine_fast(y, w, dot(y, w), ny, nw);
        }
    }

    /// The step size `kappa h(d(winner, j))` of every node `j` (0 for nodes
    /// not updated: below the cutoff, or underflowed).
    ///
    /// `table` caches the one-axis Gaussian factors `exp(-k^2 / 2 sigma^2)`
    /// of [`Neighbourhood::GaussianSquared`] for one `(sigma, node set)`:
    /// within a pass of [`crate::Schedule::Passes`] sigma is fixed and the
    /// nodes change only when the map grows, so the exponentials are
    /// computed once per pass instead of once per step. The values are the
    /// same expressions of the same numbers, so the coefficients are those
    /// of recomputing them every step, bit for bit.
    pub(crate) fn coefficients(
        &self,
        win: usize,
        sigma: f64,
        kappa: f64,
        table: &mut NeighbourTable,
        out: &mut Vec<f64>,
    ) {
        let geometry = MapGeometry {
            params: self.params,
            generation: self.generation,
            extent: None,
        };
        geometry.coefficients(&self.coords, self.coords[win], sigma, kappa, table, out);
    }

    /// Whether every coefficient [`Som::coefficients`] would return for
    /// `(sigma, kappa)` is exactly 0, whatever the winner: `kappa` is 0 and
    /// `2 sigma^2 > 0`, so every `h` is a number in [0, 1] (not NaN) and
    /// `h kappa` (or the cutoff's 0) is +0. The thesis text's kappa decay
    /// (`tau2 = 0.1`) underflows to 0 within about 75 iterations of 1000,
    /// after which a step moves no node.
    pub(crate) fn no_step_moves(sigma: f64, kappa: f64) -> bool {
        kappa == 0.0 && 2.0 * sigma * sigma > 0.0
    }

    /// Recomputes the norm cache (Euclidean steps leave it stale).
    pub(crate) fn refresh_norms(&mut self) {
        self.norms_sq = self
            .weights
            .chunks_exact(self.dim)
            .map(|w| dot(w, w))
            .collect();
    }
}

/// The serialised form of a [`Som`]; loading re-checks every invariant.
#[derive(Serialize, Deserialize)]
struct SomData {
    dim: usize,
    coords: Vec<Coord>,
    weights: Vec<f64>,
    errors: Vec<f64>,
    params: SomParams,
}

impl Serialize for Som {
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        SomData {
            dim: self.dim,
            coords: self.coords.clone(),
            weights: self.weights.clone(),
            errors: self.errors.clone(),
            params: self.params,
        }
        .serialize(s)
    }
}

impl<'de> Deserialize<'de> for Som {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        use serde::de::Error;
        let data = SomData::deserialize(d)?;
        // The coordinate index and the norm cache are built from the file's
        // nodes but are not stored in it: claim them first.
        let n = data.coords.len() as u64;
        rl_core::persist::claim_allocation(
            "a map's coordinate index and norm cache",
            n.saturating_mul(40),
        )
        .map_err(D::Error::custom)?;
        Som::assemble(
            data.dim,
            data.coords,
            data.weights,
            data.errors,
            data.params,
        )
        .map_err(D::Error::custom)
    }
}

impl rl_core::persist::Persist for Som {
    const KIND: &'static str = "som-transfer/Som";
    const SCHEMA: u16 = 1;
}
