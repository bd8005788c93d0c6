//! Virtual transition sequences (section 4.3.2, Algorithm 4): a prefix of
//! the latest trajectory Theta_b joined to the suffix of a successful
//! sequence Theta_t at a state both visited.
//!
//! **The join.** Eq. 4.4-4.6 write `Theta_v = [Theta_b^1; Theta_ts^2]` with
//! `Theta_b^1 = [S(x:c) pi(x:c) R(x:c)]` and `Theta_ts^2` starting at
//! `s_{c+1}` of Theta_t. Read literally, the last transition of
//! `Theta_b^1` takes Theta_b's action in `s_c`, whose successor is Theta_b's
//! `s_{c+1}`, not Theta_t's, so the result would not be a trajectory. We
//! keep the thesis's states and make the actions consistent: the virtual
//! sequence is Theta_b's transitions *up to* `s_c` (those that lead into
//! it), followed by Theta_t's transitions *from* `s_c` on. Every state of
//! `S(x:c)` comes from Theta_b and the high-|delta| tail from Theta_t, and
//! each transition's next state is the next transition's state.
//!
//! **Which intersection.** Among the states of Theta_b (its transitions'
//! start states, `S(x:y)`, so not the last next state) that Theta_t also
//! visited, the one latest in Theta_b is chosen: that maximises the length
//! of `Theta_b^1` (Alg. 4 line 10, "points that are furthest down
//! Theta_b"). If Theta_t visited that state more than once, we join at its
//! *latest* visit in Theta_t (the thesis is silent): the suffix is then the
//! shortest, loop-free way to the reward that Theta_t recorded from there.
//! An intersection at Theta_b's first state gives an empty prefix; the
//! virtual sequence is then a suffix of Theta_t, which we keep, as Alg. 4
//! does.

use crate::error::{ReplayError, Result};
use crate::library::SequenceLibrary;
use crate::sequence::{Sequence, check_feature_chain};
use crate::transition::StoredTransition;
use rl_core::ParamError;
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use std::collections::{HashMap, VecDeque};
use std::hash::{BuildHasherDefault, Hash, Hasher};
use std::sync::Arc;

/// Finds the intersection point of two state trajectories (Alg. 4 lines
/// 6-10).
///
/// [`intersect`](Self::intersect) returns `(i_b, i_t)`: the state of
/// `b[i_b]` matches the state of `t[i_t]`, `i_b` is the largest index of
/// `b` whose state matches any state of `t`, and `i_t` the latest match in
/// `t` for it; `None` when the trajectories do not meet.
/// [`intersect_all`](Self::intersect_all) does the same for many `t`
/// against one `b` (Alg. 4's loop over the library), which the hashing
/// matchers do with one index of `b`.
pub trait Intersect<S> {
    /// See the trait documentation.
    fn intersect(
        &self,
        b: &[StoredTransition<S>],
        t: &[StoredTransition<S>],
    ) -> Option<(usize, usize)>;

    /// [`intersect`](Self::intersect) of `b` with every sequence of `ts`,
    /// written into `out` (cleared first), one entry per sequence.
    fn intersect_all<'a>(
        &self,
        b: &[StoredTransition<S>],
        ts: impl Iterator<Item = &'a [StoredTransition<S>]>,
        out: &mut Vec<Option<(usize, usize)>>,
    ) where
        S: 'a,
    {
        out.clear();
        out.extend(ts.map(|t| self.intersect(b, t)));
    }
}

/// A fast non-cryptographic hasher (the Fx multiply-rotate scheme) for the
/// intersection maps: states come from the agent's own world, so HashDoS
/// resistance buys nothing, and SipHash was most of Alg. 4's cost.
#[derive(Default, Clone, Copy)]
struct FxHasher(u64);

impl FxHasher {
    #[inline]
    fn add(&mut self, word: u64) {
        self.0 = (self.0.rotate_left(5) ^ word).wrapping_mul(0x517c_c1b7_2722_0a95);
    }
}

impl Hasher for FxHasher {
    #[inline]
    fn write(&mut self, bytes: &[u8]) {
        let mut chunks = bytes.chunks_exact(8);
        for c in &mut chunks {
            let mut w = [0u8; 8];
            w.copy_from_slice(c);
            self.add(u64::from_le_bytes(w));
        }
        let rest = chunks.remainder();
        if !rest.is_empty() {
            let mut w = [0u8; 8];
            w[..rest.len()].copy_from_slice(rest);
            self.add(u64::from_le_bytes(w));
        }
    }
    #[inline]
    fn write_u64(&mut self, i: u64) {
        self.add(i);
    }
    #[inline]
    fn write_usize(&mut self, i: usize) {
        self.add(i as u64);
    }
    #[inline]
    fn write_u32(&mut self, i: u32) {
        self.add(u64::from(i));
    }
    #[inline]
    fn finish(&self) -> u64 {
        // Fold the well-mixed high bits into the low ones the table indexes.
        self.0 ^ (self.0 >> 29)
    }
}

type FastMap<K, V> = HashMap<K, V, BuildHasherDefault<FxHasher>>;

/// Index `b` by key (latest index wins), then scan each `t`: the largest
/// `i_b` over `t`'s matches, and for it the latest `i_t`.
fn hashed_intersections<'a, S: 'a, Q: Eq + Hash + ?Sized>(
    b: &[StoredTransition<S>],
    ts: impl Iterator<Item = &'a [StoredTransition<S>]>,
    key: impl Fn(&StoredTransition<S>) -> &Q,
    out: &mut Vec<Option<(usize, usize)>>,
) {
    out.clear();
    let mut latest: FastMap<&Q, usize> =
        FastMap::with_capacity_and_hasher(b.len(), Default::default());
    for (i, tr) in b.iter().enumerate() {
        latest.insert(key(tr), i);
    }
    for t in ts {
        let mut best: Option<(usize, usize)> = None;
        for (j, tr) in t.iter().enumerate() {
            if let Some(&i) = latest.get(key(tr)) {
                // j only grows, so `>=` keeps the latest i_t for the best i_b.
                if best.is_none_or(|(bi, _)| i >= bi) {
                    best = Some((i, j));
                }
            }
        }
        out.push(best);
    }
}

/// Exact intersections of raw states (tabular worlds), O(|b| + |t|) with a
/// hash map.
///
/// ```
/// use replay::{ExactState, Intersect, StoredTransition};
/// use rl_core::EpisodeStatus;
/// use rl_core::features::{FeatureMap, Tabular};
/// let f = Tabular::new(10)?;
/// let path = |states: &[usize]| -> Vec<StoredTransition<usize>> {
///     states.windows(2).map(|w| StoredTransition::new(w[0], f.features(&w[0]).unwrap(), 0, 0.0, w[1], f.features(&w[1]).unwrap(), EpisodeStatus::Running).unwrap()).collect()
/// };
/// let b = path(&[0, 1, 2, 3, 4]);
/// let t = path(&[7, 2, 8, 1, 9]);
/// // States 1 and 2 are shared; 2 is further down b (index 2); t visits it at index 1.
/// assert_eq!(ExactState.intersect(&b, &t), Some((2, 1)));
/// # Ok::<(), replay::ReplayError>(())
/// ```
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct ExactState;

impl<S: Eq + Hash> Intersect<S> for ExactState {
    fn intersect(
        &self,
        b: &[StoredTransition<S>],
        t: &[StoredTransition<S>],
    ) -> Option<(usize, usize)> {
        let mut out = Vec::with_capacity(1);
        self.intersect_all(b, std::iter::once(t), &mut out);
        out[0]
    }

    fn intersect_all<'a>(
        &self,
        b: &[StoredTransition<S>],
        ts: impl Iterator<Item = &'a [StoredTransition<S>]>,
        out: &mut Vec<Option<(usize, usize)>>,
    ) where
        S: 'a,
    {
        hashed_intersections(b, ts, |tr| &tr.state, out);
    }
}

/// Exact intersections of tabular states `0..n_states` through a dense
/// index instead of a hash map: the same answers as [`ExactState`] for
/// `usize` states, several times faster for the thesis's grid worlds
/// (Alg. 4 does `l * m_t` lookups per episode). States `>= n_states` never
/// match.
///
/// ```
/// use replay::{ExactState, Intersect, StoredTransition, TabularState};
/// use rl_core::EpisodeStatus;
/// use rl_core::features::{FeatureMap, Tabular};
/// let f = Tabular::new(10)?;
/// let path = |states: &[usize]| -> Vec<StoredTransition<usize>> {
///     states.windows(2).map(|w| StoredTransition::new(w[0], f.features(&w[0]).unwrap(), 0, 0.0, w[1], f.features(&w[1]).unwrap(), EpisodeStatus::Running).unwrap()).collect()
/// };
/// let (b, t) = (path(&[0, 1, 2, 3, 4]), path(&[7, 2, 8, 1, 9]));
/// assert_eq!(TabularState::new(10)?.intersect(&b, &t), ExactState.intersect(&b, &t));
/// assert!(TabularState::new(0).is_err());
/// # Ok::<(), replay::ReplayError>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(try_from = "usize", into = "usize")]
pub struct TabularState {
    n_states: usize,
}

impl TabularState {
    /// The most states a matcher takes: each intersection builds a table
    /// of `n_states` entries (8 bytes each), so 2^24 states cost 128 MiB per
    /// call. Larger state spaces should intersect with [`ExactState`].
    pub const MAX_STATES: usize = 1 << 24;

    /// A matcher for states `0..n_states`, `1 <= n_states <=`
    /// [`Self::MAX_STATES`].
    pub fn new(n_states: usize) -> Result<Self> {
        rl_core::params::nonzero("n_states", n_states)?;
        if n_states > Self::MAX_STATES {
            return Err(rl_core::ParamError::OutOfRange {
                name: "n_states of a tabular matcher",
                range: "[1, 2^24]",
                value: n_states as f64,
            }
            .into());
        }
        Ok(TabularState { n_states })
    }
}

impl TryFrom<usize> for TabularState {
    type Error = ReplayError;
    fn try_from(n: usize) -> Result<Self> {
        let t = TabularState::new(n)?;
        // Each intersection allocates a table of n entries: claim it once
        // while loading, so a declared size is checked against the budget.
        rl_core::persist::claim_allocation(
            "a tabular matcher's state table",
            (n as u64).saturating_mul(std::mem::size_of::<usize>() as u64),
        )
        .map_err(|e| ReplayError::Corrupt(e.to_string()))?;
        Ok(t)
    }
}

impl From<TabularState> for usize {
    fn from(t: TabularState) -> usize {
        t.n_states
    }
}

impl Intersect<usize> for TabularState {
    fn intersect(
        &self,
        b: &[StoredTransition<usize>],
        t: &[StoredTransition<usize>],
    ) -> Option<(usize, usize)> {
        let mut out = Vec::with_capacity(1);
        self.intersect_all(b, std::iter::once(t), &mut out);
        out[0]
    }

    fn intersect_all<'a>(
        &self,
        b: &[StoredTransition<usize>],
        ts: impl Iterator<Item = &'a [StoredTransition<usize>]>,
        out: &mut Vec<Option<(usize, usize)>>,
    ) {
        out.clear();
        // latest[s] = 1 + the latest index of s in b (0: absent).
        let mut latest = vec![0usize; self.n_states];
        for (i, tr) in b.iter().enumerate() {
            if let Some(slot) = latest.get_mut(tr.state) {
                *slot = i + 1;
            }
        }
        for t in ts {
            let mut best: Option<(usize, usize)> = None;
            for (j, tr) in t.iter().enumerate() {
                if let Some(&k) = latest.get(tr.state)
                    && k > 0
                    && best.is_none_or(|(bi, _)| k > bi)
                {
                    best = Some((k - 1, j));
                }
            }
            out.push(best);
        }
    }
}

/// Intersections of active feature sets: two states meet when they
/// activate the same features (same tile / bin). A soft intersection for
/// linear function approximation at the resolution of the features, and
/// the matcher for `S = ()`.
///
/// ```
/// use replay::{Intersect, SameFeatures, StoredTransition};
/// use rl_core::EpisodeStatus;
/// use rl_core::features::ActiveFeatures;
/// let tr = |i: usize, j: usize| StoredTransition::new((), ActiveFeatures::from_indices(9, [i]).unwrap(), 0, 0.0, (), ActiveFeatures::from_indices(9, [j]).unwrap(), EpisodeStatus::Running).unwrap();
/// let b = vec![tr(0, 1), tr(1, 2)];
/// let t = vec![tr(5, 1), tr(1, 6)];
/// assert_eq!(SameFeatures.intersect(&b, &t), Some((1, 1)));
/// ```
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct SameFeatures;

impl<S> Intersect<S> for SameFeatures {
    fn intersect(
        &self,
        b: &[StoredTransition<S>],
        t: &[StoredTransition<S>],
    ) -> Option<(usize, usize)> {
        let mut out = Vec::with_capacity(1);
        self.intersect_all(b, std::iter::once(t), &mut out);
        out[0]
    }

    fn intersect_all<'a>(
        &self,
        b: &[StoredTransition<S>],
        ts: impl Iterator<Item = &'a [StoredTransition<S>]>,
        out: &mut Vec<Option<(usize, usize)>>,
    ) where
        S: 'a,
    {
        hashed_intersections(b, ts, |tr| tr.x.indices(), out);
    }
}

/// Soft intersections of continuous states (section 4.4's future work):
/// two states meet when every component differs by at most `tolerance`
/// (max-norm). O(|b| |t|) in the worst case. The join of a soft virtual
/// sequence is approximate: the prefix's last next state is within the
/// tolerance of the suffix's first state, not equal to it.
///
/// ```
/// use replay::{Intersect, StoredTransition, WithinTolerance};
/// use rl_core::EpisodeStatus;
/// use rl_core::features::ActiveFeatures;
/// let tr = |s: f64| StoredTransition::new(vec![s], ActiveFeatures::from_indices(1, [0]).unwrap(), 0, 0.0, vec![s + 1.0], ActiveFeatures::from_indices(1, [0]).unwrap(), EpisodeStatus::Running).unwrap();
/// let b = vec![tr(0.0), tr(1.0), tr(2.0)];
/// let t = vec![tr(5.0), tr(1.05), tr(3.0)];
/// assert_eq!(WithinTolerance::new(0.1)?.intersect(&b, &t), Some((1, 1)));
/// assert_eq!(WithinTolerance::new(0.01)?.intersect(&b, &t), None);
/// # Ok::<(), replay::ReplayError>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "f64", into = "f64")]
pub struct WithinTolerance {
    tolerance: f64,
}

impl WithinTolerance {
    /// A matcher with a finite `tolerance >= 0` (0 is exact equality).
    pub fn new(tolerance: f64) -> Result<Self> {
        if !(tolerance.is_finite() && tolerance >= 0.0) {
            return Err(ParamError::OutOfRange {
                name: "intersection tolerance",
                range: "[0, inf)",
                value: tolerance,
            }
            .into());
        }
        Ok(WithinTolerance { tolerance })
    }

    /// The tolerance.
    pub fn tolerance(&self) -> f64 {
        self.tolerance
    }
}

impl TryFrom<f64> for WithinTolerance {
    type Error = ReplayError;
    fn try_from(v: f64) -> Result<Self> {
        WithinTolerance::new(v)
    }
}

impl From<WithinTolerance> for f64 {
    fn from(w: WithinTolerance) -> f64 {
        w.tolerance
    }
}

impl<S: AsRef<[f64]>> Intersect<S> for WithinTolerance {
    fn intersect(
        &self,
        b: &[StoredTransition<S>],
        t: &[StoredTransition<S>],
    ) -> Option<(usize, usize)> {
        let close = |p: &S, q: &S| {
            let (p, q) = (p.as_ref(), q.as_ref());
            p.len() == q.len()
                && p.iter()
                    .zip(q)
                    .all(|(a, c)| (a - c).abs() <= self.tolerance)
        };
        b.iter().enumerate().rev().find_map(|(i, tb)| {
            t.iter()
                .enumerate()
                .rev()
                .find(|(_, tt)| close(&tb.state, &tt.state))
                .map(|(j, _)| (i, j))
        })
    }
}

/// A virtual transition sequence Theta_v (eq. 4.6): Theta_b's transitions
/// before the intersection state, then Theta_t's from it on. Both parts
/// share their source data (no copy).
///
/// ```
/// use replay::{ExactState, Sequence, StoredTransition, VirtualSequence};
/// use rl_core::EpisodeStatus;
/// use rl_core::features::{FeatureMap, Tabular};
/// use std::sync::Arc;
/// let f = Tabular::new(10)?;
/// let path = |states: &[usize]| -> Vec<StoredTransition<usize>> {
///     states.windows(2).map(|w| StoredTransition::new(w[0], f.features(&w[0]).unwrap(), 0, 0.0, w[1], f.features(&w[1]).unwrap(), EpisodeStatus::Running).unwrap()).collect()
/// };
/// let b: Arc<[_]> = path(&[0, 1, 2, 3]).into();
/// let t = Sequence::new(path(&[7, 2, 9]), vec![1.0, 100.0])?;
/// let v = VirtualSequence::build(&b, &t, &ExactState).unwrap();
/// let states: Vec<usize> = v.iter().map(|tr| tr.state).collect();
/// assert_eq!(states, vec![0, 1, 2]); // 0 -> 1 from Theta_b, then 2 -> 9 from Theta_t
/// assert_eq!(v.prefix_len(), 2);
/// assert!(v.is_state_chain());
/// # Ok::<(), replay::ReplayError>(())
/// ```
#[derive(Debug, Clone)]
pub struct VirtualSequence<S = ()> {
    prefix: Arc<[StoredTransition<S>]>,
    prefix_end: usize,
    suffix: Arc<[StoredTransition<S>]>,
    suffix_start: usize,
}

impl<S> VirtualSequence<S> {
    /// Joins `theta_b` and `theta_t` at the intersection `matcher` finds
    /// (Alg. 4 lines 5-11), or `None` if their state trajectories do not
    /// meet.
    pub fn build<M: Intersect<S> + ?Sized>(
        theta_b: &Arc<[StoredTransition<S>]>,
        theta_t: &Sequence<S>,
        matcher: &M,
    ) -> Option<Self> {
        let (i_b, i_t) = matcher.intersect(theta_b, theta_t.transitions())?;
        Some(VirtualSequence {
            prefix: Arc::clone(theta_b),
            prefix_end: i_b,
            suffix: Arc::clone(theta_t.shared()),
            suffix_start: i_t,
        })
    }

    /// The Theta_b part (transitions leading into the intersection state).
    pub fn prefix(&self) -> &[StoredTransition<S>] {
        &self.prefix[..self.prefix_end]
    }

    /// The Theta_t part (from the intersection state to the high reward).
    pub fn suffix(&self) -> &[StoredTransition<S>] {
        &self.suffix[self.suffix_start..]
    }

    /// Number of transitions in the Theta_b part.
    pub fn prefix_len(&self) -> usize {
        self.prefix_end
    }

    /// Number of transitions.
    pub fn len(&self) -> usize {
        self.prefix_end + self.suffix.len() - self.suffix_start
    }

    /// Always `false`: the suffix holds at least the intersection's
    /// transition.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The transitions, first to last.
    pub fn iter(&self) -> impl DoubleEndedIterator<Item = &StoredTransition<S>> {
        self.prefix().iter().chain(self.suffix())
    }

    /// `true` when each transition's next state equals the next
    /// transition's state (always so for exact intersections).
    pub fn is_state_chain(&self) -> bool
    where
        S: PartialEq,
    {
        let v: Vec<&StoredTransition<S>> = self.iter().collect();
        v.windows(2).all(|w| w[0].next_state == w[1].state)
    }
}

impl<S: PartialEq> PartialEq for VirtualSequence<S> {
    fn eq(&self, other: &Self) -> bool {
        self.prefix_len() == other.prefix_len() && self.iter().eq(other.iter())
    }
}

impl<S: Serialize> Serialize for VirtualSequence<S> {
    fn serialize<Se: serde::Serializer>(&self, s: Se) -> std::result::Result<Se::Ok, Se::Error> {
        #[derive(Serialize)]
        struct Borrowed<'a, S: Serialize> {
            prefix: &'a [StoredTransition<S>],
            suffix: &'a [StoredTransition<S>],
        }
        Borrowed {
            prefix: self.prefix(),
            suffix: self.suffix(),
        }
        .serialize(s)
    }
}

impl<'de, S: DeserializeOwned> Deserialize<'de> for VirtualSequence<S> {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        #[derive(Deserialize)]
        #[serde(bound(deserialize = "S: DeserializeOwned"))]
        struct Raw<S> {
            prefix: Vec<StoredTransition<S>>,
            suffix: Vec<StoredTransition<S>>,
        }
        let r = Raw::<S>::deserialize(d)?;
        let check = || -> Result<()> {
            if r.suffix.is_empty() {
                return Err(ReplayError::InvalidSequence(
                    "virtual sequence with an empty suffix",
                ));
            }
            for t in r.prefix.iter().chain(&r.suffix) {
                t.check()?;
            }
            check_feature_chain(&r.prefix)?;
            check_feature_chain(&r.suffix)
        };
        check().map_err(serde::de::Error::custom)?;
        let prefix_end = r.prefix.len();
        Ok(VirtualSequence {
            prefix: r.prefix.into(),
            prefix_end,
            suffix: r.suffix.into(),
            suffix_start: 0,
        })
    }
}

/// The library L_v of virtual sequences: at most `n_v`, oldest first.
///
/// Alg. 4 line 12 appends (`L_v = L_v ∪ {Theta_v}`) and section 4.3.2 caps
/// its size at `n_v`; the thesis does not say what goes when it is full. We
/// drop the oldest, as Alg. 3 does for L, so L_v holds the `n_v` latest.
///
/// ```
/// use replay::VirtualLibrary;
/// let lv = VirtualLibrary::<usize>::new(50)?;
/// assert!(lv.is_empty());
/// assert!(VirtualLibrary::<usize>::new(0).is_err());
/// # Ok::<(), replay::ReplayError>(())
/// ```
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(bound(serialize = "S: Serialize"))]
pub struct VirtualLibrary<S = ()> {
    capacity: usize,
    sequences: VecDeque<VirtualSequence<S>>,
}

impl<'de, S: DeserializeOwned> Deserialize<'de> for VirtualLibrary<S> {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        #[derive(Deserialize)]
        #[serde(bound(deserialize = "S: DeserializeOwned"))]
        struct Raw<S> {
            capacity: usize,
            sequences: VecDeque<VirtualSequence<S>>,
        }
        let r = Raw::<S>::deserialize(d)?;
        let mut lv = VirtualLibrary::new(r.capacity).map_err(serde::de::Error::custom)?;
        if r.sequences.len() > r.capacity {
            return Err(serde::de::Error::custom(ReplayError::Corrupt(format!(
                "virtual library holds {} sequences, more than n_v = {}",
                r.sequences.len(),
                r.capacity
            ))));
        }
        lv.sequences = r.sequences;
        Ok(lv)
    }
}

impl<S> VirtualLibrary<S> {
    /// An empty library for at most `n_v >= 1` virtual sequences.
    pub fn new(n_v: usize) -> Result<Self> {
        rl_core::params::nonzero("virtual library size n_v", n_v)?;
        Ok(VirtualLibrary {
            capacity: n_v,
            // A hint only (n_v may be a declared, huge size): grows as needed.
            sequences: VecDeque::with_capacity(n_v.saturating_add(1).min(1024)),
        })
    }

    /// Appends `v`, dropping the oldest when more than `n_v` are held.
    pub fn push(&mut self, v: VirtualSequence<S>) {
        self.sequences.push_back(v);
        if self.sequences.len() > self.capacity {
            self.sequences.pop_front();
        }
    }

    /// Algorithm 4: for every sequence of `library` (oldest first), joins
    /// `theta_b` to it at the intersection that maximises the Theta_b
    /// prefix, and appends the result. Returns how many were built.
    pub fn construct<M: Intersect<S> + ?Sized>(
        &mut self,
        theta_b: &Arc<[StoredTransition<S>]>,
        library: &SequenceLibrary<S>,
        matcher: &M,
    ) -> usize {
        if theta_b.is_empty() {
            return 0;
        }
        let mut hits = Vec::with_capacity(library.len());
        matcher.intersect_all(theta_b, library.iter().map(|t| t.transitions()), &mut hits);
        let mut built = 0;
        for (theta_t, hit) in library.iter().zip(hits) {
            if let Some((i_b, i_t)) = hit {
                self.push(VirtualSequence {
                    prefix: Arc::clone(theta_b),
                    prefix_end: i_b,
                    suffix: Arc::clone(theta_t.shared()),
                    suffix_start: i_t,
                });
                built += 1;
            }
        }
        built
    }

    /// The virtual sequences, oldest first.
    pub fn iter(&self) -> impl DoubleEndedIterator<Item = &VirtualSequence<S>> + ExactSizeIterator {
        self.sequences.iter()
    }

    /// Number held.
    pub fn len(&self) -> usize {
        self.sequences.len()
    }

    /// `true` when none is held.
    pub fn is_empty(&self) -> bool {
        self.sequences.is_empty()
    }

    /// The maximum number `n_v`.
    pub fn capacity(&self) -> usize {
        self.capacity
    }
}
