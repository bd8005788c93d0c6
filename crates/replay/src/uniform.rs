//! Uniform experience replay: a ring buffer sampled uniformly with
//! replacement from a seeded stream (the "uniform random sampling" baseline
//! of Fig. 4.4 and 4.7).

use crate::budget::{Replay, ReplayBudget, ReplayReport};
use crate::error::{ReplayError, Result};
use crate::transition::StoredTransition;
use rand::{Rng, RngExt};
use rl_core::LinearQ;
use rl_core::learner::QLearning;
use rl_core::seed::RlRng;
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

/// A ring buffer of the last `capacity` transitions, sampled uniformly.
///
/// ```
/// use replay::{StoredTransition, UniformReplay};
/// use rl_core::EpisodeStatus;
/// use rl_core::features::ActiveFeatures;
/// use rl_core::seed::Seed;
///
/// let mut buf = UniformReplay::new(2, 4)?;
/// for r in [1.0, 2.0, 3.0] {
///     let x = ActiveFeatures::from_indices(1, [0])?;
///     buf.push(StoredTransition::new((), x.clone(), 0, r, (), x, EpisodeStatus::Running)?)?;
/// }
/// assert_eq!(buf.len(), 2); // the oldest was overwritten
/// let mut batch = Vec::new();
/// buf.sample_into(2, &mut Seed::root(3).rng(), &mut batch)?;
/// assert!(batch.iter().all(|&i| buf.get(i).unwrap().reward > 1.0));
/// assert!(buf.sample_into(3, &mut Seed::root(3).rng(), &mut batch).is_err());
/// # Ok::<(), replay::ReplayError>(())
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "RawUniform<S>", bound(deserialize = "S: DeserializeOwned"))]
pub struct UniformReplay<S = ()> {
    capacity: usize,
    batch_size: usize,
    slots: Vec<StoredTransition<S>>,
    next: usize,
}

#[derive(Deserialize)]
#[serde(bound(deserialize = "S: DeserializeOwned"))]
struct RawUniform<S> {
    capacity: usize,
    batch_size: usize,
    slots: Vec<StoredTransition<S>>,
    next: usize,
}

impl<S> TryFrom<RawUniform<S>> for UniformReplay<S> {
    type Error = ReplayError;
    fn try_from(r: RawUniform<S>) -> Result<Self> {
        let mut b = UniformReplay::new(r.capacity, r.batch_size)?;
        if r.slots.len() > r.capacity
            || r.next >= r.capacity
            || (r.slots.len() < r.capacity && r.next != r.slots.len() % r.capacity)
        {
            return Err(ReplayError::Corrupt(format!(
                "uniform buffer: {} slots, next {}, capacity {}",
                r.slots.len(),
                r.next,
                r.capacity
            )));
        }
        for t in &r.slots {
            t.check()?;
        }
        b.slots = r.slots;
        b.next = r.next;
        Ok(b)
    }
}

impl<S> UniformReplay<S> {
    /// A buffer of `capacity >= 1` transitions replayed in batches of
    /// `batch_size >= 1`.
    pub fn new(capacity: usize, batch_size: usize) -> Result<Self> {
        rl_core::params::nonzero("replay capacity", capacity)?;
        if batch_size == 0 {
            return Err(ReplayError::EmptyBatch);
        }
        Ok(UniformReplay {
            capacity,
            batch_size,
            slots: Vec::new(),
            next: 0,
        })
    }

    /// Stores `t`, overwriting the oldest transition when full, and returns
    /// its slot.
    pub fn push(&mut self, t: StoredTransition<S>) -> Result<usize> {
        t.check()?;
        let slot = self.next;
        if self.slots.len() < self.capacity {
            self.slots.push(t);
        } else {
            self.slots[slot] = t;
        }
        self.next = (slot + 1) % self.capacity;
        Ok(slot)
    }

    /// Number of stored transitions.
    pub fn len(&self) -> usize {
        self.slots.len()
    }

    /// `true` when nothing is stored.
    pub fn is_empty(&self) -> bool {
        self.slots.is_empty()
    }

    /// Maximum number of stored transitions.
    pub fn capacity(&self) -> usize {
        self.capacity
    }

    /// Transitions per replay batch.
    pub fn batch_size(&self) -> usize {
        self.batch_size
    }

    /// The transition in `slot`, if any.
    pub fn get(&self, slot: usize) -> Option<&StoredTransition<S>> {
        self.slots.get(slot)
    }

    /// Writes `batch` slots drawn uniformly with replacement into `out`.
    /// A batch of 0 or larger than [`len`](Self::len) is an error.
    pub fn sample_into<R: Rng + ?Sized>(
        &self,
        batch: usize,
        rng: &mut R,
        out: &mut Vec<usize>,
    ) -> Result<()> {
        if batch == 0 {
            return Err(ReplayError::EmptyBatch);
        }
        if batch > self.slots.len() {
            return Err(ReplayError::BatchTooLarge {
                batch,
                len: self.slots.len(),
            });
        }
        out.clear();
        out.extend((0..batch).map(|_| rng.random_range(0..self.slots.len())));
        Ok(())
    }
}

impl<S> Replay<S> for UniformReplay<S> {
    fn observe(&mut self, transition: StoredTransition<S>, _td_error: f64) -> Result<()> {
        self.push(transition).map(|_| ())
    }

    fn end_episode(&mut self) -> Result<()> {
        Ok(())
    }

    /// Replays `budget` transitions in batches of `batch_size` (the last
    /// batch, and every batch while the buffer holds fewer than
    /// `batch_size` transitions, is smaller). An empty buffer replays
    /// nothing.
    fn replay(
        &mut self,
        q: &mut LinearQ,
        learner: &QLearning,
        budget: ReplayBudget,
        rng: &mut RlRng,
    ) -> Result<ReplayReport> {
        let mut remaining = budget.limit().ok_or(ReplayError::UnboundedBudget {
            strategy: "uniform replay",
        })?;
        let mut report = ReplayReport::default();
        let mut batch = Vec::with_capacity(self.batch_size);
        while remaining > 0 && !self.slots.is_empty() {
            let b = remaining.min(self.batch_size).min(self.slots.len());
            self.sample_into(b, rng, &mut batch)?;
            for &slot in &batch {
                report.add(learner.update_weighted(q, &self.slots[slot].experience(), 1.0)?);
            }
            remaining -= b;
        }
        Ok(report)
    }
}
