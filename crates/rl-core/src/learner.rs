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

impl Learner for QLambda {
    fn update(&mut self, q: &mut LinearQ, e: &Experience<'_>) -> Result<f64> {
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
        if e.status.is_done() {
            self.traces.apply(q.weights_mut(), step)?; // eq. 2.7
            self.traces.clear();
        } else {
            // Eq. 2.7 and 2.8 in one pass over the eligible weights.
            self.traces.apply_and_advance(q.weights_mut(), step)?;
        }
        Ok(delta)
    }

    fn reset_episode(&mut self) {
        self.traces.clear();
    }
}
