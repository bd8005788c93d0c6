//! The online knowledge-base update of section 5.3.1: each new task's
//! weights are presented together with the current nodes' weights, so
//! knowledge accumulates task by task without storing every task.

use crate::error::{Result, SomError};
use crate::params::SomParams;
use crate::som::{Som, TrainReport, check_inputs, dot};
use rl_core::seed::RlRng;
use serde::{Deserialize, Serialize};

/// What happens to a map that is still at its initial size when a task is
/// added.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum SmallMap {
    /// Re-initialise it at random (weights uniform in [0, 1)) before
    /// training; its old nodes are still among the inputs (the author's
    /// `GSOM_add_new.m`: `if s_SOM(2)<=p.N_SOM`, `w=rand(...)`).
    Reinitialise,
    /// Keep training it (section 5.3.1 read literally).
    Keep,
}

/// A growing SOM knowledge base (section 5.3.1, Algorithm 6).
///
/// ```
/// use som_transfer::{KnowledgeBase, SmallMap, SomParams};
/// use rl_core::seed::Seed;
///
/// let params = SomParams::author().with_iterations(100)?;
/// let mut rng = Seed::root(7).child("kb").rng();
/// let mut kb = KnowledgeBase::new(4, 2, params, SmallMap::Reinitialise, &mut rng)?;
/// let tasks = [[1.0, 0.0, 0.0, 0.2], [0.0, 1.0, 0.3, 0.0], [0.0, 0.0, 1.0, 1.0]];
/// for t in &tasks {
///     kb.add_task(t, &mut rng)?;
/// }
/// assert_eq!(kb.tasks_added(), 3);
/// assert!(kb.som().len() > 4); // it grew
/// // Fig. 5.4's labels: how many nodes are most similar to each task.
/// let per_task = kb.som().nodes_per_task(&tasks)?;
/// assert_eq!(per_task.iter().sum::<usize>(), kb.som().len());
/// assert!(kb.most_similar_node(&tasks[0])?.1 > 0.9);
/// # Ok::<(), som_transfer::SomError>(())
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "KbData")]
pub struct KnowledgeBase {
    som: Som,
    initial_side: usize,
    small_map: SmallMap,
    tasks_added: u64,
}

#[derive(Deserialize)]
struct KbData {
    som: Som,
    initial_side: usize,
    small_map: SmallMap,
    tasks_added: u64,
}

impl TryFrom<KbData> for KnowledgeBase {
    type Error = SomError;
    fn try_from(d: KbData) -> Result<Self> {
        rl_core::params::nonzero("initial side", d.initial_side)?;
        Ok(KnowledgeBase {
            som: d.som,
            initial_side: d.initial_side,
            small_map: d.small_map,
            tasks_added: d.tasks_added,
        })
    }
}

impl KnowledgeBase {
    /// An empty knowledge base for weight vectors of length `dim`: a random
    /// `initial_side x initial_side` map (the thesis's `N = 4` is side 2).
    pub fn new(
        dim: usize,
        initial_side: usize,
        params: SomParams,
        small_map: SmallMap,
        rng: &mut RlRng,
    ) -> Result<Self> {
        rl_core::params::nonzero("initial side", initial_side)?;
        let som = Som::random(initial_side, initial_side, dim, params, rng)?;
        Ok(KnowledgeBase {
            som,
            initial_side,
            small_map,
            tasks_added: 0,
        })
    }

    /// Adds a learned task: trains the map on its own nodes plus `task`
    /// (for the first task, on `task` alone, as the author's code does).
    pub fn add_task(&mut self, task: &[f64], rng: &mut RlRng) -> Result<TrainReport> {
        check_inputs(&[task], self.som.dim())?;
        // The old nodes' weights are copied (the map moves them while it
        // trains); the rest of the map (positions, index) is not needed.
        let dim = self.som.dim();
        let old = self.som.weights().to_vec();
        let mut inputs: Vec<&[f64]> = Vec::with_capacity(self.som.len() + 1);
        if self.tasks_added > 0 {
            inputs.extend(old.chunks_exact(dim));
        }
        inputs.push(task);
        let n0 = self.initial_side * self.initial_side;
        if self.small_map == SmallMap::Reinitialise && self.som.len() <= n0 {
            self.som = Som::random(
                self.initial_side,
                self.initial_side,
                dim,
                *self.som.params(),
                rng,
            )?;
        }
        let report = self.som.train(&inputs, rng)?;
        self.tasks_added += 1;
        Ok(report)
    }

    /// The map.
    pub fn som(&self) -> &Som {
        &self.som
    }

    /// The map, mutably (to re-parameterise it).
    pub fn som_mut(&mut self) -> &mut Som {
        &mut self.som
    }

    /// Tasks added so far.
    pub fn tasks_added(&self) -> u64 {
        self.tasks_added
    }

    /// The node most similar (eq. 5.1) to `weights` and its cosine (ties
    /// to the lowest index): the source task of the transfer of section
    /// 5.3.2. One dot product per node, with the nodes' cached norms; equal
    /// to the largest [`Som::similarity`] (rl-core's cosine) up to rounding
    /// (a test checks 1e-12). `benches/som.rs` times it beside that naive
    /// scan.
    pub fn most_similar_node(&self, weights: &[f64]) -> Result<(usize, f64)> {
        check_inputs(&[weights], self.som.dim())?;
        let nx = dot(weights, weights);
        let mut best = (0, f64::NEG_INFINITY);
        for i in 0..self.som.len() {
            let c = self.som.cosine_to(weights, nx, i);
            if c > best.1 {
                best = (i, c);
            }
        }
        Ok(best)
    }
}

impl rl_core::persist::Persist for KnowledgeBase {
    const KIND: &'static str = "som-transfer/KnowledgeBase";
    const SCHEMA: u16 = 1;
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{GrowthKind, NewNodeError, SquareGrowth};
    use rand::RngExt;
    use rl_core::seed::Seed;

    /// F5.9's additions (section 5.4.1, Fig. 5.9) on random tasks, hashed
    /// over every node weight after every addition.
    fn digest(mut p: SomParams, small_map: SmallMap, dim: usize, additions: usize) -> (u64, usize) {
        p.growth = GrowthKind::Square(SquareGrowth::new(0.3, NewNodeError::Zero).unwrap());
        p.max_nodes = 256;
        let mut rng = Seed::root(5).rng();
        let tasks: Vec<Vec<f64>> = (0..200)
            .map(|_| (0..dim).map(|_| rng.random::<f64>() - 0.3).collect())
            .collect();
        let mut kb = KnowledgeBase::new(dim, 2, p, small_map, &mut rng).unwrap();
        let mut h = 0u64;
        for k in 0..additions {
            kb.add_task(&tasks[k % tasks.len()], &mut rng).unwrap();
            for x in kb.som().weights() {
                h = h.rotate_left(5) ^ x.to_bits();
            }
        }
        (h, kb.som().len())
    }

    /// The input-span step's shortcuts (the start-node coefficients kept
    /// as one number per node, dot products taken from the Gram matrix,
    /// the neighbourhood table cached per pass, steps skipped once kappa
    /// is 0) change no bit: the digests are those of the implementation
    /// before them (computed with it on 2026-12-15). The author's case
    /// grows the map from 4 to 16 nodes and re-initialises it while small;
    /// the thesis text's case runs the kappa-underflow path.
    #[test]
    fn f5_9_additions_are_bit_for_bit_those_before_the_shortcuts() {
        let mut author = SomParams::author();
        author.iterations = 300;
        assert_eq!(
            digest(author, SmallMap::Reinitialise, 8, 40),
            (0x6e0c56661678c3b3, 16)
        );
        let thesis = SomParams::thesis_text(0.1).unwrap();
        assert_eq!(
            digest(thesis, SmallMap::Keep, 8, 40),
            (0xd6f26b433a74a7ac, 4)
        );
    }
}
