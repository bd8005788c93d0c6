//! # som-transfer
//!
//! The knowledge base of thesis chapter 5 ("A Scalable Knowledge Storage
//! and Transfer Mechanism"): a growing self-organising map over learned
//! value-function weight vectors (section 5.3.1, Algorithm 6).
//!
//! - [`Som`]: nodes on an integer grid; the winner by cosine similarity
//!   (eq. 5.1, `rl_core::similarity`) or Euclidean distance; a Gaussian
//!   neighbourhood on the grid; exponentially decaying width sigma and
//!   learning rate kappa (or MiniSom's asymptotic decay); node errors
//!   `e += 1 - cos` (eq. 5.2); seeded, deterministic training.
//! - [`Growth`]: growth rules behind one trait: [`SquareGrowth`] (eq. 5.3,
//!   one row and one column, `N' = (sqrt N + 1)^2`, new nodes at the mean
//!   of their neighbours) and [`GsomGrowth`] (Alahakoon et al. 2000, from
//!   boundary nodes).
//! - [`KnowledgeBase`]: the online update: each new task's weights are
//!   trained together with the current nodes (section 5.3.1).
//! - [`analysis`]: quantization and topographic errors, U-matrix, nodes per
//!   task, the most similar task per node, batch best-matching units.
//! - [`growth_bound`]: the growth bound `e_amax` and its derivative
//!   (eqs. 5.4-5.5), plotted by the F5.2 reproduction target.
//! - Save/load of [`Som`] and [`KnowledgeBase`] through `rl_core::persist`
//!   (versioned, checksummed, re-validated on load).
//!
//! ```
//! use som_transfer::{KnowledgeBase, SmallMap, SomParams};
//! use rl_core::persist;
//! use rl_core::seed::Seed;
//!
//! // The author's settings, with the schedule compressed to 60 passes.
//! let params = SomParams::author().with_iterations(60)?;
//! let mut rng = Seed::root(42).child("kb").rng();
//! let mut kb = KnowledgeBase::new(3, 2, params, SmallMap::Reinitialise, &mut rng)?;
//! kb.add_task(&[1.0, 0.0, 0.0], &mut rng)?;
//! kb.add_task(&[0.0, 1.0, 0.0], &mut rng)?;
//! assert!(kb.most_similar_node(&[1.0, 0.0, 0.0])?.1 > 0.99);
//! // The new task is one input among N + 1 (the old nodes and the task), so
//! // on a small map it is stored more coarsely than the first one.
//! let (node, cos) = kb.most_similar_node(&[0.1, 0.9, 0.0])?;
//! assert!(cos > 0.5 && node < kb.som().len());
//! let bytes = persist::to_bytes(&kb)?;
//! assert_eq!(persist::from_bytes::<KnowledgeBase>(&bytes)?, kb);
//! # Ok::<(), som_transfer::SomError>(())
//! ```

pub mod analysis;
pub mod error;
mod euclidean;
pub mod growth;
pub mod growth_bound;
pub mod kb;
pub mod params;
pub mod som;
mod span;
mod split;

pub use analysis::UScaling;
pub use error::{Result, SomError};
pub use growth::{Growth, GrowthKind, GsomGrowth, NewNodeError, SquareGrowth};
pub use kb::{KnowledgeBase, SmallMap};
pub use params::{Algorithm, Decay, Distance, Neighbourhood, Schedule, SomParams, TieBreak};
pub use som::{Coord, Som, TrainReport};
