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
        let mut inputs: Vec<&[f64]> = Vec::with_capacity(self.som.len() + 1);
        let old = self.som.clone();
        if self.tasks_added > 0 {
            inputs.extend((0..old.len()).map(|i| old.node(i)));
        }
        inputs.push(task);
        let n0 = self.initial_side * self.initial_side;
        if self.small_map == SmallMap::Reinitialise && self.som.len() <= n0 {
            self.som = Som::random(
                self.initial_side,
                self.initial_side,
                old.dim(),
                *old.params(),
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
