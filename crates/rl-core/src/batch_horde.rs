//! A batched Horde: many Q(lambda) tasks that share one eligibility-trace
//! list, with the weights of all tasks interleaved so that every per-step
//! loop runs over the tasks contiguously.
//!
//! [`Horde`](crate::horde::Horde) gives every task its own
//! [`QLambda`](crate::learner::QLambda), hence its own sparse traces, and one
//! behaviour step walks every task's trace list (about 80 entries in ch. 3's
//! setting) once per task. Yet in Q(lambda) (eq. 2.5-2.8) a task's traces
//! depend on the task only through *when they are cleared*:
//!
//! - the replacing trace (the `e` of eq. 2.7) sets `e[a][i] = 1` for the
//!   behaviour's action `a` and the active features `i` of `s`: the same for
//!   every task;
//! - eq. 2.8 multiplies every entry by `gamma lambda`, and an entry is dropped
//!   once it falls below the trace threshold: with shared hyperparameters, a
//!   function of the number of steps since the entry was last set, the same
//!   for every task;
//! - only the clearing is per task: Watkins's cut (the behaviour's action is
//!   not greedy for the task in `s`; ties count as greedy), applied before
//!   this step's replacement, and the end of the task's episode (its goal was
//!   reached, or the behaviour episode is over), applied after eq. 2.7.
//!
//! So a [`BatchHorde`] keeps one shared list of `(weight, trace, step at
//! which it was last set to 1)`, decayed eagerly by repeated multiplication
//! exactly as [`SparseTraces`] does, and per task a *cut*: the first step
//! whose entries count for the task. An entry contributes to task `k` iff it
//! was last set at or after `cut[k]`. By induction over the steps, the
//! entries that contribute to task `k` are exactly the traces a `Horde`
//! demon would hold, with the same values bit for bit: an entry set after
//! the task's last clear has been multiplied by `gamma lambda` the same
//! number of times in both lists, and so has been dropped at the same step
//! in both. A Watkins cut at step `t` sets `cut[k] = t` (this step's
//! replacements count), the end of the task's episode sets `cut[k] = t + 1`,
//! and a new task or [`reset_episode`](BatchHorde::reset_episode) starts at
//! the next step. Cuts only grow, so an entry older than every task's cut
//! can never count again and is dropped.
//!
//! The weights are laid out with the tasks as the fastest axis,
//! `w[(feature * num_actions + action) * capacity + k]`, so `Q_k(s, a)` for
//! every task (eq. 2.5), `max_a' Q_k(s', a')` for every task (eq. 2.6) and
//! the weight update `w[j][k] += alpha delta_k e_j` (eq. 2.7) are loops over
//! contiguous `k` that the compiler vectorises: the trace list is walked once
//! per step instead of once per task.
//!
//! Every value is computed with the operations `Horde` performs, in the same
//! order (the sums of eq. 2.9 in feature order from the same start value,
//! the same maxima, the same products), so the two agree bit for bit: same
//! TD errors, same weights (`tests/batch_horde.rs` checks it on random
//! streams). The one place where sharing cannot follow a demon is an update
//! that fails (a non-finite reward or TD error): the demon keeps its traces
//! unchanged while the shared list moves on, so that task takes a private
//! copy of its share and follows it until its traces are next cleared or
//! expire, and then rejoins the shared list.
//!
//! In ch. 3's setting (204 features, 4 active, 9 actions) one step costs
//! about 70 ns per task at K = 100 against about 320 ns for `Horde`
//! (docs/performance.md). For a single task it is slower than `Horde`, and
//! tasks that need different hyperparameters need `Horde`.

use crate::env::{EpisodeStatus, Transition};
use crate::error::{DimensionError, ParamError, Result, RlError};
use crate::features::ActiveFeatures;
use crate::horde::BehaviourStep;
use crate::learner::{QLambdaParams, finite_td};
use crate::task::Task;
use crate::traces::SparseTraces;
use crate::value::{LinearQ, SMALL_ACTIONS};
use serde::{Deserialize, Serialize};

const ABSENT: u32 = u32::MAX;
/// Capacity (lane count) of the first weight allocation.
const MIN_CAPACITY: usize = 4;
/// At most one task in this many is updated one by one instead of through
/// a masked pass over the shared traces.
const FIXUP_RATIO: usize = 8;

/// The shared replacing traces: weight index, trace, and the step at which
/// the entry was last set to 1, in parallel lists, plus a position map for
/// O(1) replacement (the layout of [`SparseTraces`]).
#[derive(Debug, Clone)]
struct SharedTraces {
    index: Vec<u32>,
    value: Vec<f64>,
    set: Vec<u64>,
    /// Position in the lists of each weight's entry, or `ABSENT`.
    position: Vec<u32>,
    /// Scratch: list slots that expired in this step, ascending.
    expired: Vec<u32>,
    /// No entry was set before this step (a lower bound, kept by `replace`
    /// and `advance`).
    oldest: u64,
}

impl SharedTraces {
    fn new(len: usize) -> Self {
        SharedTraces {
            index: Vec::new(),
            value: Vec::new(),
            set: Vec::new(),
            position: vec![ABSENT; len],
            expired: Vec::new(),
            oldest: u64::MAX,
        }
    }

    fn len(&self) -> usize {
        self.index.len()
    }

    /// Sets the trace of weight `index` to 1, last set at `step`.
    #[inline]
    fn replace(&mut self, index: usize, step: u64) {
        let p = &mut self.position[index];
        if *p == ABSENT {
            *p = self.index.len() as u32;
            self.index.push(index as u32);
            self.value.push(1.0);
            self.set.push(step);
            self.oldest = self.oldest.min(step);
        } else {
            let p = *p as usize;
            self.value[p] = 1.0;
            self.set[p] = step;
        }
    }

    fn clear(&mut self) {
        for &i in &self.index {
            self.position[i as usize] = ABSENT;
        }
        self.index.clear();
        self.value.clear();
        self.set.clear();
    }

    /// Eq. 2.7 for every task at once: `w[j][k] += step[k] * e_j` for each
    /// entry `j` that counts for task `k` (`set_j >= cut[k]`).
    ///
    /// A task that must not move (`step[k] = -0.0`: its update failed or it
    /// follows private traces) and an entry that does not count for a task
    /// both add `-0.0 * e_j = -0.0`, the exact additive identity, so such
    /// weights keep their bits. Entries set at or after `all_from` (the
    /// largest cut of the tasks that do move) count for every task, which
    /// is the common case and needs no mask.
    #[inline]
    fn apply(&self, weights: &mut [f64], stride: usize, step: &[f64], cut: &[u64], all_from: u64) {
        let len = step.len();
        let cut = &cut[..len];
        if let ([s], [c]) = (step, cut) {
            // One task: a plain scalar walk, as `SparseTraces::apply`.
            for ((&i, &v), &set) in self.index.iter().zip(&self.value).zip(&self.set) {
                if set >= *c {
                    weights[i as usize * stride] += s * v;
                }
            }
            return;
        }
        for ((&i, &v), &set) in self.index.iter().zip(&self.value).zip(&self.set) {
            let row = &mut weights[i as usize * stride..][..len];
            if set >= all_from {
                for (w, &s) in row.iter_mut().zip(step) {
                    *w += s * v;
                }
            } else {
                for ((w, &s), &c) in row.iter_mut().zip(step).zip(cut) {
                    let s = if set >= c { s } else { -0.0 };
                    *w += s * v;
                }
            }
        }
    }

    /// Eq. 2.7 for one task: `w[j][k] += step * e_j` for the entries set
    /// at or after `cut`.
    fn apply_one(&self, weights: &mut [f64], stride: usize, k: usize, step: f64, cut: u64) {
        for ((&i, &v), &set) in self.index.iter().zip(&self.value).zip(&self.set) {
            if set >= cut {
                weights[i as usize * stride + k] += step * v;
            }
        }
    }

    /// Eq. 2.8: every trace is multiplied by `factor`; those that fall below
    /// `threshold` (the condition of [`SparseTraces::advance`]) or were last
    /// set before `min_cut` (they count for no task, now or later) are
    /// dropped, by swap-remove, highest slot first.
    #[inline]
    fn advance(&mut self, factor: f64, threshold: f64, min_cut: u64) {
        self.expired.clear();
        let mut oldest = u64::MAX;
        for (j, (v, &set)) in self.value.iter_mut().zip(&self.set).enumerate() {
            *v *= factor;
            if !(*v != 0.0 && *v >= threshold) || set < min_cut {
                self.expired.push(j as u32);
            } else {
                oldest = oldest.min(set);
            }
        }
        // Replacements only make entries newer, so this stays a lower bound.
        self.oldest = oldest;
        while let Some(j) = self.expired.pop() {
            let j = j as usize;
            self.position[self.index[j] as usize] = ABSENT;
            self.index.swap_remove(j);
            self.value.swap_remove(j);
            self.set.swap_remove(j);
            if let Some(&moved) = self.index.get(j) {
                self.position[moved as usize] = j as u32;
            }
        }
    }

    /// The traces of a task whose cut is `cut`, as private [`SparseTraces`]
    /// (`empty` is an empty list of the right shape).
    fn share_of(&self, cut: u64, empty: &SparseTraces) -> SparseTraces {
        let mut own = empty.clone();
        for ((&i, &v), &set) in self.index.iter().zip(&self.value).zip(&self.set) {
            if set >= cut {
                own.insert(i as usize, v);
            }
        }
        own
    }

    fn entries(&self) -> Vec<(u32, f64, u64)> {
        self.index
            .iter()
            .zip(&self.value)
            .zip(&self.set)
            .map(|((&i, &v), &s)| (i, v, s))
            .collect()
    }
}

impl PartialEq for SharedTraces {
    /// Equal when they hold the same entries (same bits), in any order.
    fn eq(&self, other: &Self) -> bool {
        self.position.len() == other.position.len()
            && self.len() == other.len()
            && self
                .entries()
                .into_iter()
                .all(|(i, v, s)| match other.position[i as usize] {
                    ABSENT => false,
                    p => {
                        let p = p as usize;
                        other.value[p].to_bits() == v.to_bits() && other.set[p] == s
                    }
                })
    }
}

/// Per-step buffers, kept to avoid allocating in `observe`.
#[derive(Clone, Default)]
struct Scratch {
    reward: Vec<f64>,
    status: Vec<EpisodeStatus>,
    /// `Q_k(s, a)` (eq. 2.9).
    q_sa: Vec<f64>,
    /// `max_b Q_k(s, b)`, for Watkins's greedy test.
    q_max: Vec<f64>,
    /// `max_b Q_k(s', b)` (eq. 2.6).
    next_max: Vec<f64>,
    /// A row of partial sums, for states with more than four features.
    tmp: Vec<f64>,
    /// Tasks that need some shared entries masked, with their steps.
    fixups: Vec<(usize, f64)>,
    delta: Vec<f64>,
    /// The step `alpha delta_k` applied through the shared traces, or -0.0.
    step: Vec<f64>,
    /// Tasks that follow private traces and were updated this step.
    private_updates: Vec<usize>,
    /// Shared-trace tasks whose episode ended this step.
    ended: Vec<usize>,
}

impl Scratch {
    fn resize(&mut self, len: usize) {
        self.reward.resize(len, 0.0);
        self.status.resize(len, EpisodeStatus::Running);
        self.q_sa.resize(len, 0.0);
        self.q_max.resize(len, 0.0);
        self.next_max.resize(len, 0.0);
        self.tmp.resize(len, 0.0);
        self.delta.resize(len, 0.0);
        self.step.resize(len, 0.0);
    }
}

impl std::fmt::Debug for Scratch {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Scratch")
    }
}

/// `Q_k(x, b)` for every task `k < out.len()` and the actions `b` in
/// `actions`: the weights of the active features summed in feature order
/// from `start` (`bases[f]` is the offset of feature `f`'s block, `stride`
/// the distance between the rows of consecutive actions). With `MAX`,
/// `out[k] = out[k].max(Q_k(x, b))` for each action in order; without,
/// `out[k] = Q_k(x, b)` (for a single action).
///
/// `F` rows at once keep each sum in a register, and the loop over the
/// tasks vectorises.
#[inline(always)]
fn rows_fixed<const F: usize, const MAX: bool>(
    weights: &[f64],
    bases: [usize; F],
    stride: usize,
    actions: std::ops::Range<usize>,
    start: f64,
    out: &mut [f64],
) {
    let len = out.len();
    for b in actions {
        let rows: [&[f64]; F] = std::array::from_fn(|f| &weights[bases[f] + b * stride..][..len]);
        for (k, o) in out.iter_mut().enumerate() {
            let mut q = start;
            for r in &rows {
                q += r[k];
            }
            *o = if MAX { o.max(q) } else { q };
        }
    }
}

/// [`rows_fixed`] for any number of active features `x`: up to four (the
/// thesis's feature maps have one or four) in registers, more through
/// `tmp` (length `out.len()`).
#[allow(clippy::too_many_arguments)]
#[inline]
fn rows_sum<const MAX: bool>(
    weights: &[f64],
    x: &ActiveFeatures,
    num_actions: usize,
    stride: usize,
    actions: std::ops::Range<usize>,
    start: f64,
    out: &mut [f64],
    tmp: &mut [f64],
) {
    let base = |i: u32| i as usize * num_actions * stride;
    match *x.indices() {
        [a] => rows_fixed::<1, MAX>(weights, [base(a)], stride, actions, start, out),
        [a, b] => rows_fixed::<2, MAX>(weights, [base(a), base(b)], stride, actions, start, out),
        [a, b, c] => rows_fixed::<3, MAX>(
            weights,
            [base(a), base(b), base(c)],
            stride,
            actions,
            start,
            out,
        ),
        [a, b, c, d] => rows_fixed::<4, MAX>(
            weights,
            [base(a), base(b), base(c), base(d)],
            stride,
            actions,
            start,
            out,
        ),
        ref many => {
            let len = out.len();
            for b in actions {
                tmp.fill(start);
                for &i in many {
                    let row = &weights[base(i) + b * stride..][..len];
                    for (q, &w) in tmp.iter_mut().zip(row) {
                        *q += w;
                    }
                }
                for (o, &q) in out.iter_mut().zip(&*tmp) {
                    *o = if MAX { o.max(q) } else { q };
                }
            }
        }
    }
}

/// `LinearQ::is_greedy_unchecked`'s test: `Q(s, a) >= max_b Q(s, b)`, so
/// ties count as greedy (and a NaN value is not greedy).
#[inline]
fn is_greedy(q_sa: f64, q_max: f64) -> bool {
    q_sa >= q_max
}

/// `out[k] = max_b Q_k(x, b)` for every task `k < out.len()`, computed as
/// [`LinearQ`] computes `max_a Q(s, a)`: per action the sum of the active
/// features' weights in feature order from `start`, then the maximum over
/// the actions in order from minus infinity.
#[inline]
fn max_over_actions(
    weights: &[f64],
    x: &ActiveFeatures,
    num_actions: usize,
    stride: usize,
    start: f64,
    out: &mut [f64],
    tmp: &mut [f64],
) {
    out.fill(f64::NEG_INFINITY);
    rows_sum::<true>(
        weights,
        x,
        num_actions,
        stride,
        0..num_actions,
        start,
        out,
        tmp,
    );
}

/// Many tasks learned off policy by Q(lambda) from one behaviour stream,
/// with one shared trace list and task-interleaved weights: the semantics
/// of [`Horde`](crate::horde::Horde) when every task uses the same
/// [`QLambdaParams`], bit for bit, at a fraction of the cost per task (see
/// the [module documentation](self) for why the shared traces are exact).
///
/// Each task keeps its own action values (read them with
/// [`q_values`](Self::q_values) or copy them out with
/// [`to_linear_q`](Self::to_linear_q)), TD errors and episode: a task whose
/// goal `s'` is terminal for that task (no bootstrap, traces cleared) while
/// the behaviour episode goes on.
///
/// ```
/// use rl_core::env::{Environment, EpisodeStatus};
/// use rl_core::features::{FeatureMap, Tabular};
/// use rl_core::prelude::{BatchHorde, BehaviourStep, Horde};
/// use rl_core::learner::QLambdaParams;
/// use rl_core::seed::Seed;
/// use rl_core::task::{GoalRewards, GoalTask};
/// use rl_core::toy::Corridor;
///
/// let mut env = Corridor::new(6)?;
/// let features = Tabular::new(6)?;
/// let params = QLambdaParams::new(0.3, 0.9, 0.9)?.watkins(true);
/// let goal = |g: usize| GoalTask::new(move |s: &usize| *s == g, GoalRewards::NAVIGATION);
/// let mut batch = BatchHorde::new(2, 6, params)?;
/// let mut horde = Horde::new(2, 6)?;
/// for g in [0, 5] {
///     batch.add(goal(g))?;
///     horde.add(goal(g), params)?;
/// }
///
/// let mut rng = Seed::root(3).rng();
/// let mut s = env.reset(&mut rng);
/// for t in 0..2000 {
///     let a = t % 2 * (t / 7 % 2) + (1 - t % 2) * (t / 3 % 2); // an arbitrary behaviour
///     let step = env.step(a, &mut rng)?;
///     let (x, x2) = (features.features(&s)?, features.features(&step.state)?);
///     let b = BehaviourStep {
///         state: &s, x: &x, action: a, next_state: &step.state, x_next: &x2,
///         events: step.events, status: EpisodeStatus::Running,
///     };
///     batch.observe(&b)?;
///     horde.observe(&b)?;
///     s = step.state;
/// }
/// // Each task prefers its own way...
/// let mid = features.features(&3)?;
/// let mut q = [0.0; 2];
/// batch.q_values(0, &mid, &mut q)?;
/// assert!(q[Corridor::LEFT] > q[Corridor::RIGHT]);
/// batch.q_values(1, &mid, &mut q)?;
/// assert!(q[Corridor::RIGHT] > q[Corridor::LEFT]);
/// // ...and both learned exactly what a Horde learns from the same stream.
/// for k in 0..2 {
///     assert_eq!(batch.to_linear_q(k)?, horde.demon(k)?.q);
///     assert_eq!(batch.last_td_error(k)?.to_bits(), horde.demon(k)?.last_td_error.to_bits());
/// }
/// # Ok::<(), rl_core::RlError>(())
/// ```
#[derive(Debug, Clone)]
pub struct BatchHorde<T> {
    num_actions: usize,
    dim: usize,
    params: QLambdaParams,
    tasks: Vec<T>,
    /// Lanes per (feature, action) row: the capacity in tasks.
    stride: usize,
    /// `w[(feature * num_actions + action) * stride + k]`; lanes at and
    /// above `tasks.len()` are zero.
    weights: Vec<f64>,
    last_td_error: Vec<f64>,
    abs_td_error_sum: Vec<f64>,
    updates: Vec<u64>,
    /// Per task: shared entries last set at or after this step count.
    cut: Vec<u64>,
    /// Per task: private traces, held only after a failed update (see the
    /// module documentation); `None` when the task uses the shared list.
    private: Vec<Option<SparseTraces>>,
    traces: SharedTraces,
    /// Number of the next behaviour step.
    step: u64,
    /// An empty private trace list of the right shape, to clone.
    empty: SparseTraces,
    scratch: Scratch,
}

impl<T> BatchHorde<T> {
    /// An empty batched Horde over `num_actions` actions and `dim` features
    /// whose tasks all learn with `params`.
    ///
    /// ```
    /// use rl_core::batch_horde::BatchHorde;
    /// use rl_core::learner::QLambdaParams;
    /// use rl_core::task::{GoalRewards, GoalTask};
    ///
    /// let params = QLambdaParams::new(0.3, 0.9, 0.9)?;
    /// let horde: BatchHorde<GoalTask<fn(&usize) -> bool>> = BatchHorde::new(9, 204, params)?;
    /// assert!(horde.is_empty());
    /// assert!(BatchHorde::<GoalTask<fn(&usize) -> bool>>::new(0, 204, params).is_err());
    /// # Ok::<(), rl_core::RlError>(())
    /// ```
    pub fn new(num_actions: usize, dim: usize, params: QLambdaParams) -> Result<Self> {
        LinearQ::zeros(num_actions, dim)?; // validates the shape once
        let len = num_actions * dim;
        let empty = SparseTraces::new(len, Self::factor_of(&params), params.threshold().get())?;
        Ok(BatchHorde {
            num_actions,
            dim,
            params,
            tasks: Vec::new(),
            stride: 0,
            weights: Vec::new(),
            last_td_error: Vec::new(),
            abs_td_error_sum: Vec::new(),
            updates: Vec::new(),
            cut: Vec::new(),
            private: Vec::new(),
            traces: SharedTraces::new(len),
            step: 0,
            empty,
            scratch: Scratch::default(),
        })
    }

    /// `gamma * lambda`, computed as [`QLambda`](crate::learner::QLambda) does.
    fn factor_of(params: &QLambdaParams) -> f64 {
        params.gamma().get() * params.lambda().get()
    }

    /// Adds a task with zero-initialised weights; returns its index.
    ///
    /// ```
    /// use rl_core::batch_horde::BatchHorde;
    /// use rl_core::learner::QLambdaParams;
    /// use rl_core::task::{GoalRewards, GoalTask};
    ///
    /// let goal = |g: usize| GoalTask::new(move |s: &usize| *s == g, GoalRewards::NAVIGATION);
    /// let mut horde = BatchHorde::new(2, 5, QLambdaParams::new(0.3, 0.9, 0.9)?)?;
    /// let first = horde.add(goal(0))?;
    /// let second = horde.add(goal(4))?;
    /// assert_eq!((first, second, horde.len()), (0, 1, 2));
    /// # Ok::<(), rl_core::RlError>(())
    /// ```
    pub fn add(&mut self, task: T) -> Result<usize> {
        let q = LinearQ::zeros(self.num_actions, self.dim)?;
        self.add_with_values(task, q)
    }

    /// Adds a task with given initial values (a prior, in the usual
    /// feature-major [`LinearQ`] layout); returns its index.
    ///
    /// Adding into spare capacity writes one lane; otherwise the weights are
    /// re-laid out with the capacity doubled, so adding `K` tasks costs
    /// amortised O(`num_actions * dim`) each.
    ///
    /// ```
    /// use rl_core::batch_horde::BatchHorde;
    /// use rl_core::features::ActiveFeatures;
    /// use rl_core::learner::QLambdaParams;
    /// use rl_core::task::{GoalRewards, GoalTask};
    /// use rl_core::value::LinearQ;
    ///
    /// let goal = |g: usize| GoalTask::new(move |s: &usize| *s == g, GoalRewards::NAVIGATION);
    /// let mut horde = BatchHorde::new(2, 3, QLambdaParams::new(0.3, 0.9, 0.9)?)?;
    /// let prior = LinearQ::from_weights(2, 3, vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0])?;
    /// let k = horde.add_with_values(goal(2), prior.clone())?;
    /// assert_eq!(horde.to_linear_q(k)?, prior);
    /// // A prior of the wrong shape is refused.
    /// let bad = LinearQ::zeros(3, 3)?;
    /// assert!(horde.add_with_values(goal(1), bad).is_err());
    /// assert_eq!(horde.len(), 1);
    /// # Ok::<(), rl_core::RlError>(())
    /// ```
    pub fn add_with_values(&mut self, task: T, q: LinearQ) -> Result<usize> {
        if q.num_actions() != self.num_actions || q.dim() != self.dim {
            return Err(DimensionError {
                what: "task weights (num_actions * dim)",
                expected: self.num_actions * self.dim,
                actual: q.weights().len(),
            }
            .into());
        }
        let k = self.tasks.len();
        if k == self.stride {
            self.relayout(self.stride.saturating_mul(2).max(MIN_CAPACITY))?;
        }
        let stride = self.stride;
        for (j, &w) in q.weights().iter().enumerate() {
            self.weights[j * stride + k] = w;
        }
        self.tasks.push(task);
        self.last_td_error.push(0.0);
        self.abs_td_error_sum.push(0.0);
        self.updates.push(0);
        // Its traces start empty: only entries set from the next step count.
        self.cut.push(self.step);
        self.private.push(None);
        Ok(k)
    }

    /// Makes room for at least `additional` more tasks without a re-layout.
    ///
    /// ```
    /// use rl_core::batch_horde::BatchHorde;
    /// use rl_core::learner::QLambdaParams;
    /// use rl_core::task::{GoalRewards, GoalTask};
    ///
    /// let mut horde = BatchHorde::new(2, 5, QLambdaParams::new(0.3, 0.9, 0.9)?)?;
    /// horde.reserve(100)?;
    /// for g in 0..100 {
    ///     horde.add(GoalTask::new(move |s: &usize| *s == g % 5, GoalRewards::NAVIGATION))?;
    /// }
    /// assert_eq!(horde.len(), 100);
    /// # Ok::<(), rl_core::RlError>(())
    /// ```
    pub fn reserve(&mut self, additional: usize) -> Result<()> {
        let wanted = self.tasks.len().saturating_add(additional);
        if wanted > self.stride {
            self.relayout(wanted.max(self.stride.saturating_mul(2)))?;
        }
        Ok(())
    }

    /// Moves the weights to a layout with `capacity` lanes per row.
    fn relayout(&mut self, capacity: usize) -> Result<()> {
        let rows = self.num_actions * self.dim;
        let total = rows
            .checked_mul(capacity)
            .filter(|&t| t <= isize::MAX as usize / std::mem::size_of::<f64>())
            .ok_or(ParamError::OutOfRange {
                name: "batch horde weights (num_actions * dim * tasks)",
                range: "addressable memory",
                value: rows as f64 * capacity as f64,
            })?;
        let len = self.tasks.len();
        let mut weights = vec![0.0; total];
        if len > 0 {
            for (new, old) in weights
                .chunks_exact_mut(capacity)
                .zip(self.weights.chunks_exact(self.stride))
            {
                new[..len].copy_from_slice(&old[..len]);
            }
        }
        self.weights = weights;
        self.stride = capacity;
        Ok(())
    }

    /// Number of tasks.
    ///
    /// ```
    /// use rl_core::batch_horde::BatchHorde;
    /// use rl_core::learner::QLambdaParams;
    /// use rl_core::task::{GoalRewards, GoalTask};
    ///
    /// let mut horde = BatchHorde::new(2, 5, QLambdaParams::new(0.3, 0.9, 0.9)?)?;
    /// assert_eq!(horde.len(), 0);
    /// horde.add(GoalTask::new(|s: &usize| *s == 4, GoalRewards::NAVIGATION))?;
    /// assert_eq!(horde.len(), 1);
    /// # Ok::<(), rl_core::RlError>(())
    /// ```
    pub fn len(&self) -> usize {
        self.tasks.len()
    }

    /// `true` when there is no task.
    ///
    /// ```
    /// use rl_core::batch_horde::BatchHorde;
    /// use rl_core::learner::QLambdaParams;
    /// use rl_core::task::GoalTask;
    ///
    /// let horde = BatchHorde::<GoalTask<fn(&usize) -> bool>>::new(2, 5, QLambdaParams::new(0.3, 0.9, 0.9)?)?;
    /// assert!(horde.is_empty());
    /// # Ok::<(), rl_core::RlError>(())
    /// ```
    pub fn is_empty(&self) -> bool {
        self.tasks.is_empty()
    }

    /// Number of actions.
    ///
    /// ```
    /// use rl_core::batch_horde::BatchHorde;
    /// use rl_core::learner::QLambdaParams;
    /// use rl_core::task::GoalTask;
    ///
    /// let horde = BatchHorde::<GoalTask<fn(&usize) -> bool>>::new(9, 204, QLambdaParams::new(0.3, 0.9, 0.9)?)?;
    /// assert_eq!((horde.num_actions(), horde.dim()), (9, 204));
    /// # Ok::<(), rl_core::RlError>(())
    /// ```
    pub fn num_actions(&self) -> usize {
        self.num_actions
    }

    /// Feature dimension.
    ///
    /// ```
    /// use rl_core::batch_horde::BatchHorde;
    /// use rl_core::learner::QLambdaParams;
    /// use rl_core::task::GoalTask;
    ///
    /// let horde = BatchHorde::<GoalTask<fn(&usize) -> bool>>::new(9, 204, QLambdaParams::new(0.3, 0.9, 0.9)?)?;
    /// assert_eq!(horde.dim(), 204);
    /// # Ok::<(), rl_core::RlError>(())
    /// ```
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// The hyperparameters every task learns with.
    ///
    /// ```
    /// use rl_core::batch_horde::BatchHorde;
    /// use rl_core::learner::QLambdaParams;
    /// use rl_core::task::GoalTask;
    ///
    /// let params = QLambdaParams::new(0.3, 0.9, 0.9)?.watkins(true);
    /// let horde = BatchHorde::<GoalTask<fn(&usize) -> bool>>::new(2, 5, params)?;
    /// assert!(horde.params().is_watkins());
    /// # Ok::<(), rl_core::RlError>(())
    /// ```
    pub fn params(&self) -> &QLambdaParams {
        &self.params
    }

    /// The tasks, in the order they were added.
    ///
    /// ```
    /// use rl_core::batch_horde::BatchHorde;
    /// use rl_core::learner::QLambdaParams;
    /// use rl_core::task::{GoalRewards, GoalTask, Task};
    ///
    /// let mut horde = BatchHorde::new(2, 5, QLambdaParams::new(0.3, 0.9, 0.9)?)?;
    /// horde.add(GoalTask::new(|s: &usize| *s == 4, GoalRewards::NAVIGATION))?;
    /// assert!(horde.tasks()[0].is_goal(&4));
    /// # Ok::<(), rl_core::RlError>(())
    /// ```
    pub fn tasks(&self) -> &[T] {
        &self.tasks
    }

    /// The task at `index`.
    ///
    /// ```
    /// use rl_core::batch_horde::BatchHorde;
    /// use rl_core::learner::QLambdaParams;
    /// use rl_core::task::{GoalRewards, GoalTask, Task};
    ///
    /// let mut horde = BatchHorde::new(2, 5, QLambdaParams::new(0.3, 0.9, 0.9)?)?;
    /// horde.add(GoalTask::new(|s: &usize| *s == 4, GoalRewards::NAVIGATION))?;
    /// assert!(horde.task(0)?.is_goal(&4));
    /// assert!(horde.task(1).is_err());
    /// # Ok::<(), rl_core::RlError>(())
    /// ```
    pub fn task(&self, index: usize) -> Result<&T> {
        self.check_task(index)?;
        Ok(&self.tasks[index])
    }

    fn check_task(&self, index: usize) -> Result<()> {
        if index < self.tasks.len() {
            Ok(())
        } else {
            Err(RlError::InvalidTask {
                index,
                len: self.tasks.len(),
            })
        }
    }

    /// Writes `Q(s, a)` of task `task` for every action into `out` (length
    /// `num_actions`), summed as [`LinearQ::q_values_into`] sums them.
    ///
    /// ```
    /// use rl_core::batch_horde::BatchHorde;
    /// use rl_core::features::ActiveFeatures;
    /// use rl_core::learner::QLambdaParams;
    /// use rl_core::task::{GoalRewards, GoalTask};
    /// use rl_core::value::LinearQ;
    ///
    /// let mut horde = BatchHorde::new(2, 3, QLambdaParams::new(0.3, 0.9, 0.9)?)?;
    /// let prior = LinearQ::from_weights(2, 3, vec![1.0, 10.0, 2.0, 20.0, 3.0, 30.0])?;
    /// horde.add_with_values(GoalTask::new(|s: &usize| *s == 2, GoalRewards::NAVIGATION), prior)?;
    /// let x = ActiveFeatures::from_indices(3, [0, 2])?;
    /// let mut q = [0.0; 2];
    /// horde.q_values(0, &x, &mut q)?;
    /// assert_eq!(q, [4.0, 40.0]);
    /// assert!(horde.q_values(0, &x, &mut [0.0; 3]).is_err());
    /// # Ok::<(), rl_core::RlError>(())
    /// ```
    pub fn q_values(&self, task: usize, x: &ActiveFeatures, out: &mut [f64]) -> Result<()> {
        self.check_task(task)?;
        x.expect_dim(self.dim)?;
        if out.len() != self.num_actions {
            return Err(DimensionError {
                what: "q-value buffer",
                expected: self.num_actions,
                actual: out.len(),
            }
            .into());
        }
        let (n, stride) = (self.num_actions, self.stride);
        out.fill(0.0);
        for &i in x.indices() {
            let base = i as usize * n * stride + task;
            for (b, o) in out.iter_mut().enumerate() {
                *o += self.weights[base + b * stride];
            }
        }
        Ok(())
    }

    /// A copy of task `task`'s action values in the usual feature-major
    /// [`LinearQ`] layout (for evaluation, ch. 5's similarity, or saving).
    ///
    /// ```
    /// use rl_core::batch_horde::BatchHorde;
    /// use rl_core::learner::QLambdaParams;
    /// use rl_core::task::{GoalRewards, GoalTask};
    /// use rl_core::value::LinearQ;
    ///
    /// let mut horde = BatchHorde::new(2, 3, QLambdaParams::new(0.3, 0.9, 0.9)?)?;
    /// horde.add(GoalTask::new(|s: &usize| *s == 2, GoalRewards::NAVIGATION))?;
    /// assert_eq!(horde.to_linear_q(0)?, LinearQ::zeros(2, 3)?);
    /// assert!(horde.to_linear_q(1).is_err());
    /// # Ok::<(), rl_core::RlError>(())
    /// ```
    pub fn to_linear_q(&self, task: usize) -> Result<LinearQ> {
        self.check_task(task)?;
        let mut q = LinearQ::zeros(self.num_actions, self.dim)?;
        let lanes = self.weights.chunks_exact(self.stride);
        for (w, lane) in q.weights_mut().iter_mut().zip(lanes) {
            *w = lane[task];
        }
        Ok(q)
    }

    /// TD error of task `task`'s last successful update (0 before the first).
    ///
    /// ```
    /// use rl_core::batch_horde::BatchHorde;
    /// use rl_core::learner::QLambdaParams;
    /// use rl_core::task::{GoalRewards, GoalTask};
    ///
    /// let mut horde = BatchHorde::new(2, 3, QLambdaParams::new(0.3, 0.9, 0.9)?)?;
    /// horde.add(GoalTask::new(|s: &usize| *s == 2, GoalRewards::NAVIGATION))?;
    /// assert_eq!(horde.last_td_error(0)?, 0.0);
    /// assert!(horde.last_td_error(3).is_err());
    /// # Ok::<(), rl_core::RlError>(())
    /// ```
    pub fn last_td_error(&self, task: usize) -> Result<f64> {
        self.check_task(task)?;
        Ok(self.last_td_error[task])
    }

    /// Mean |TD error| of task `task` over its updates so far (0 before the
    /// first), ch. 3's priority of a task.
    ///
    /// ```
    /// use rl_core::batch_horde::BatchHorde;
    /// use rl_core::env::{EpisodeStatus, Events};
    /// use rl_core::features::ActiveFeatures;
    /// use rl_core::horde::BehaviourStep;
    /// use rl_core::learner::QLambdaParams;
    /// use rl_core::task::{GoalRewards, GoalTask};
    ///
    /// let mut horde = BatchHorde::new(2, 3, QLambdaParams::new(0.5, 0.9, 0.9)?)?;
    /// horde.add(GoalTask::new(|s: &usize| *s == 2, GoalRewards::NAVIGATION))?;
    /// let (x, x2) = (ActiveFeatures::from_indices(3, [0])?, ActiveFeatures::from_indices(3, [1])?);
    /// horde.observe(&BehaviourStep {
    ///     state: &0, x: &x, action: 1, next_state: &1, x_next: &x2,
    ///     events: Events::NONE, status: EpisodeStatus::Running,
    /// })?;
    /// assert_eq!(horde.last_td_error(0)?, -10.0);
    /// assert_eq!(horde.mean_abs_td_error(0)?, 10.0);
    /// assert_eq!(horde.updates(0)?, 1);
    /// # Ok::<(), rl_core::RlError>(())
    /// ```
    pub fn mean_abs_td_error(&self, task: usize) -> Result<f64> {
        self.check_task(task)?;
        Ok(if self.updates[task] == 0 {
            0.0
        } else {
            self.abs_td_error_sum[task] / self.updates[task] as f64
        })
    }

    /// Number of successful updates of task `task`.
    ///
    /// ```
    /// use rl_core::batch_horde::BatchHorde;
    /// use rl_core::learner::QLambdaParams;
    /// use rl_core::task::{GoalRewards, GoalTask};
    ///
    /// let mut horde = BatchHorde::new(2, 3, QLambdaParams::new(0.3, 0.9, 0.9)?)?;
    /// horde.add(GoalTask::new(|s: &usize| *s == 2, GoalRewards::NAVIGATION))?;
    /// assert_eq!(horde.updates(0)?, 0);
    /// # Ok::<(), rl_core::RlError>(())
    /// ```
    pub fn updates(&self, task: usize) -> Result<u64> {
        self.check_task(task)?;
        Ok(self.updates[task])
    }

    /// Forgets every task's traces (an abandoned episode), like
    /// [`Horde::reset_episode`](crate::horde::Horde::reset_episode).
    ///
    /// ```
    /// use rl_core::batch_horde::BatchHorde;
    /// use rl_core::env::{EpisodeStatus, Events};
    /// use rl_core::features::ActiveFeatures;
    /// use rl_core::horde::BehaviourStep;
    /// use rl_core::learner::QLambdaParams;
    /// use rl_core::task::{GoalRewards, GoalTask};
    /// use rl_core::value::LinearQ;
    ///
    /// let mut horde = BatchHorde::new(1, 3, QLambdaParams::new(0.5, 1.0, 1.0)?)?;
    /// horde.add(GoalTask::new(|s: &usize| *s == 2, GoalRewards::NAVIGATION))?;
    /// let x: Vec<_> = (0..3).map(|i| ActiveFeatures::from_indices(3, [i])).collect::<Result<_, _>>()?;
    /// let step = |s: usize| BehaviourStep {
    ///     state: &[0, 1, 2][s], x: &x[s], action: 0, next_state: &[0, 1, 2][s + 1], x_next: &x[s + 1],
    ///     events: Events::NONE, status: EpisodeStatus::Running,
    /// };
    /// horde.observe(&step(0))?;
    /// horde.reset_episode();
    /// // Reaching the goal now credits only the last state: the trace of
    /// // state 0 was forgotten.
    /// horde.observe(&step(1))?;
    /// assert_eq!(horde.to_linear_q(0)?.weights(), &[-5.0, 50.0, 0.0]);
    /// # Ok::<(), rl_core::RlError>(())
    /// ```
    pub fn reset_episode(&mut self) {
        self.traces.clear();
        for (cut, own) in self.cut.iter_mut().zip(&mut self.private) {
            *cut = self.step;
            *own = None;
        }
    }

    /// Scores one behaviour transition under every task and updates each
    /// task's values off policy by Q(lambda) (eq. 2.5-2.8); the TD errors
    /// are then in [`last_td_error`](Self::last_td_error).
    ///
    /// The rules are [`Horde::observe`](crate::horde::Horde::observe)'s: a
    /// transition into a task's goal is `Terminated` for that task (no
    /// bootstrap, traces cleared) whatever the behaviour's status. The shared
    /// inputs (dimensions, action) are checked before any task is updated,
    /// so such an error leaves the Horde unchanged. A task whose reward or
    /// TD error is not finite is left unchanged and its error is returned
    /// (the first, if several), while every other task is updated.
    ///
    /// ```
    /// use rl_core::batch_horde::BatchHorde;
    /// use rl_core::env::{EpisodeStatus, Events};
    /// use rl_core::features::ActiveFeatures;
    /// use rl_core::horde::BehaviourStep;
    /// use rl_core::learner::QLambdaParams;
    /// use rl_core::task::{GoalRewards, GoalTask};
    /// use rl_core::value::LinearQ;
    /// use rl_core::RlError;
    ///
    /// let goal = |g: usize| GoalTask::new(move |s: &usize| *s == g, GoalRewards::NAVIGATION);
    /// let params = QLambdaParams::new(0.5, 0.9, 0.9)?;
    /// let mut horde = BatchHorde::new(2, 5, params)?;
    /// let prior = LinearQ::from_weights(2, 5, vec![7.0; 10])?;
    /// let reaches = horde.add_with_values(goal(2), prior.clone())?;
    /// let other = horde.add_with_values(goal(4), prior)?;
    /// let (x, x2) = (ActiveFeatures::from_indices(5, [1])?, ActiveFeatures::from_indices(5, [2])?);
    /// let step = BehaviourStep {
    ///     state: &1, x: &x, action: 1, next_state: &2, x_next: &x2,
    ///     events: Events::NONE, status: EpisodeStatus::Running,
    /// };
    /// horde.observe(&step)?;
    /// // Cell 2 is the first task's goal: +100, no bootstrap.
    /// assert_eq!(horde.last_td_error(reaches)?, 100.0 - 7.0);
    /// // The other task bootstraps from s'.
    /// assert_eq!(horde.last_td_error(other)?, -10.0 + 0.9 * 7.0 - 7.0);
    /// // A bad action is refused before anything changes.
    /// let before = horde.to_linear_q(other)?;
    /// assert!(matches!(horde.observe(&BehaviourStep { action: 2, ..step }), Err(RlError::InvalidAction { .. })));
    /// assert_eq!(horde.to_linear_q(other)?, before);
    /// assert_eq!(horde.updates(other)?, 1);
    /// # Ok::<(), rl_core::RlError>(())
    /// ```
    pub fn observe<S>(&mut self, step: &BehaviourStep<'_, S>) -> Result<()>
    where
        T: Task<S>,
    {
        step.x.expect_dim(self.dim)?;
        step.x_next.expect_dim(self.dim)?;
        crate::env::check_action(step.action, self.num_actions)?;
        let transition = Transition {
            state: step.state,
            action: step.action,
            next_state: step.next_state,
            events: step.events,
        };
        let t = self.step;
        let len = self.tasks.len();
        let (n, stride, action) = (self.num_actions, self.stride, step.action);
        let p = self.params;
        let sc = &mut self.scratch;
        sc.resize(len);

        // Each task's view of the transition: the calls a Horde makes, in
        // the same order.
        for ((task, status), reward) in self.tasks.iter().zip(&mut sc.status).zip(&mut sc.reward) {
            *status = crate::task::task_status(task.is_goal(step.next_state), step.status);
            *reward = task.reward(&transition);
        }

        if len > 0 {
            // Q_k(s, a) for every task (eq. 2.9), summed in feature order
            // from the value `Iterator::sum` starts from, as
            // `LinearQ::q_unchecked` does.
            let zero: f64 = std::iter::empty::<f64>().sum();
            rows_sum::<false>(
                &self.weights,
                step.x,
                n,
                stride,
                action..action + 1,
                zero,
                &mut sc.q_sa,
                &mut sc.tmp,
            );
            // `LinearQ::max_q_unchecked` sums from 0.0 for small action sets
            // and through `q_unchecked` otherwise.
            let max_start = if n <= SMALL_ACTIONS { 0.0 } else { zero };
            if p.is_watkins() {
                max_over_actions(
                    &self.weights,
                    step.x,
                    n,
                    stride,
                    max_start,
                    &mut sc.q_max,
                    &mut sc.tmp,
                );
            }
            if sc.status.iter().any(|s| s.bootstraps()) {
                max_over_actions(
                    &self.weights,
                    step.x_next,
                    n,
                    stride,
                    max_start,
                    &mut sc.next_max,
                    &mut sc.tmp,
                );
            }
            // Eq. 2.5, then 2.6 unless s' is terminal for the task.
            let gamma = p.gamma().get();
            for (k, d) in sc.delta.iter_mut().enumerate() {
                *d = sc.reward[k] - sc.q_sa[k];
                if sc.status[k].bootstraps() {
                    *d += gamma * sc.next_max[k];
                }
            }
        }

        // Per task: check, record, Watkins's cut, and the step of eq. 2.7.
        let scale = p.scaling().step(p.alpha().get(), step.x.len());
        let mut first = Ok(());
        let mut all_from = 0u64;
        sc.private_updates.clear();
        sc.ended.clear();
        for k in 0..len {
            let (reward, delta) = (sc.reward[k], sc.delta[k]);
            let checked = if reward.is_finite() {
                finite_td(delta)
            } else {
                Err(RlError::NonFinite {
                    what: "reward",
                    value: reward,
                })
            };
            if let Err(e) = checked {
                if first.is_ok() {
                    first = Err(e);
                }
                // The task is left unchanged, its traces included, while the
                // shared list moves on: it keeps a private copy of its share.
                if self.private[k].is_none() {
                    let own = self.traces.share_of(self.cut[k], &self.empty);
                    if own.is_empty() {
                        // Nothing to keep: entries from the next step count.
                        self.cut[k] = t + 1;
                    } else {
                        self.private[k] = Some(own);
                    }
                }
                sc.step[k] = -0.0;
                continue;
            }
            self.last_td_error[k] = delta;
            self.abs_td_error_sum[k] += delta.abs();
            self.updates[k] += 1;
            if p.is_watkins() && !is_greedy(sc.q_sa[k], sc.q_max[k]) {
                // Watkins's cut, before this step's replacement: only the
                // entries set from this step on count (private traces, if
                // any, are cleared, so the task rejoins the shared list).
                self.private[k] = None;
                self.cut[k] = t;
            }
            if self.private[k].is_some() {
                sc.step[k] = -0.0;
                sc.private_updates.push(k);
            } else {
                sc.step[k] = scale * delta;
                all_from = all_from.max(self.cut[k]);
                if sc.status[k].is_done() {
                    sc.ended.push(k);
                }
            }
        }

        // Replacing traces (e[a][i] = 1), then eq. 2.7 for every task that
        // uses the shared list, in one pass over the list.
        for &i in step.x.indices() {
            self.traces.replace(i as usize * n + action, t);
        }
        if len > 0 {
            let oldest = self.traces.oldest;
            sc.fixups.clear();
            if all_from > oldest {
                // Some entries must not count for the tasks cut after them.
                // A task whose step is -0.0 moves by -0.0 either way.
                for (k, (&cut, &s)) in self.cut.iter().zip(&sc.step[..len]).enumerate() {
                    if cut > oldest && s.to_bits() != (-0.0f64).to_bits() {
                        sc.fixups.push((k, s));
                    }
                }
                if sc.fixups.len() * FIXUP_RATIO <= len {
                    // Few such tasks (no Watkins cut; a few tasks recently
                    // at their goal): leave them out of the shared pass
                    // and give them their share one by one.
                    for &(k, _) in &sc.fixups {
                        sc.step[k] = -0.0;
                    }
                    all_from = 0;
                } else {
                    // Many (Watkins's cut): one masked pass.
                    sc.fixups.clear();
                }
            }
            self.traces.apply(
                &mut self.weights,
                stride,
                &sc.step[..len],
                &self.cut,
                all_from,
            );
            for &(k, s) in &sc.fixups {
                self.traces
                    .apply_one(&mut self.weights, stride, k, s, self.cut[k]);
            }
        }
        // Tasks on private traces: the same update on their own list.
        for &k in &sc.private_updates {
            let Some(own) = self.private[k].as_mut() else {
                continue;
            };
            for &i in step.x.indices() {
                own.insert(i as usize * n + action, 1.0);
            }
            let step_k = scale * sc.delta[k];
            for (j, v) in own.iter() {
                self.weights[j * stride + k] += step_k * v;
            }
            if sc.status[k].is_done() {
                own.clear();
            } else {
                own.advance();
            }
            if own.is_empty() {
                self.private[k] = None;
                self.cut[k] = t + 1;
            }
        }
        // The end of a task's episode clears its traces after eq. 2.7.
        for &k in &sc.ended {
            self.cut[k] = t + 1;
        }
        // Eq. 2.8, dropping entries that no task can use any more.
        let min_cut = self
            .cut
            .iter()
            .zip(&self.private)
            .filter(|(_, own)| own.is_none())
            .map(|(&c, _)| c)
            .min()
            .unwrap_or(u64::MAX);
        self.traces
            .advance(Self::factor_of(&p), p.threshold().get(), min_cut);
        self.step = t + 1;
        first
    }

    /// Checks a deserialised form and builds the model from it.
    fn from_raw(raw: Raw<T>) -> std::result::Result<Self, String> {
        // The shared trace table is declared (num_actions x dim), not held.
        let rows = (raw.num_actions as u64).saturating_mul(raw.dim as u64);
        crate::persist::claim_allocation(
            "a batch horde's trace table",
            rows.saturating_mul(std::mem::size_of::<u32>() as u64),
        )
        .map_err(|e| e.to_string())?;
        let mut h =
            BatchHorde::new(raw.num_actions, raw.dim, raw.params).map_err(|e| e.to_string())?;
        let k = raw.tasks.len();
        let rows = h.num_actions * h.dim;
        for (what, got) in [
            ("last_td_error", raw.last_td_error.len()),
            ("abs_td_error_sum", raw.abs_td_error_sum.len()),
            ("updates", raw.updates.len()),
            ("cut", raw.cut.len()),
            ("private", raw.private.len()),
        ] {
            if got != k {
                return Err(format!("{what} has {got} entries for {k} tasks"));
            }
        }
        if rows.checked_mul(k) != Some(raw.weights.len()) {
            return Err(format!(
                "{} weights for {k} tasks of {rows}",
                raw.weights.len()
            ));
        }
        if let Some(w) = raw.weights.iter().find(|w| !w.is_finite()) {
            return Err(format!("weight is not finite: {w}"));
        }
        if let Some(d) = raw.last_td_error.iter().find(|d| !d.is_finite()) {
            return Err(format!("TD error is not finite: {d}"));
        }
        if let Some(s) = raw
            .abs_td_error_sum
            .iter()
            .find(|s| s.is_nan() || **s < 0.0)
        {
            return Err(format!("sum of |TD error| is {s}"));
        }
        if let Some(c) = raw.cut.iter().find(|&&c| c > raw.step) {
            return Err(format!("cut at step {c} after step {}", raw.step));
        }
        let (factor, threshold) = (h.empty.factor(), h.empty.threshold());
        for own in raw.private.iter().flatten() {
            if own.capacity() != rows
                || own.factor().to_bits() != factor.to_bits()
                || own.threshold().to_bits() != threshold.to_bits()
            {
                return Err("private traces of another shape or decay".into());
            }
            if own.is_empty() {
                return Err("empty private traces".into());
            }
        }
        for (i, v, s) in raw.traces {
            let slot = h.traces.position.get(i as usize);
            match slot {
                None => return Err(format!("trace index {i} out of range")),
                Some(&p) if p != ABSENT => return Err(format!("trace index {i} listed twice")),
                Some(_) => {}
            }
            if !(v > 0.0 && v <= 1.0 && v >= threshold) {
                return Err(format!("trace of weight {i} is {v}"));
            }
            if s >= raw.step {
                return Err(format!(
                    "trace set at step {s}, not before step {}",
                    raw.step
                ));
            }
            h.traces.replace(i as usize, s);
            let p = h.traces.position[i as usize] as usize;
            h.traces.value[p] = v;
        }
        h.stride = k;
        h.weights = raw.weights;
        h.tasks = raw.tasks;
        h.last_td_error = raw.last_td_error;
        h.abs_td_error_sum = raw.abs_td_error_sum;
        h.updates = raw.updates;
        h.cut = raw.cut;
        h.private = raw.private;
        h.step = raw.step;
        Ok(h)
    }
}

impl<T: PartialEq> PartialEq for BatchHorde<T> {
    /// Equal when they hold the same tasks, values (compared with `==`, as
    /// [`LinearQ`] compares them), statistics and traces, whatever their
    /// spare capacity.
    fn eq(&self, other: &Self) -> bool {
        let k = self.tasks.len();
        let same_weights = || {
            k == 0
                || self
                    .weights
                    .chunks_exact(self.stride)
                    .zip(other.weights.chunks_exact(other.stride))
                    .all(|(a, b)| a[..k] == b[..k])
        };
        self.num_actions == other.num_actions
            && self.dim == other.dim
            && self.params == other.params
            && self.tasks == other.tasks
            && self.last_td_error == other.last_td_error
            && self.abs_td_error_sum == other.abs_td_error_sum
            && self.updates == other.updates
            && self.cut == other.cut
            && self.private == other.private
            && self.traces == other.traces
            && self.step == other.step
            && same_weights()
    }
}

/// The serialised form, borrowed for writing. Weights are stored compactly,
/// `w[(feature * num_actions + action) * K + k]` for K tasks; the shared
/// traces as `(weight index, trace, step last set)`.
#[derive(Serialize)]
struct RawRef<'a, T> {
    num_actions: usize,
    dim: usize,
    params: QLambdaParams,
    tasks: &'a [T],
    weights: Vec<f64>,
    last_td_error: &'a [f64],
    abs_td_error_sum: &'a [f64],
    updates: &'a [u64],
    cut: &'a [u64],
    private: &'a [Option<SparseTraces>],
    step: u64,
    traces: Vec<(u32, f64, u64)>,
}

/// The serialised form, owned for reading (same fields, same order).
#[derive(Deserialize)]
struct Raw<T> {
    num_actions: usize,
    dim: usize,
    params: QLambdaParams,
    tasks: Vec<T>,
    weights: Vec<f64>,
    last_td_error: Vec<f64>,
    abs_td_error_sum: Vec<f64>,
    updates: Vec<u64>,
    cut: Vec<u64>,
    private: Vec<Option<SparseTraces>>,
    step: u64,
    traces: Vec<(u32, f64, u64)>,
}

impl<T: Serialize> Serialize for BatchHorde<T> {
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        let k = self.tasks.len();
        let weights = if k == 0 {
            Vec::new()
        } else {
            self.weights
                .chunks_exact(self.stride)
                .flat_map(|lanes| &lanes[..k])
                .copied()
                .collect()
        };
        RawRef {
            num_actions: self.num_actions,
            dim: self.dim,
            params: self.params,
            tasks: &self.tasks,
            weights,
            last_td_error: &self.last_td_error,
            abs_td_error_sum: &self.abs_td_error_sum,
            updates: &self.updates,
            cut: &self.cut,
            private: &self.private,
            step: self.step,
            traces: self.traces.entries(),
        }
        .serialize(s)
    }
}

impl<'de, T: Deserialize<'de>> Deserialize<'de> for BatchHorde<T> {
    /// Checked on the way in: the shape, finite weights and statistics,
    /// per-task lists of the right length, cuts and trace steps not in the
    /// future, trace entries in range, distinct and in [threshold, 1],
    /// private traces of the right shape and decay.
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        use serde::de::Error;
        BatchHorde::from_raw(Raw::deserialize(d)?).map_err(D::Error::custom)
    }
}
