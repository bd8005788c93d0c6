//! Temporal-difference control: Q-learning (eq. 2.4) and Q(lambda) with
//! replacing traces (eq. 2.5-2.8).
//!
//! Learners own their hyperparameters (gamma, lambda) and their traces; the
//! value function is passed in, so one learner type serves tabular and
//! linear models alike and a model can be swapped or shared for evaluation.
//! Every update returns its TD error delta, which ch. 4 needs per transition.

use crate::env::EpisodeStatus;
use crate::error::{Result, RlError};
use crate::features::ActiveFeatures;
use crate::params::{Discount, StepSize, TraceDecay, TraceThreshold};
use crate::traces::SparseTraces;
use crate::value::LinearQ;
use serde::{Deserialize, Serialize};

/// One transition as a learner sees it: features of `s`, the action, the
/// task's reward, features of `s'`, and the task's view of the episode.
///
/// `status` is the status *for this task*: `Terminated` when `s'` is a goal
/// of the task or terminal in the environment (no bootstrap), `Truncated`
/// when the episode was cut but `s'` still has a value (bootstrap, then clear
/// traces), `Running` otherwise. `TerminatedAtLimit` (terminal on the step a
/// time limit ran out) is learned exactly as `Terminated`: learners only ask
/// [`EpisodeStatus::bootstraps`] and [`EpisodeStatus::is_done`].
///
/// ```
/// use rl_core::env::EpisodeStatus;
/// use rl_core::features::{FeatureMap, Tabular};
/// use rl_core::learner::Experience;
///
/// let f = Tabular::new(5)?;
/// let (x, x_next) = (f.features(&3)?, f.features(&4)?);
/// // Cell 3 -> 4, the task's goal: +100, and no bootstrap from the goal.
/// let e = Experience { x: &x, action: 1, reward: 100.0, x_next: &x_next, status: EpisodeStatus::Terminated };
/// assert!(!e.status.bootstraps());
/// # Ok::<(), rl_core::RlError>(())
/// ```
#[derive(Debug, Clone, Copy)]
pub struct Experience<'a> {
    /// Active features of the state the action was taken in.
    pub x: &'a ActiveFeatures,
    /// The action taken.
    pub action: usize,
    /// The task's reward.
    pub reward: f64,
    /// Active features of the next state.
    pub x_next: &'a ActiveFeatures,
    /// The episode's status for this task after the step.
    pub status: EpisodeStatus,
}

/// A temporal-difference control learner over a [`LinearQ`].
///
/// Code written against the trait runs with either learner:
///
/// ```
/// use rl_core::env::EpisodeStatus;
/// use rl_core::features::ActiveFeatures;
/// use rl_core::learner::{Experience, Learner, QLambda, QLambdaParams, QLearning};
/// use rl_core::value::LinearQ;
///
/// /// Learns one terminal transition of reward 1, `n` times.
/// fn drill(learner: &mut impl Learner, q: &mut LinearQ, n: usize) -> rl_core::Result<f64> {
///     let (x, x2) = (ActiveFeatures::from_indices(2, [0])?, ActiveFeatures::from_indices(2, [1])?);
///     let e = Experience { x: &x, action: 0, reward: 1.0, x_next: &x2, status: EpisodeStatus::Terminated };
///     let mut delta = 0.0;
///     for _ in 0..n {
///         delta = learner.update(q, &e)?;
///     }
///     Ok(delta)
/// }
/// let mut q = LinearQ::zeros(1, 2)?;
/// assert!(drill(&mut QLearning::new(0.5, 0.9)?, &mut q, 20)? < 1e-5);
/// let mut q = LinearQ::zeros(1, 2)?;
/// let mut ql = QLambda::new(QLambdaParams::new(0.5, 0.9, 0.9)?, &q);
/// assert!(drill(&mut ql, &mut q, 20)? < 1e-5);
/// # Ok::<(), rl_core::RlError>(())
/// ```
pub trait Learner {
    /// Applies one update and returns its TD error.
    ///
    /// Errors (mismatched dimensions, an invalid action, a non-finite reward
    /// or TD error) leave the weights untouched.
    fn update(&mut self, q: &mut LinearQ, e: &Experience<'_>) -> Result<f64>;

    /// Forgets per-episode state (traces). Learners already do this on a
    /// transition whose status is done; call it when an episode is abandoned.
    fn reset_episode(&mut self);
}

/// How the step size alpha is applied when several features are active.
///
/// Eq. 2.7 (`w += alpha delta e`) moves every active weight by
/// `alpha delta`, so `Q(s, a)` moves by `k alpha delta` for `k` active
/// features: with the thesis's 4 active features and alpha = 0.3 a single
/// update overshoots the target (`1.2 delta`), which can diverge. The thesis
/// does not say whether it scaled alpha; both are offered.
///
/// ```
/// use rl_core::env::EpisodeStatus;
/// use rl_core::features::ActiveFeatures;
/// use rl_core::learner::{Experience, Learner, QLearning, StepScaling};
/// use rl_core::value::LinearQ;
///
/// let x = ActiveFeatures::from_indices(4, [0, 1, 2, 3])?; // 4 active features
/// let end = ActiveFeatures::new(4);
/// let e = Experience { x: &x, action: 0, reward: 1.0, x_next: &end, status: EpisodeStatus::Terminated };
/// for (scaling, q_after) in [(StepScaling::PerFeature, 1.2), (StepScaling::ByActiveCount, 0.3)] {
///     let mut q = LinearQ::zeros(1, 4)?;
///     QLearning::new(0.3, 0.9)?.step_scaling(scaling).update(&mut q, &e)?;
///     assert!((q.q(&x, 0)? - q_after).abs() < 1e-12); // 4 x 0.3 overshoots the target 1
/// }
/// # Ok::<(), rl_core::RlError>(())
/// ```
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum StepScaling {
    /// Eq. 2.7 as written: each active weight moves by `alpha delta`.
    /// Exactly the tabular rule when one feature is active.
    #[default]
    PerFeature,
    /// Each active weight moves by `alpha delta / k`, so `Q(s, a)` moves by
    /// `alpha delta` whatever the number `k` of active features.
    ByActiveCount,
}

impl StepScaling {
    /// The step applied to each active weight per unit of TD error.
    #[inline]
    pub(crate) fn step(self, alpha: f64, active: usize) -> f64 {
        match self {
            StepScaling::PerFeature => alpha,
            StepScaling::ByActiveCount => alpha / active.max(1) as f64,
        }
    }
}

fn check(q: &LinearQ, e: &Experience<'_>) -> Result<()> {
    q.check_features(e.x)?;
    q.check_features(e.x_next)?;
    q.check_action(e.action)?;
    if !e.reward.is_finite() {
        return Err(RlError::NonFinite {
            what: "reward",
            value: e.reward,
        });
    }
    Ok(())
}

pub(crate) fn finite_td(delta: f64) -> Result<f64> {
    if delta.is_finite() {
        Ok(delta)
    } else {
        Err(RlError::NonFinite {
            what: "TD error (diverged weights?)",
            value: delta,
        })
    }
}

/// One-step Q-learning (eq. 2.4), applied to every active feature of `s`:
/// `w[a][i] += alpha (r + gamma max_a' Q(s', a') - Q(s, a))`.
///
/// With tabular features this is exactly eq. 2.4. It is also the update the
/// replay strategies of ch. 4 apply to stored transitions (Alg. 5).
///
/// ```
/// use rl_core::env::EpisodeStatus;
/// use rl_core::features::ActiveFeatures;
/// use rl_core::learner::{Experience, Learner, QLearning};
/// use rl_core::value::LinearQ;
///
/// let mut q = LinearQ::zeros(2, 3)?;
/// let mut learner = QLearning::new(0.5, 0.9)?;
/// let x = ActiveFeatures::from_indices(3, [0])?;
/// let x2 = ActiveFeatures::from_indices(3, [1])?;
/// let exp = Experience { x: &x, action: 1, reward: 10.0, x_next: &x2, status: EpisodeStatus::Terminated };
/// let delta = learner.update(&mut q, &exp)?;
/// assert_eq!(delta, 10.0);
/// assert_eq!(q.q(&x, 1)?, 5.0);
/// # Ok::<(), rl_core::RlError>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct QLearning {
    alpha: StepSize,
    gamma: Discount,
    #[serde(default)]
    step_scaling: StepScaling,
}

impl QLearning {
    /// Q-learning with step size `alpha` in (0, 1] and discount `gamma` in [0, 1].
    pub fn new(alpha: f64, gamma: f64) -> Result<Self> {
        Ok(QLearning {
            alpha: StepSize::new(alpha)?,
            gamma: Discount::new(gamma)?,
            step_scaling: StepScaling::PerFeature,
        })
    }

    /// Chooses how alpha is applied to the active features (see
    /// [`StepScaling`]).
    pub fn step_scaling(mut self, scaling: StepScaling) -> Self {
        self.step_scaling = scaling;
        self
    }

    /// The step size.
    pub fn alpha(&self) -> StepSize {
        self.alpha
    }

    /// The discount.
    pub fn gamma(&self) -> Discount {
        self.gamma
    }

    /// The TD error of `e` under `q`, without updating.
    ///
    /// ```
    /// use rl_core::env::EpisodeStatus;
    /// use rl_core::features::ActiveFeatures;
    /// use rl_core::learner::{Experience, QLearning};
    /// use rl_core::value::LinearQ;
    ///
    /// // Q(s', .) = (2, 5): the target is r + gamma max Q(s', .) = 1 + 0.5 * 5.
    /// let q = LinearQ::from_weights(2, 2, vec![0.0, 0.0, 2.0, 5.0])?;
    /// let (x, x2) = (ActiveFeatures::from_indices(2, [0])?, ActiveFeatures::from_indices(2, [1])?);
    /// let learner = QLearning::new(0.1, 0.5)?;
    /// let e = Experience { x: &x, action: 0, reward: 1.0, x_next: &x2, status: EpisodeStatus::Running };
    /// assert_eq!(learner.td_error(&q, &e)?, 3.5);
    /// let end = Experience { status: EpisodeStatus::Terminated, ..e };
    /// assert_eq!(learner.td_error(&q, &end)?, 1.0); // no bootstrap
    /// # Ok::<(), rl_core::RlError>(())
    /// ```
    pub fn td_error(&self, q: &LinearQ, e: &Experience<'_>) -> Result<f64> {
        check(q, e)?;
        let target = if e.status.bootstraps() {
            e.reward + self.gamma.get() * q.max_q_unchecked(e.x_next)
        } else {
            e.reward
        };
        finite_td(target - q.q_unchecked(e.x, e.action))
    }

    /// Like [`Learner::update`], with the step size scaled by `weight`
    /// (an importance-sampling weight of prioritized replay, in (0, 1]).
    ///
    /// ```
    /// use rl_core::env::EpisodeStatus;
    /// use rl_core::features::ActiveFeatures;
    /// use rl_core::learner::{Experience, QLearning};
    /// use rl_core::value::LinearQ;
    ///
    /// let mut q = LinearQ::zeros(1, 2)?;
    /// let (x, x2) = (ActiveFeatures::from_indices(2, [0])?, ActiveFeatures::from_indices(2, [1])?);
    /// let e = Experience { x: &x, action: 0, reward: 10.0, x_next: &x2, status: EpisodeStatus::Terminated };
    /// let delta = QLearning::new(0.5, 0.9)?.update_weighted(&mut q, &e, 0.2)?;
    /// assert_eq!(delta, 10.0);
    /// assert_eq!(q.q(&x, 0)?, 1.0); // 0.5 * 0.2 * 10
    /// # Ok::<(), rl_core::RlError>(())
    /// ```
    pub fn update_weighted(&self, q: &mut LinearQ, e: &Experience<'_>, weight: f64) -> Result<f64> {
        let delta = self.td_error(q, e)?;
        if !(weight.is_finite() && weight >= 0.0) {
            return Err(RlError::NonFinite {
                what: "update weight",
                value: weight,
            });
        }
        let step = self.step_scaling.step(self.alpha.get(), e.x.len()) * weight * delta;
        let n = q.num_actions();
        let w = q.weights_mut();
        for &i in e.x.indices() {
            w[i as usize * n + e.action] += step;
        }
        Ok(delta)
    }
}

impl Learner for QLearning {
    fn update(&mut self, q: &mut LinearQ, e: &Experience<'_>) -> Result<f64> {
        self.update_weighted(q, e, 1.0)
    }

    fn reset_episode(&mut self) {}
}

/// Hyperparameters of [`QLambda`], checked at construction.
///
/// ```
/// use rl_core::learner::QLambdaParams;
/// let p = QLambdaParams::new(0.3, 0.9, 0.9)?.watkins(true);
/// assert!(p.is_watkins());
/// assert!(QLambdaParams::new(0.3, 0.9, 1.5).is_err());
/// # Ok::<(), rl_core::ParamError>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct QLambdaParams {
    alpha: StepSize,
    gamma: Discount,
    lambda: TraceDecay,
    watkins: bool,
    trace_threshold: TraceThreshold,
    #[serde(default)]
    step_scaling: StepScaling,
}

impl QLambdaParams {
    /// Default magnitude below which a trace entry is dropped. With
    /// gamma lambda = 0.81 (the thesis's 0.9 x 0.9) an entry survives 44
    /// steps; what is dropped would contribute under 1e-4 of a full update.
    pub const DEFAULT_TRACE_THRESHOLD: f64 = 1e-4;

    /// Step size `alpha` in (0, 1], discount `gamma` and trace decay `lambda`
    /// in [0, 1]; no Watkins cut; the default trace threshold.
    pub fn new(alpha: f64, gamma: f64, lambda: f64) -> Result<Self, crate::ParamError> {
        Ok(QLambdaParams {
            alpha: StepSize::new(alpha)?,
            gamma: Discount::new(gamma)?,
            lambda: TraceDecay::new(lambda)?,
            watkins: false,
            trace_threshold: TraceThreshold::new(Self::DEFAULT_TRACE_THRESHOLD)?,
            step_scaling: StepScaling::PerFeature,
        })
    }

    /// Chooses how alpha is applied to the active features (see
    /// [`StepScaling`]).
    pub fn step_scaling(mut self, scaling: StepScaling) -> Self {
        self.step_scaling = scaling;
        self
    }

    /// How alpha is applied to the active features.
    pub fn scaling(&self) -> StepScaling {
        self.step_scaling
    }

    /// Enables or disables Watkins's cut: clear all traces when the action
    /// taken is not greedy for this task (ties count as greedy). The thesis
    /// does not say which it used (DESIGN.md open point 4).
    pub fn watkins(mut self, on: bool) -> Self {
        self.watkins = on;
        self
    }

    /// Sets the magnitude below which trace entries are dropped, in [0, 1).
    ///
    /// ```
    /// use rl_core::learner::QLambdaParams;
    /// let p = QLambdaParams::new(0.3, 0.9, 0.9)?.trace_threshold(1e-3)?;
    /// assert_eq!(p.threshold().get(), 1e-3);
    /// assert!(QLambdaParams::new(0.3, 0.9, 0.9)?.trace_threshold(1.0).is_err());
    /// # Ok::<(), rl_core::ParamError>(())
    /// ```
    pub fn trace_threshold(mut self, threshold: f64) -> Result<Self, crate::ParamError> {
        self.trace_threshold = TraceThreshold::new(threshold)?;
        Ok(self)
    }

    /// The step size.
    pub fn alpha(&self) -> StepSize {
        self.alpha
    }

    /// The discount.
    pub fn gamma(&self) -> Discount {
        self.gamma
    }

    /// The trace decay.
    pub fn lambda(&self) -> TraceDecay {
        self.lambda
    }

    /// Whether Watkins's cut is on.
    pub fn is_watkins(&self) -> bool {
        self.watkins
    }

    /// The magnitude below which trace entries are dropped.
    pub fn threshold(&self) -> TraceThreshold {
        self.trace_threshold
    }
}

/// Q(lambda) with linear function approximation and replacing traces
/// (eq. 2.5-2.8), optionally with Watkins's cut.
///
/// One update, for transition `(s, a, r, s')` under model `w`:
/// 1. Watkins only: if `a` is not greedy in `s`, clear the traces (this is
///    Watkins's "cut when an exploratory action is taken", applied when the
///    action is known, before its own trace is set);
/// 2. `delta = r - Q(s, a)` (eq. 2.5);
/// 3. replacing traces: `e[a][i] = 1` for the active features `i` of `s`;
/// 4. `delta += gamma max_a' Q(s', a')` unless `s'` is terminal for the task
///    (eq. 2.6);
/// 5. `w += alpha delta e` (eq. 2.7);
/// 6. `e *= gamma lambda` (eq. 2.8), or clear `e` if the episode ended.
///
/// ```
/// use rl_core::env::EpisodeStatus;
/// use rl_core::features::ActiveFeatures;
/// use rl_core::learner::{Experience, Learner, QLambda, QLambdaParams};
/// use rl_core::value::LinearQ;
///
/// let mut q = LinearQ::zeros(2, 4)?;
/// let mut learner = QLambda::new(QLambdaParams::new(0.5, 1.0, 1.0)?, &q);
/// let x: Vec<_> = (0..4).map(|i| ActiveFeatures::from_indices(4, [i])).collect::<Result<_, _>>()?;
/// // Two steps, the second reaching a terminal reward of 1: the trace
/// // carries the reward back to the first state in the same update.
/// for (t, (r, status)) in [(0.0, EpisodeStatus::Running), (1.0, EpisodeStatus::Terminated)].into_iter().enumerate() {
///     let exp = Experience { x: &x[t], action: 1, reward: r, x_next: &x[t + 1], status };
///     learner.update(&mut q, &exp)?;
/// }
/// assert_eq!(q.q(&x[0], 1)?, 0.5);
/// assert_eq!(q.q(&x[1], 1)?, 0.5);
/// # Ok::<(), rl_core::RlError>(())
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "RawQLambda")]
pub struct QLambda {
    params: QLambdaParams,
    traces: SparseTraces,
}

#[derive(Deserialize)]
struct RawQLambda {
    params: QLambdaParams,
    traces: SparseTraces,
}

impl TryFrom<RawQLambda> for QLambda {
    type Error = String;
    fn try_from(r: RawQLambda) -> std::result::Result<Self, String> {
        let factor = r.params.gamma.get() * r.params.lambda.get();
        if r.traces.factor().to_bits() != factor.to_bits() {
            return Err("traces decay at a rate other than gamma * lambda".into());
        }
        Ok(QLambda {
            params: r.params,
            traces: r.traces,
        })
    }
}

impl QLambda {
    /// A learner for models shaped like `q`, with empty traces.
    pub fn new(params: QLambdaParams, q: &LinearQ) -> Self {
        let traces = SparseTraces::new(
            q.weights().len(),
            params.gamma.get() * params.lambda.get(),
            params.trace_threshold.get(),
        )
        // Infallible: gamma lambda is in [0, 1], the threshold was checked
        // and a LinearQ holds fewer than 2^32 weights.
        .expect("checked parameters");
        QLambda { params, traces }
    }

    /// The hyperparameters.
    pub fn params(&self) -> &QLambdaParams {
        &self.params
    }

    /// The current eligibility traces.
    ///
    /// ```
    /// use rl_core::env::EpisodeStatus;
    /// use rl_core::features::ActiveFeatures;
    /// use rl_core::learner::{Experience, Learner, QLambda, QLambdaParams};
    /// use rl_core::value::LinearQ;
    ///
    /// let mut q = LinearQ::zeros(2, 3)?;
    /// let mut learner = QLambda::new(QLambdaParams::new(0.3, 0.9, 0.5)?, &q);
    /// let (x, x2) = (ActiveFeatures::from_indices(3, [0])?, ActiveFeatures::from_indices(3, [1])?);
    /// let e = Experience { x: &x, action: 1, reward: 0.0, x_next: &x2, status: EpisodeStatus::Running };
    /// learner.update(&mut q, &e)?;
    /// // The trace of (feature 0, action 1) was set to 1, then decayed by gamma lambda.
    /// assert!((learner.traces().get(q.index(0, 1)) - 0.45).abs() < 1e-12);
    /// learner.reset_episode(); // an abandoned episode: forget the traces
    /// assert!(learner.traces().is_empty());
    /// # Ok::<(), rl_core::RlError>(())
    /// ```
    pub fn traces(&self) -> &SparseTraces {
        &self.traces
    }
}

/// Which weights one Q(lambda) update moves (eq. 2.7 or the author's ch. 5
/// rule).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Reach {
    /// Every weight with a trace: `w += alpha delta e` (eq. 2.7).
    Eligible,
    /// Only the taken action's column: `w(:, a) += alpha delta e(:, a)`.
    TakenColumn,
}

impl QLambda {
    /// One update reaching `reach`; everything but step 5 is shared by
    /// [`QLambda`] and [`ColumnQLambda`].
    fn update_reaching(
        &mut self,
        q: &mut LinearQ,
        e: &Experience<'_>,
        reach: Reach,
    ) -> Result<f64> {
        check(q, e)?;
        if self.traces.capacity() != q.weights().len() {
            return Err(crate::DimensionError {
                what: "trace length (model shape changed?)",
                expected: self.traces.capacity(),
                actual: q.weights().len(),
            }
            .into());
        }
        let p = self.params;
        // Compute delta before touching anything, so an error leaves the
        // model and the traces as they were.
        let q_sa = q.q_unchecked(e.x, e.action);
        let mut delta = e.reward - q_sa;
        if e.status.bootstraps() {
            delta += p.gamma.get() * q.max_q_unchecked(e.x_next);
        }
        let delta = finite_td(delta)?;

        if p.watkins && !q.is_greedy_unchecked(e.x, e.action) {
            self.traces.clear();
        }
        let n = q.num_actions();
        for &i in e.x.indices() {
            self.traces.replace(i as usize * n + e.action)?;
        }
        let step = p.step_scaling.step(p.alpha.get(), e.x.len()) * delta;
        match (reach, e.status.is_done()) {
            (Reach::Eligible, true) => self.traces.apply(q.weights_mut(), step)?, // eq. 2.7
            // Eq. 2.7 and 2.8 in one pass over the eligible weights.
            (Reach::Eligible, false) => self.traces.apply_and_advance(q.weights_mut(), step)?,
            (Reach::TakenColumn, done) => {
                self.traces
                    .apply_column(q.weights_mut(), step, e.action, n)?;
                if !done {
                    // Every column decays, the taken one included.
                    self.traces.advance();
                }
            }
        }
        if e.status.is_done() {
            self.traces.clear();
        }
        Ok(delta)
    }
}

impl Learner for QLambda {
    fn update(&mut self, q: &mut LinearQ, e: &Experience<'_>) -> Result<f64> {
        self.update_reaching(q, e, Reach::Eligible)
    }

    fn reset_episode(&mut self) {
        self.traces.clear();
    }
}

/// Q(lambda) as the thesis author's published code updates it: only the
/// taken action's column of the weight matrix moves,
/// `w(:, a) += alpha delta e(:, a)`, while the traces of every column decay
/// by gamma lambda.
///
/// `GKthom/SOM-based-transfer-in-RL`, `Q_learnfromSOM_explore.m` lines
/// 63-77 (the same lines are in `Q_learn.m` 36-53, `Q_learn_plain.m` 30-47
/// and `Q_learn_clustering.m` 49-66, the source-task learners):
/// - `err = R - Q(s, a)` (63-64); `ef = e(:, a)` with `ef(feats == 1) = 1`
///   (67-68): a replacing trace, set in the taken action's column only,
///   for the active features of `s`;
/// - at the goal (`R == p.highreward`, 69-71) `w(:, a) += alpha err ef`
///   without bootstrap, and the episode ends (the traces are zeroed when
///   the next one starts, line 26);
/// - otherwise `err += gamma max_a' Q(s', a')` from the weights before the
///   update (73-74), `w(:, a) += alpha err ef` (75), `e(:, a) = ef` (76),
///   `e = lambda gamma e` (77): all columns decay, none is cut (no Watkins
///   cut: exploratory and advised actions keep the traces).
///
/// So a column's decayed trace is used only when its action is taken
/// again: credit for the reward reaches earlier states only through the
/// steps that took the same action. Eq. 2.7, [`QLambda`], moves every
/// traced weight. Everything else ([`QLambdaParams`]: alpha per feature
/// or shared, the optional Watkins cut, the trace threshold, no bootstrap
/// on `Terminated`, bootstrap then clear on `Truncated`) is [`QLambda`]'s;
/// with one action the two rules are the same.
///
/// It is a type of its own, not a field of [`QLambdaParams`], so every
/// saved [`QLambda`], `Horde` and `BatchHorde` keeps its serialised form:
/// this one serialises exactly as the [`QLambda`] it wraps (validated the
/// same way) and is persisted under its own kind name.
///
/// ```
/// use rl_core::env::EpisodeStatus;
/// use rl_core::features::ActiveFeatures;
/// use rl_core::learner::{ColumnQLambda, Experience, Learner, QLambda, QLambdaParams};
/// use rl_core::value::LinearQ;
///
/// // Three cells in a row, two actions; action 0 then action 1 reaches a +1 goal.
/// let x: Vec<_> = (0..3).map(|i| ActiveFeatures::from_indices(3, [i])).collect::<Result<_, _>>()?;
/// let steps = [(0, 0.0, EpisodeStatus::Running), (1, 1.0, EpisodeStatus::Terminated)];
/// let params = QLambdaParams::new(0.5, 1.0, 1.0)?;
/// let (mut q_col, mut q_all) = (LinearQ::zeros(2, 3)?, LinearQ::zeros(2, 3)?);
/// let mut col = ColumnQLambda::new(params, &q_col);
/// let mut all = QLambda::new(params, &q_all);
/// for (t, &(action, reward, status)) in steps.iter().enumerate() {
///     let e = Experience { x: &x[t], action, reward, x_next: &x[t + 1], status };
///     col.update(&mut q_col, &e)?;
///     all.update(&mut q_all, &e)?;
/// }
/// assert_eq!(q_all.q(&x[0], 0)?, 0.5); // eq. 2.7: the trace of (cell 0, action 0) is credited
/// assert_eq!(q_col.q(&x[0], 0)?, 0.0); // the author's rule: only action 1's column moved
/// assert_eq!(q_col.q(&x[1], 1)?, 0.5);
/// # Ok::<(), rl_core::RlError>(())
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(transparent)]
pub struct ColumnQLambda(QLambda);

impl ColumnQLambda {
    /// A learner for models shaped like `q`, with empty traces.
    pub fn new(params: QLambdaParams, q: &LinearQ) -> Self {
        ColumnQLambda(QLambda::new(params, q))
    }

    /// The hyperparameters.
    pub fn params(&self) -> &QLambdaParams {
        self.0.params()
    }

    /// The current eligibility traces (every column's).
    pub fn traces(&self) -> &SparseTraces {
        self.0.traces()
    }
}

impl Learner for ColumnQLambda {
    fn update(&mut self, q: &mut LinearQ, e: &Experience<'_>) -> Result<f64> {
        self.0.update_reaching(q, e, Reach::TakenColumn)
    }

    fn reset_episode(&mut self) {
        self.0.reset_episode();
    }
}

impl crate::persist::Persist for ColumnQLambda {
    const KIND: &'static str = "rl-core/ColumnQLambda";
    const SCHEMA: u16 = 1;
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::env::EpisodeStatus;
    use proptest::prelude::*;

    fn cell(dim: usize, i: usize) -> ActiveFeatures {
        ActiveFeatures::from_indices(dim, [i]).unwrap()
    }

    /// Two steps in distinct cells with distinct actions, then a third
    /// with the first action again: returns the model after each step.
    fn three_steps(learner: &mut impl Learner) -> Vec<LinearQ> {
        let mut q = LinearQ::zeros(3, 4).unwrap();
        let x: Vec<_> = (0..4).map(|i| cell(4, i)).collect();
        let mut out = Vec::new();
        for (t, (action, reward)) in [(0, -1.0), (1, -1.0), (0, 10.0)].into_iter().enumerate() {
            let e = Experience {
                x: &x[t],
                action,
                reward,
                x_next: &x[t + 1],
                status: EpisodeStatus::Running,
            };
            learner.update(&mut q, &e).unwrap();
            out.push(q.clone());
        }
        out
    }

    #[test]
    fn only_the_taken_column_moves_while_every_trace_decays() {
        let params = QLambdaParams::new(0.5, 0.9, 0.8).unwrap();
        let q0 = LinearQ::zeros(3, 4).unwrap();
        let mut col = ColumnQLambda::new(params, &q0);
        let qs = three_steps(&mut col);
        // Step 2 took action 1: column 0 (traced at step 1) must not move.
        for f in 0..4 {
            assert_eq!(
                qs[1].weights()[qs[1].index(f, 0)],
                qs[0].weights()[qs[0].index(f, 0)]
            );
            assert_eq!(qs[1].weights()[qs[1].index(f, 2)], 0.0);
        }
        // Step 3 took action 0 again: column 0 moved at cells 0 and 2,
        // column 1 did not.
        for f in 0..4 {
            assert_eq!(
                qs[2].weights()[qs[2].index(f, 1)],
                qs[1].weights()[qs[1].index(f, 1)]
            );
        }
        assert_ne!(
            qs[2].weights()[qs[2].index(0, 0)],
            qs[1].weights()[qs[1].index(0, 0)]
        );
        // Traces: (cell 0, a 0) set at step 1 and decayed three times;
        // (cell 1, a 1) set at step 2, decayed twice; (cell 2, a 0) once.
        let gl = 0.9 * 0.8;
        let t = col.traces();
        assert!((t.get(q0.index(0, 0)) - gl * gl * gl).abs() < 1e-15);
        assert!((t.get(q0.index(1, 1)) - gl * gl).abs() < 1e-15);
        assert!((t.get(q0.index(2, 0)) - gl).abs() < 1e-15);
        assert_eq!(t.len(), 3);

        // Eq. 2.7 differs exactly there: step 2 moved column 0.
        let mut all = QLambda::new(params, &q0);
        let qa = three_steps(&mut all);
        assert_ne!(
            qa[1].weights()[qa[1].index(0, 0)],
            qa[0].weights()[qa[0].index(0, 0)]
        );
    }

    #[test]
    fn goal_step_has_no_bootstrap_and_clears_the_traces() {
        let params = QLambdaParams::new(0.5, 0.9, 0.9).unwrap();
        let mut q = LinearQ::from_weights(2, 2, vec![0.0, 0.0, 7.0, 7.0]).unwrap();
        let mut col = ColumnQLambda::new(params, &q);
        let (x, x2) = (cell(2, 0), cell(2, 1));
        let e = Experience {
            x: &x,
            action: 1,
            reward: 100.0,
            x_next: &x2,
            status: EpisodeStatus::Terminated,
        };
        assert_eq!(col.update(&mut q, &e).unwrap(), 100.0); // r - Q(s, a), no gamma max Q(s')
        assert_eq!(q.q(&x, 1).unwrap(), 50.0);
        assert!(col.traces().is_empty());
    }

    #[test]
    fn one_action_makes_the_rules_equal_and_the_form_is_qlambdas() {
        let params = QLambdaParams::new(0.3, 0.9, 0.9).unwrap();
        let mut qc = LinearQ::zeros(1, 5).unwrap();
        let mut qa = qc.clone();
        let (mut col, mut all) = (ColumnQLambda::new(params, &qc), QLambda::new(params, &qa));
        for t in 0..4 {
            let (x, x2) = (cell(5, t), cell(5, t + 1));
            let status = if t == 3 {
                EpisodeStatus::Terminated
            } else {
                EpisodeStatus::Running
            };
            let e = Experience {
                x: &x,
                action: 0,
                reward: t as f64,
                x_next: &x2,
                status,
            };
            assert_eq!(
                col.update(&mut qc, &e).unwrap(),
                all.update(&mut qa, &e).unwrap()
            );
        }
        assert_eq!(qc, qa);
        let cfg = bincode::config::standard();
        let (bc, ba) = (
            bincode::serde::encode_to_vec(&col, cfg).unwrap(),
            bincode::serde::encode_to_vec(&all, cfg).unwrap(),
        );
        assert_eq!(bc, ba);
        let back =
            crate::persist::from_bytes::<ColumnQLambda>(&crate::persist::to_bytes(&col).unwrap());
        assert_eq!(back.unwrap(), col);
    }

    proptest! {
        /// The rule's invariant, step by step over random episodes: every
        /// weight outside the taken action's column is bit-for-bit
        /// unchanged; each weight of that column moves by
        /// `step * e(i, a)` with the trace just set; and afterwards every
        /// trace is the decayed (gamma lambda) trace before the step, with
        /// the taken column's active features replaced by 1, or dropped
        /// below the threshold (all cleared when the episode ends).
        #[test]
        fn updates_stay_in_the_taken_column_and_traces_decay(
            actions in 1usize..5,
            steps in proptest::collection::vec((0usize..6, 0usize..6, 0usize..5, -5.0f64..5.0, 0u8..10), 1..40),
            lambda in 0.0f64..=1.0,
        ) {
            let (dim, gamma) = (6, 0.9);
            let params = QLambdaParams::new(0.3, gamma, lambda).unwrap();
            let mut q = LinearQ::zeros(actions, dim).unwrap();
            let mut col = ColumnQLambda::new(params, &q);
            for (f1, f2, a, r, end) in steps {
                let a = a % actions;
                let x = ActiveFeatures::from_indices(dim, [f1, (f1 + 1) % dim]).unwrap();
                let x2 = cell(dim, f2);
                let status = match end {
                    0 => EpisodeStatus::Terminated,
                    1 => EpisodeStatus::Truncated,
                    _ => EpisodeStatus::Running,
                };
                let before = q.clone();
                let mut expected: Vec<f64> = (0..q.weights().len()).map(|i| col.traces().get(i)).collect();
                for &i in x.indices() {
                    expected[q.index(i as usize, a)] = 1.0;
                }
                let delta = col.update(&mut q, &Experience { x: &x, action: a, reward: r, x_next: &x2, status }).unwrap();
                let step = 0.3 * delta;
                for (i, (&w, &w0)) in q.weights().iter().zip(before.weights()).enumerate() {
                    if i % actions == a {
                        prop_assert!((w - (w0 + step * expected[i])).abs() <= 1e-12 * (1.0 + w0.abs()));
                    } else {
                        prop_assert_eq!(w.to_bits(), w0.to_bits());
                    }
                }
                for (i, &e) in expected.iter().enumerate() {
                    let got = col.traces().get(i);
                    let want = e * (gamma * lambda);
                    if status.is_done() || want < QLambdaParams::DEFAULT_TRACE_THRESHOLD {
                        prop_assert_eq!(got, 0.0);
                    } else {
                        prop_assert!((got - want).abs() <= 1e-15);
                    }
                }
            }
        }
    }
}
