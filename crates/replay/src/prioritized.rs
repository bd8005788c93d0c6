//! Proportional prioritized experience replay (Schaul et al. 2016), the
//! "prioritized experience replay (proportional)" baseline of Fig. 4.4/4.7.
//!
//! - priority of a slot: `p = (|delta| + eps)^alpha` (Schaul eq. 1 with the
//!   proportional variant `p = |delta| + eps`); the thesis uses alpha = 1;
//! - sampling probability `P(i) = p_i / sum_k p_k`, read from a [`SumTree`];
//! - stratified sampling: the total is split into `batch` equal segments and
//!   one value is drawn uniformly in each (Schaul appendix B.2.1), which
//!   lowers the variance of the batch's composition;
//! - importance weights `w_i = (N P(i))^-beta / max_j w_j`; the maximum is
//!   attained by the smallest priority, read from a [`MinTree`], so
//!   `w_i = (p_i / p_min)^-beta`, which lies in (0, 1];
//! - a new transition enters at the largest priority seen so far, so it is
//!   replayed at least once soon (Schaul Alg. 1 line 6);
//! - every write to a slot bumps its generation; a priority update carries
//!   the generation seen at sampling time and is dropped if the slot was
//!   overwritten in between (otherwise a stale |delta| would be attached to
//!   a different transition).

use crate::budget::{Replay, ReplayBudget, ReplayReport};
use crate::error::{ReplayError, Result};
use crate::sum_tree::{MinTree, SumTree};
use crate::transition::StoredTransition;
use rand::{Rng, RngExt};
use rl_core::LinearQ;
use rl_core::ParamError;
use rl_core::learner::QLearning;
use rl_core::seed::RlRng;
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

/// Checked hyperparameters of [`PrioritizedReplay`].
///
/// ```
/// use replay::PrioritizedParams;
/// let p = PrioritizedParams::new(1000)?.alpha(0.6)?.beta(0.4)?;
/// assert_eq!(p.get_alpha(), 0.6);
/// assert!(PrioritizedParams::new(1000)?.alpha(-1.0).is_err());
/// assert!(PrioritizedParams::new(0).is_err());
/// # Ok::<(), replay::ReplayError>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PrioritizedParams {
    capacity: usize,
    batch_size: usize,
    alpha: f64,
    beta: f64,
    eps: f64,
}

impl PrioritizedParams {
    /// The thesis's prioritization exponent (section 4.4.1: "set to 1").
    pub const THESIS_ALPHA: f64 = 1.0;
    /// Default importance-sampling exponent. The thesis does not give beta;
    /// 0.4 is Schaul et al.'s beta_0 for the proportional variant (they
    /// anneal it to 1; call [`PrioritizedReplay::set_beta`] to anneal).
    pub const DEFAULT_BETA: f64 = 0.4;
    /// Default priority offset: keeps transitions with zero TD error
    /// sampleable and `p_min > 0`, so weights stay finite.
    pub const DEFAULT_EPS: f64 = 1e-6;
    /// Default batch size (Schaul et al.'s 32).
    pub const DEFAULT_BATCH: usize = 32;

    /// `capacity >= 1` slots; alpha 1, beta 0.4, eps 1e-6, batch 32.
    pub fn new(capacity: usize) -> Result<Self> {
        rl_core::params::nonzero("replay capacity", capacity)?;
        Ok(PrioritizedParams {
            capacity,
            batch_size: Self::DEFAULT_BATCH,
            alpha: Self::THESIS_ALPHA,
            beta: Self::DEFAULT_BETA,
            eps: Self::DEFAULT_EPS,
        })
    }

    /// Prioritization exponent alpha, finite and `>= 0` (0 is uniform).
    pub fn alpha(mut self, alpha: f64) -> Result<Self> {
        self.alpha = check_range("priority exponent alpha", "[0, inf)", alpha, |a| a >= 0.0)?;
        Ok(self)
    }

    /// Importance-sampling exponent beta in [0, 1] (0: no correction).
    pub fn beta(mut self, beta: f64) -> Result<Self> {
        self.beta = check_beta(beta)?;
        Ok(self)
    }

    /// Priority offset eps, finite and `> 0`.
    pub fn eps(mut self, eps: f64) -> Result<Self> {
        self.eps = check_range("priority offset eps", "(0, inf)", eps, |e| e > 0.0)?;
        Ok(self)
    }

    /// Transitions per replay batch, `>= 1`.
    pub fn batch_size(mut self, batch: usize) -> Result<Self> {
        if batch == 0 {
            return Err(ReplayError::EmptyBatch);
        }
        self.batch_size = batch;
        Ok(self)
    }

    /// The capacity.
    pub fn get_capacity(&self) -> usize {
        self.capacity
    }
    /// The batch size.
    pub fn get_batch_size(&self) -> usize {
        self.batch_size
    }
    /// The prioritization exponent.
    pub fn get_alpha(&self) -> f64 {
        self.alpha
    }
    /// The importance-sampling exponent.
    pub fn get_beta(&self) -> f64 {
        self.beta
    }
    /// The priority offset.
    pub fn get_eps(&self) -> f64 {
        self.eps
    }

    fn validate(self) -> Result<Self> {
        PrioritizedParams::new(self.capacity)?
            .batch_size(self.batch_size)?
            .alpha(self.alpha)?
            .beta(self.beta)?
            .eps(self.eps)
    }
}

fn check_range(
    name: &'static str,
    range: &'static str,
    v: f64,
    ok: impl Fn(f64) -> bool,
) -> Result<f64> {
    if !v.is_finite() {
        return Err(ParamError::NotFinite { name, value: v }.into());
    }
    if !ok(v) {
        return Err(ParamError::OutOfRange {
            name,
            range,
            value: v,
        }
        .into());
    }
    Ok(v)
}

fn check_beta(beta: f64) -> Result<f64> {
    check_range("importance exponent beta", "[0, 1]", beta, |b| {
        (0.0..=1.0).contains(&b)
    })
}

/// A sampled batch: slots, the generation of each slot when sampled, and
/// importance weights in (0, 1]. Reused across calls to avoid allocation.
///
/// ```
/// use replay::SampledBatch;
/// let b = SampledBatch::default();
/// assert!(b.is_empty());
/// ```
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SampledBatch {
    /// The sampled slots (a slot may appear more than once).
    pub slots: Vec<usize>,
    /// Generation of each slot at sampling time.
    pub generations: Vec<u64>,
    /// Importance-sampling weight of each sample, in (0, 1].
    pub weights: Vec<f64>,
}

impl SampledBatch {
    /// Number of samples.
    pub fn len(&self) -> usize {
        self.slots.len()
    }
    /// `true` when the batch holds no samples.
    pub fn is_empty(&self) -> bool {
        self.slots.is_empty()
    }
    fn clear(&mut self) {
        self.slots.clear();
        self.generations.clear();
        self.weights.clear();
    }
}

/// Proportional prioritized replay over a ring buffer.
///
/// ```
/// use replay::{PrioritizedParams, PrioritizedReplay, SampledBatch, StoredTransition};
/// use rl_core::EpisodeStatus;
/// use rl_core::features::ActiveFeatures;
/// use rl_core::seed::Seed;
///
/// let mut per = PrioritizedReplay::new(PrioritizedParams::new(8)?)?;
/// let x = ActiveFeatures::from_indices(1, [0])?;
/// for r in [0.0, 1.0, 2.0] {
///     per.push(StoredTransition::new((), x.clone(), 0, r, (), x.clone(), EpisodeStatus::Running)?)?;
/// }
/// let mut batch = SampledBatch::default();
/// per.sample_into(2, &mut Seed::root(0).rng(), &mut batch)?;
/// assert!(batch.weights.iter().all(|&w| w > 0.0 && w <= 1.0));
/// per.update_priorities(&batch, &[5.0, 0.0])?;
/// assert!(per.update_priorities(&batch, &[f64::NAN, 0.0]).is_err());
/// # Ok::<(), replay::ReplayError>(())
/// ```
#[derive(Debug, Clone)]
pub struct PrioritizedReplay<S = ()> {
    params: PrioritizedParams,
    slots: Vec<StoredTransition<S>>,
    generations: Vec<u64>,
    next: usize,
    sum: SumTree,
    min: MinTree,
    /// Largest `|delta| + eps` seen (before the exponent), the priority of
    /// new transitions.
    max_priority: f64,
}

impl<S> PrioritizedReplay<S> {
    /// An empty buffer.
    pub fn new(params: PrioritizedParams) -> Result<Self> {
        let params = params.validate()?;
        Ok(PrioritizedReplay {
            params,
            slots: Vec::new(),
            generations: Vec::new(),
            next: 0,
            sum: SumTree::new(params.capacity)?,
            min: MinTree::new(params.capacity)?,
            max_priority: 1.0,
        })
    }

    /// The hyperparameters.
    pub fn params(&self) -> &PrioritizedParams {
        &self.params
    }

    /// Sets beta (to anneal it towards 1 over training), in [0, 1].
    pub fn set_beta(&mut self, beta: f64) -> Result<()> {
        self.params.beta = check_beta(beta)?;
        Ok(())
    }

    /// Number of stored transitions.
    pub fn len(&self) -> usize {
        self.slots.len()
    }

    /// `true` when nothing is stored.
    pub fn is_empty(&self) -> bool {
        self.slots.is_empty()
    }

    /// The transition in `slot`, if any.
    pub fn get(&self, slot: usize) -> Option<&StoredTransition<S>> {
        self.slots.get(slot)
    }

    /// The sampling mass `p^alpha` of `slot` (0 if empty).
    pub fn priority(&self, slot: usize) -> f64 {
        self.sum.get(slot)
    }

    /// The generation of `slot`: how many times it has been written.
    pub fn generation(&self, slot: usize) -> Option<u64> {
        self.generations.get(slot).copied()
    }

    /// The sum of all sampling masses.
    pub fn total_priority(&self) -> f64 {
        self.sum.total()
    }

    /// `(|delta| + eps)^alpha`, checked to be finite.
    fn mass(&self, raw: f64) -> Result<f64> {
        let m = raw.powf(self.params.alpha);
        if m.is_finite() {
            Ok(m)
        } else {
            Err(ReplayError::InvalidPriority { value: raw })
        }
    }

    fn set_mass(&mut self, slot: usize, mass: f64) -> Result<()> {
        self.sum.set(slot, mass)?;
        self.min.set(slot, mass)
    }

    /// Stores `t` at the largest priority seen so far, overwriting the
    /// oldest slot when full, and returns its slot.
    pub fn push(&mut self, t: StoredTransition<S>) -> Result<usize> {
        t.check()?;
        let mass = self.mass(self.max_priority)?;
        let slot = self.next;
        if self.slots.len() < self.params.capacity {
            self.slots.push(t);
            self.generations.push(0);
        } else {
            self.slots[slot] = t;
            self.generations[slot] = self.generations[slot].wrapping_add(1);
        }
        self.set_mass(slot, mass)?;
        self.next = (slot + 1) % self.params.capacity;
        Ok(slot)
    }

    /// Draws a stratified batch of `batch` slots with their importance
    /// weights into `out`. A batch of 0 or larger than [`len`](Self::len)
    /// is an error.
    pub fn sample_into<R: Rng + ?Sized>(
        &self,
        batch: usize,
        rng: &mut R,
        out: &mut SampledBatch,
    ) -> Result<()> {
        if batch == 0 {
            return Err(ReplayError::EmptyBatch);
        }
        let n = self.slots.len();
        if batch > n {
            return Err(ReplayError::BatchTooLarge { batch, len: n });
        }
        out.clear();
        let total = self.sum.total();
        let p_min = self.min.min();
        let segment = total / batch as f64;
        let beta = self.params.beta;
        for k in 0..batch {
            // One uniform draw inside segment k of [0, total).
            let u = (k as f64 + rng.random::<f64>()) * segment;
            let slot = self.sum.find_prefix(u);
            let p = self.sum.get(slot);
            // (N P_i)^-beta / max_j (N P_j)^-beta = (p_i / p_min)^-beta:
            // N and the total cancel, and p_i >= p_min keeps it <= 1. The
            // floor keeps it > 0 should (p_i / p_min) overflow the exponent.
            let w = (p / p_min).powf(-beta).clamp(f64::MIN_POSITIVE, 1.0);
            out.slots.push(slot);
            out.generations.push(self.generations[slot]);
            out.weights.push(w);
        }
        Ok(())
    }

    /// Sets the priority of each sampled slot from its new TD error:
    /// `(|delta| + eps)^alpha`. Slots overwritten since they were sampled
    /// are skipped. All inputs are checked before any priority changes.
    /// Returns the number of priorities updated.
    pub fn update_priorities(&mut self, batch: &SampledBatch, td_errors: &[f64]) -> Result<usize> {
        if td_errors.len() != batch.len() {
            return Err(ReplayError::LengthMismatch {
                expected: batch.len(),
                actual: td_errors.len(),
            });
        }
        let mut masses = Vec::with_capacity(td_errors.len());
        for (&slot, &delta) in batch.slots.iter().zip(td_errors) {
            if !delta.is_finite() {
                return Err(ReplayError::InvalidPriority { value: delta });
            }
            if slot >= self.slots.len() {
                return Err(rl_core::RlError::from(rl_core::DimensionError {
                    what: "sampled slot (must be below len)",
                    expected: self.slots.len(),
                    actual: slot,
                })
                .into());
            }
            let raw = delta.abs() + self.params.eps;
            masses.push((raw, self.mass(raw)?));
        }
        let mut updated = 0;
        for (k, (raw, mass)) in masses.into_iter().enumerate() {
            let slot = batch.slots[k];
            if self.generations[slot] != batch.generations[k] {
                continue; // overwritten since sampling: the |delta| is not its own
            }
            self.set_mass(slot, mass)?;
            self.max_priority = self.max_priority.max(raw);
            updated += 1;
        }
        Ok(updated)
    }
}

impl<S> Replay<S> for PrioritizedReplay<S> {
    fn observe(&mut self, transition: StoredTransition<S>, _td_error: f64) -> Result<()> {
        self.push(transition).map(|_| ())
    }

    fn end_episode(&mut self) -> Result<()> {
        Ok(())
    }

    /// Replays `budget` transitions in stratified batches of `batch_size`
    /// (smaller while the buffer holds fewer). Each sampled transition gets
    /// the weighted update `alpha w delta` in sample order, and its priority
    /// becomes the |delta| computed just before its update.
    fn replay(
        &mut self,
        q: &mut LinearQ,
        learner: &QLearning,
        budget: ReplayBudget,
        rng: &mut RlRng,
    ) -> Result<ReplayReport> {
        let mut remaining = budget.limit().ok_or(ReplayError::UnboundedBudget {
            strategy: "prioritized replay",
        })?;
        let mut report = ReplayReport::default();
        let mut batch = SampledBatch::default();
        let mut tds = Vec::with_capacity(self.params.batch_size);
        while remaining > 0 && !self.slots.is_empty() {
            let b = remaining.min(self.params.batch_size).min(self.slots.len());
            self.sample_into(b, rng, &mut batch)?;
            tds.clear();
            for k in 0..b {
                let t = &self.slots[batch.slots[k]];
                let delta = learner.update_weighted(q, &t.experience(), batch.weights[k])?;
                report.add(delta);
                tds.push(delta);
            }
            self.update_priorities(&batch, &tds)?;
            remaining -= b;
        }
        Ok(report)
    }
}

/// The saved form: transitions, generations and the raw priorities; the
/// trees are rebuilt (and so re-derived from their leaves) on load.
#[derive(Serialize, Deserialize)]
#[serde(bound(deserialize = "S: DeserializeOwned", serialize = "S: Serialize"))]
struct RawPrioritized<S> {
    params: PrioritizedParams,
    slots: Vec<StoredTransition<S>>,
    generations: Vec<u64>,
    masses: Vec<f64>,
    next: usize,
    max_priority: f64,
}

impl<S: Serialize> Serialize for PrioritizedReplay<S> {
    fn serialize<Se: serde::Serializer>(&self, s: Se) -> std::result::Result<Se::Ok, Se::Error> {
        // A borrowed mirror of RawPrioritized, so saving does not clone.
        #[derive(Serialize)]
        struct Borrowed<'a, S: Serialize> {
            params: &'a PrioritizedParams,
            slots: &'a [StoredTransition<S>],
            generations: &'a [u64],
            masses: &'a [f64],
            next: usize,
            max_priority: f64,
        }
        Borrowed {
            params: &self.params,
            slots: &self.slots,
            generations: &self.generations,
            masses: &self.sum.leaves()[..self.slots.len()],
            next: self.next,
            max_priority: self.max_priority,
        }
        .serialize(s)
    }
}

impl<'de, S: DeserializeOwned> Deserialize<'de> for PrioritizedReplay<S> {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        let raw = RawPrioritized::<S>::deserialize(d)?;
        Self::from_raw(raw).map_err(serde::de::Error::custom)
    }
}

impl<S> PrioritizedReplay<S> {
    fn from_raw(r: RawPrioritized<S>) -> Result<Self> {
        // The sum and min trees are declared (capacity), not held, by the
        // file: two trees of 2 * next_power_of_two(capacity) f64 nodes.
        let nodes = (r.params.capacity as u64)
            .checked_next_power_of_two()
            .unwrap_or(u64::MAX)
            .saturating_mul(4 * std::mem::size_of::<f64>() as u64);
        rl_core::persist::claim_allocation("a prioritized buffer's priority trees", nodes)
            .map_err(|e| ReplayError::Corrupt(e.to_string()))?;
        let mut b = PrioritizedReplay::new(r.params)?;
        let n = r.slots.len();
        let cap = b.params.capacity;
        let corrupt = |what: &str| Err(ReplayError::Corrupt(format!("prioritized buffer: {what}")));
        if n > cap || r.generations.len() != n || r.masses.len() != n {
            return corrupt("lengths of slots, generations and priorities disagree");
        }
        if r.next >= cap || (n < cap && r.next != n) {
            return corrupt("write position inconsistent with the fill level");
        }
        if !(r.max_priority.is_finite() && r.max_priority > 0.0) {
            return corrupt("maximum priority not finite and positive");
        }
        for (i, (t, &m)) in r.slots.iter().zip(&r.masses).enumerate() {
            t.check()?;
            if !(m.is_finite() && m > 0.0) {
                return corrupt("a priority is not finite and positive");
            }
            b.set_mass(i, m)?;
        }
        b.slots = r.slots;
        b.generations = r.generations;
        b.next = r.next;
        b.max_priority = r.max_priority;
        Ok(b)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use rl_core::EpisodeStatus;
    use rl_core::features::ActiveFeatures;
    use rl_core::seed::Seed;

    fn t(r: f64) -> StoredTransition<()> {
        let x = ActiveFeatures::from_indices(2, [0]).unwrap();
        let x2 = ActiveFeatures::from_indices(2, [1]).unwrap();
        StoredTransition::new((), x, 0, r, (), x2, EpisodeStatus::Running).unwrap()
    }

    fn filled(n: usize, alpha: f64, deltas: &[f64]) -> PrioritizedReplay<()> {
        let mut per =
            PrioritizedReplay::new(PrioritizedParams::new(n).unwrap().alpha(alpha).unwrap())
                .unwrap();
        for _ in 0..n {
            per.push(t(0.0)).unwrap();
        }
        let batch = SampledBatch {
            slots: (0..n).collect(),
            generations: vec![0; n],
            weights: vec![1.0; n],
        };
        per.update_priorities(&batch, deltas).unwrap();
        per
    }

    /// Chi-square goodness of fit of the sampling frequencies to
    /// `p^alpha / sum`, at significance 0.001: with 7 degrees of freedom the
    /// critical value is 24.32. The stream is seeded, so the test is
    /// deterministic; the threshold says how unlucky a seed would have to be.
    #[test]
    fn sampling_frequencies_match_priorities() {
        let deltas = [0.5, 1.0, 2.0, 4.0, 0.1, 3.0, 0.0, 1.5];
        for alpha in [1.0, 0.5, 2.0] {
            let per = filled(8, alpha, &deltas);
            let masses: Vec<f64> = deltas.iter().map(|d| (d + 1e-6f64).powf(alpha)).collect();
            let total: f64 = masses.iter().sum();
            let mut counts = [0usize; 8];
            let mut rng = Seed::root(2016).child("chi2").rng();
            let mut batch = SampledBatch::default();
            let draws = 20_000;
            for _ in 0..draws {
                // Batch 1: stratification is then plain proportional sampling.
                per.sample_into(1, &mut rng, &mut batch).unwrap();
                counts[batch.slots[0]] += 1;
            }
            let chi2: f64 = masses
                .iter()
                .zip(counts)
                .filter(|(m, _)| **m / total * draws as f64 >= 5.0)
                .map(|(m, c)| {
                    let e = m / total * draws as f64;
                    (c as f64 - e).powi(2) / e
                })
                .sum();
            assert!(
                chi2 < 24.32,
                "alpha {alpha}: chi2 {chi2}, counts {counts:?}"
            );
            // The zero-TD slot has mass eps^alpha: rarely, if ever, drawn.
            let e6 = masses[6] / total * draws as f64;
            assert!(
                (counts[6] as f64) <= 5.0 + 5.0 * e6,
                "alpha {alpha}: {counts:?}"
            );
        }
    }

    #[test]
    fn stratified_batches_cover_every_segment() {
        // Equal priorities and batch == len: stratification draws every slot once.
        let per = filled(16, 1.0, &[1.0; 16]);
        let mut batch = SampledBatch::default();
        per.sample_into(16, &mut Seed::root(1).rng(), &mut batch)
            .unwrap();
        let mut slots = batch.slots.clone();
        slots.sort_unstable();
        assert_eq!(slots, (0..16).collect::<Vec<_>>());
        assert!(batch.weights.iter().all(|&w| w == 1.0));
    }

    #[test]
    fn new_transitions_enter_at_max_priority() {
        let mut per = filled(4, 1.0, &[0.5, 7.0, 1.0, 2.0]);
        per.push(t(1.0)).unwrap(); // overwrites slot 0
        assert_eq!(per.priority(0), 7.0 + 1e-6);
    }

    #[test]
    fn stale_priority_updates_are_dropped() {
        let mut per = filled(2, 1.0, &[1.0, 1.0]);
        let mut batch = SampledBatch::default();
        per.sample_into(2, &mut Seed::root(5).rng(), &mut batch)
            .unwrap();
        // Overwrite both slots after sampling.
        per.push(t(0.0)).unwrap();
        per.push(t(0.0)).unwrap();
        let before = (per.priority(0), per.priority(1));
        assert_eq!(per.update_priorities(&batch, &[100.0, 100.0]).unwrap(), 0);
        assert_eq!((per.priority(0), per.priority(1)), before);
    }

    #[test]
    fn bad_input_is_a_typed_error() {
        assert!(matches!(
            PrioritizedParams::new(0),
            Err(ReplayError::Param(_))
        ));
        let p = PrioritizedParams::new(4).unwrap();
        assert!(matches!(p.alpha(-0.1), Err(ReplayError::Param(_))));
        assert!(matches!(p.alpha(f64::NAN), Err(ReplayError::Param(_))));
        assert!(matches!(p.beta(1.5), Err(ReplayError::Param(_))));
        assert!(matches!(p.eps(0.0), Err(ReplayError::Param(_))));
        assert!(matches!(p.batch_size(0), Err(ReplayError::EmptyBatch)));
        let mut per = PrioritizedReplay::new(p).unwrap();
        let mut batch = SampledBatch::default();
        let mut rng = Seed::root(0).rng();
        assert!(matches!(
            per.sample_into(1, &mut rng, &mut batch),
            Err(ReplayError::BatchTooLarge { .. })
        ));
        per.push(t(0.0)).unwrap();
        assert!(matches!(
            per.sample_into(2, &mut rng, &mut batch),
            Err(ReplayError::BatchTooLarge { .. })
        ));
        per.sample_into(1, &mut rng, &mut batch).unwrap();
        assert!(matches!(
            per.update_priorities(&batch, &[f64::NAN]),
            Err(ReplayError::InvalidPriority { .. })
        ));
        assert!(matches!(
            per.update_priorities(&batch, &[1.0, 2.0]),
            Err(ReplayError::LengthMismatch { .. })
        ));
        let mut bad = t(0.0);
        bad.reward = f64::INFINITY;
        assert!(per.push(bad).is_err());
        assert!(matches!(per.set_beta(f64::NAN), Err(ReplayError::Param(_))));
        let mut q = LinearQ::zeros(1, 2).unwrap();
        let learner = QLearning::new(0.5, 0.9).unwrap();
        assert!(matches!(
            per.replay(&mut q, &learner, ReplayBudget::Exhaust, &mut rng),
            Err(ReplayError::UnboundedBudget { .. })
        ));
        // A huge exponent that overflows the priority is rejected, not stored as inf.
        let mut per =
            PrioritizedReplay::new(PrioritizedParams::new(2).unwrap().alpha(100.0).unwrap())
                .unwrap();
        per.push(t(0.0)).unwrap();
        per.sample_into(1, &mut rng, &mut batch).unwrap();
        assert!(matches!(
            per.update_priorities(&batch, &[1e10]),
            Err(ReplayError::InvalidPriority { .. })
        ));
    }

    proptest! {
        #[test]
        fn prop_weights_in_unit_interval(
            deltas in proptest::collection::vec(0.0f64..1e4, 1..40),
            alpha in 0.0f64..2.0,
            beta in 0.0f64..=1.0,
            batch in 1usize..40,
            seed in any::<u64>(),
        ) {
            let n = deltas.len();
            let mut per = filled(n, alpha, &deltas);
            per.set_beta(beta).unwrap();
            let batch = batch.min(n);
            let mut b = SampledBatch::default();
            per.sample_into(batch, &mut Seed::root(seed).rng(), &mut b).unwrap();
            for (&slot, &w) in b.slots.iter().zip(&b.weights) {
                prop_assert!(w > 0.0 && w <= 1.0, "weight {}", w);
                prop_assert!(per.priority(slot) > 0.0);
            }
        }

        #[test]
        fn prop_tree_total_tracks_priorities(
            ops in proptest::collection::vec((0.0f64..100.0, any::<bool>()), 1..200),
            seed in any::<u64>(),
        ) {
            let mut per = PrioritizedReplay::new(PrioritizedParams::new(16).unwrap()).unwrap();
            let mut rng = Seed::root(seed).rng();
            let mut b = SampledBatch::default();
            for (delta, push) in ops {
                if push || per.is_empty() {
                    per.push(t(delta)).unwrap();
                } else {
                    per.sample_into(1, &mut rng, &mut b).unwrap();
                    per.update_priorities(&b, &[delta]).unwrap();
                }
            }
            let sum: f64 = (0..per.len()).map(|i| per.priority(i)).sum();
            prop_assert!((per.total_priority() - sum).abs() <= 1e-9 * sum.max(1.0));
        }
    }
}
