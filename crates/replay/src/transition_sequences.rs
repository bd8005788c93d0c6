//! Transition-sequence replay (thesis section 4.3): track Theta_b and
//! Theta_t, keep the library L (Alg. 3), build virtual sequences (Alg. 4),
//! replay them (Alg. 5).
//!
//! Timing, where the thesis is silent:
//! - both Theta_b (eq. 4.1) and the Theta_t window (eq. 4.2) index from the
//!   episode's first transition (`S(0 : j)`), so they are emptied at the end
//!   of every episode; a sequence never spans two episodes (it would not be
//!   a trajectory);
//! - a Theta_t is snapshot the moment a high reward is observed and offered
//!   to L at once (Alg. 3);
//! - virtual sequences are built once per episode, in
//!   [`Replay::end_episode`], from that episode's Theta_b ("once the
//!   transition sequence Theta_b is available"), and L_v persists across
//!   episodes, capped at `n_v`;
//! - [`Replay::replay`] replays L_v (oldest first) and then, unless
//!   disabled, L ("sequences in L are also replayed from time to time",
//!   section 4.3.3) until the budget is spent.

use crate::budget::{Replay, ReplayBudget, ReplayReport};
use crate::error::{ReplayError, Result};
use crate::library::SequenceLibrary;
use crate::sequence::{HighReward, HighRewardRule, Sequence};
use crate::transition::StoredTransition;
use crate::virtual_sequences::{Intersect, VirtualLibrary};
use rl_core::LinearQ;
use rl_core::learner::QLearning;
use rl_core::seed::RlRng;
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;
use std::sync::Arc;

/// The order in which a sequence's transitions are replayed.
///
/// ```
/// use replay::ReplayOrder;
/// assert_eq!(ReplayOrder::default(), ReplayOrder::Forward);
/// ```
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum ReplayOrder {
    /// Algorithm 5 as written: `j = 1 .. n_sar`, first transition to last,
    /// sequences in library order. One pass moves the reward's effect one
    /// transition back per pass (the update of `s_j` reads `Q(s_{j+1})`
    /// before `s_{j+1}` is updated in the same pass); repeated passes over
    /// episodes carry it further.
    #[default]
    Forward,
    /// Last transition to first (an extension, not the thesis's order): one
    /// pass carries the reward back along the whole sequence.
    Backward,
}

/// Checked hyperparameters of [`TransitionSequenceReplay`].
///
/// ```
/// use replay::TransitionSequenceParams;
/// let p = TransitionSequenceParams::thesis_default();
/// assert_eq!((p.m_b(), p.m_t(), p.n_v()), (1000, 1000, 50));
/// assert!(TransitionSequenceParams::new(0, 10, 5).is_err());
/// # Ok::<(), replay::ReplayError>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TransitionSequenceParams {
    m_b: usize,
    m_t: usize,
    n_v: usize,
    l: usize,
    tau: f64,
    high_reward: HighReward,
    order: ReplayOrder,
    replay_library: bool,
}

impl TransitionSequenceParams {
    /// `m_b`, `m_t`, `n_v >= 1`; `l = n_v` (the thesis requires
    /// `n_v <= l` and gives no `l`), `tau = 1` (section 4.4.1), high reward
    /// `>= 100` (the thesis's goal reward), forward order (Alg. 5), L
    /// replayed after L_v.
    pub fn new(m_b: usize, m_t: usize, n_v: usize) -> Result<Self> {
        rl_core::params::nonzero("m_b", m_b)?;
        rl_core::params::nonzero("m_t", m_t)?;
        rl_core::params::nonzero("n_v", n_v)?;
        Ok(TransitionSequenceParams {
            m_b,
            m_t,
            n_v,
            l: n_v,
            tau: 1.0,
            high_reward: HighReward::AtLeast(100.0),
            order: ReplayOrder::Forward,
            replay_library: true,
        })
    }

    /// The thesis's default memory parameters: `m_b = m_t = 1000`,
    /// `n_v = 50` (Table 4.1 "default", Fig. 4.5).
    pub fn thesis_default() -> Self {
        TransitionSequenceParams {
            m_b: 1000,
            m_t: 1000,
            n_v: 50,
            l: 50,
            tau: 1.0,
            high_reward: HighReward::AtLeast(100.0),
            order: ReplayOrder::Forward,
            replay_library: true,
        }
    }

    /// Library size `l >= n_v`.
    pub fn l(mut self, l: usize) -> Result<Self> {
        if l < self.n_v {
            return Err(rl_core::ParamError::OutOfRange {
                name: "library size l",
                range: "[n_v, inf)",
                value: l as f64,
            }
            .into());
        }
        self.l = l;
        Ok(self)
    }

    /// Library exclusivity tau (finite, `> 0`).
    pub fn tau(mut self, tau: f64) -> Result<Self> {
        SequenceLibrary::<()>::new(tau, 1)?;
        self.tau = tau;
        Ok(self)
    }

    /// What counts as a high reward.
    pub fn high_reward(mut self, rule: HighReward) -> Result<Self> {
        HighRewardRule::new(rule)?;
        self.high_reward = rule;
        Ok(self)
    }

    /// The order of replay within a sequence.
    pub fn order(mut self, order: ReplayOrder) -> Self {
        self.order = order;
        self
    }

    /// Whether L is replayed after L_v.
    pub fn replay_library(mut self, on: bool) -> Self {
        self.replay_library = on;
        self
    }

    /// Length of Theta_b.
    pub fn m_b(&self) -> usize {
        self.m_b
    }
    /// Maximum length of a Theta_t.
    pub fn m_t(&self) -> usize {
        self.m_t
    }
    /// Maximum size of L_v.
    pub fn n_v(&self) -> usize {
        self.n_v
    }
    /// Maximum size of L.
    pub fn get_l(&self) -> usize {
        self.l
    }
    /// Exclusivity of L.
    pub fn get_tau(&self) -> f64 {
        self.tau
    }

    fn validate(self) -> Result<Self> {
        let p = TransitionSequenceParams::new(self.m_b, self.m_t, self.n_v)?
            .l(self.l)?
            .tau(self.tau)?
            .high_reward(self.high_reward)?
            .order(self.order)
            .replay_library(self.replay_library);
        Ok(p)
    }
}

/// Transition-sequence replay with intersection rule `M`
/// ([`ExactState`](crate::ExactState) for tabular states,
/// [`SameFeatures`](crate::SameFeatures), or
/// [`WithinTolerance`](crate::WithinTolerance)).
///
/// ```
/// use replay::{ExactState, Replay, ReplayBudget, StoredTransition, TransitionSequenceParams, TransitionSequenceReplay};
/// use rl_core::{EpisodeStatus, LinearQ};
/// use rl_core::features::{FeatureMap, Tabular};
/// use rl_core::learner::QLearning;
///
/// let f = Tabular::new(6)?;
/// let step = |s: usize, s2: usize, r: f64| StoredTransition::new(s, f.features(&s).unwrap(), 1, r, s2, f.features(&s2).unwrap(), EpisodeStatus::Running).unwrap();
/// let mut ts = TransitionSequenceReplay::new(TransitionSequenceParams::new(10, 10, 5)?, ExactState)?;
/// // Episode 1 passes 2 -> 3 -> 5 and gets the high reward on reaching 5.
/// for (s, s2, r) in [(2, 3, -10.0), (3, 5, 100.0)] { ts.observe(step(s, s2, r), r)?; }
/// ts.end_episode()?;
/// // Episode 2 walks 0 -> 1 -> 3 -> 4: it meets the stored sequence at 3.
/// for (s, s2) in [(0, 1), (1, 3), (3, 4)] { ts.observe(step(s, s2, -10.0), -10.0)?; }
/// ts.end_episode()?;
/// let v = ts.virtual_library().iter().last().unwrap();
/// let states: Vec<usize> = v.iter().map(|t| t.state).collect();
/// assert_eq!(states, vec![0, 1, 3]); // 0 -> 1 -> 3, then 3 -> 5 (+100)
/// let mut q = LinearQ::zeros(2, 6)?;
/// let report = ts.replay(&mut q, &QLearning::new(0.3, 0.9)?, ReplayBudget::Exhaust, &mut rl_core::seed::Seed::root(0).rng())?;
/// assert!(report.updates > 0);
/// # Ok::<(), replay::ReplayError>(())
/// ```
#[derive(Debug, Clone)]
pub struct TransitionSequenceReplay<S, M> {
    params: TransitionSequenceParams,
    matcher: M,
    /// The episode's last `max(m_b, m_t)` transitions with their |delta|;
    /// Theta_b is its last `m_b`, a Theta_t its last `m_t`.
    window: VecDeque<(StoredTransition<S>, f64)>,
    high: HighRewardRule,
    library: SequenceLibrary<S>,
    virtuals: VirtualLibrary<S>,
}

impl<S: Clone, M: Intersect<S>> TransitionSequenceReplay<S, M> {
    /// An empty strategy.
    pub fn new(params: TransitionSequenceParams, matcher: M) -> Result<Self> {
        let params = params.validate()?;
        Ok(TransitionSequenceReplay {
            window: VecDeque::with_capacity(params.m_b.max(params.m_t).min(1 << 16)),
            high: HighRewardRule::new(params.high_reward)?,
            library: SequenceLibrary::new(params.tau, params.l)?,
            virtuals: VirtualLibrary::new(params.n_v)?,
            params,
            matcher,
        })
    }

    fn window_cap(&self) -> usize {
        self.params.m_b.max(self.params.m_t)
    }

    /// The library L.
    pub fn library(&self) -> &SequenceLibrary<S> {
        &self.library
    }

    /// The library L_v of virtual sequences.
    pub fn virtual_library(&self) -> &VirtualLibrary<S> {
        &self.virtuals
    }

    /// The hyperparameters.
    pub fn params(&self) -> &TransitionSequenceParams {
        &self.params
    }

    /// Transitions of the current episode held (at most `max(m_b, m_t)`).
    pub fn window_len(&self) -> usize {
        self.window.len()
    }

    /// Number of transitions a [`ReplayBudget::Exhaust`] call replays now.
    pub fn exhaust_len(&self) -> usize {
        let v: usize = self.virtuals.iter().map(|v| v.len()).sum();
        let l: usize = if self.params.replay_library {
            self.library.iter().map(Sequence::len).sum()
        } else {
            0
        };
        v + l
    }
}

fn replay_slice<'a, S: 'a>(
    it: impl DoubleEndedIterator<Item = &'a StoredTransition<S>>,
    order: ReplayOrder,
    q: &mut LinearQ,
    learner: &QLearning,
    remaining: &mut Option<usize>,
    report: &mut ReplayReport,
) -> Result<()> {
    let mut apply = |t: &StoredTransition<S>| -> Result<bool> {
        if *remaining == Some(0) {
            return Ok(false);
        }
        // Eq. 4.7: the standard Q-learning update, unweighted.
        report.add(learner.update_weighted(q, &t.experience(), 1.0)?);
        if let Some(r) = remaining.as_mut() {
            *r -= 1;
        }
        Ok(true)
    };
    match order {
        ReplayOrder::Forward => {
            for t in it {
                if !apply(t)? {
                    break;
                }
            }
        }
        ReplayOrder::Backward => {
            for t in it.rev() {
                if !apply(t)? {
                    break;
                }
            }
        }
    }
    Ok(())
}

impl<S: Clone, M: Intersect<S>> Replay<S> for TransitionSequenceReplay<S, M> {
    /// Appends the transition to the episode's window; on a high reward,
    /// snapshots the last `m_t` transitions with their |delta| as a new
    /// Theta_t and offers it to L (Alg. 3). The transition must continue
    /// the episode's trajectory (its features equal the previous next
    /// features); call `end_episode` between episodes.
    fn observe(&mut self, transition: StoredTransition<S>, td_error: f64) -> Result<()> {
        transition.check()?;
        if !td_error.is_finite() {
            return Err(rl_core::RlError::NonFinite {
                what: "TD error",
                value: td_error,
            }
            .into());
        }
        if let Some((last, _)) = self.window.back()
            && last.x_next != transition.x
        {
            return Err(ReplayError::InvalidSequence(
                "transition does not continue the episode's trajectory (call end_episode between episodes)",
            ));
        }
        let high = self.high.observe(transition.reward);
        if self.window.len() == self.window_cap() {
            self.window.pop_front();
        }
        self.window.push_back((transition, td_error.abs()));
        if high {
            let start = self.window.len().saturating_sub(self.params.m_t);
            // Alg. 3 lines 6-10 decided before copying Theta_t: a rejected
            // sequence (the common case with tau = 1) costs no clone.
            let w_new = self
                .window
                .range(start..)
                .map(|(_, d)| *d)
                .fold(0.0, f64::max);
            if self.library.would_admit(w_new) {
                let (ts, tds): (Vec<_>, Vec<_>) = self.window.range(start..).cloned().unzip();
                self.library.offer(Sequence::new(ts, tds)?);
            }
        }
        Ok(())
    }

    /// Builds virtual sequences from this episode's Theta_b (Alg. 4) and
    /// empties the window.
    fn end_episode(&mut self) -> Result<()> {
        let mut window = std::mem::take(&mut self.window);
        let start = window.len().saturating_sub(self.params.m_b);
        if !self.library.is_empty() && start < window.len() {
            let theta_b: Arc<[StoredTransition<S>]> =
                window.drain(start..).map(|(t, _)| t).collect();
            self.virtuals
                .construct(&theta_b, &self.library, &self.matcher);
        }
        window.clear();
        self.window = window;
        Ok(())
    }

    /// Algorithm 5: replays every sequence of L_v (oldest first), then of L
    /// (oldest first) if enabled, each in [`ReplayOrder`], until the budget
    /// is spent. [`ReplayBudget::Exhaust`] replays each sequence once.
    fn replay(
        &mut self,
        q: &mut LinearQ,
        learner: &QLearning,
        budget: ReplayBudget,
        _rng: &mut RlRng,
    ) -> Result<ReplayReport> {
        let mut remaining = budget.limit();
        let mut report = ReplayReport::default();
        let order = self.params.order;
        for v in self.virtuals.iter() {
            replay_slice(v.iter(), order, q, learner, &mut remaining, &mut report)?;
        }
        if self.params.replay_library {
            for s in self.library.iter() {
                replay_slice(
                    s.transitions().iter(),
                    order,
                    q,
                    learner,
                    &mut remaining,
                    &mut report,
                )?;
            }
        }
        Ok(report)
    }
}

impl<S: Serialize, M: Serialize> Serialize for TransitionSequenceReplay<S, M> {
    fn serialize<Se: serde::Serializer>(&self, s: Se) -> std::result::Result<Se::Ok, Se::Error> {
        #[derive(Serialize)]
        struct Borrowed<'a, S: Serialize, M: Serialize> {
            params: &'a TransitionSequenceParams,
            matcher: &'a M,
            window: &'a VecDeque<(StoredTransition<S>, f64)>,
            high: &'a HighRewardRule,
            library: &'a SequenceLibrary<S>,
            virtuals: &'a VirtualLibrary<S>,
        }
        Borrowed {
            params: &self.params,
            matcher: &self.matcher,
            window: &self.window,
            high: &self.high,
            library: &self.library,
            virtuals: &self.virtuals,
        }
        .serialize(s)
    }
}

impl<'de, S: DeserializeOwned + Clone, M: DeserializeOwned + Intersect<S>> Deserialize<'de>
    for TransitionSequenceReplay<S, M>
{
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        #[derive(Deserialize)]
        #[serde(bound(deserialize = "S: DeserializeOwned, M: DeserializeOwned"))]
        struct Raw<S, M> {
            params: TransitionSequenceParams,
            matcher: M,
            window: VecDeque<(StoredTransition<S>, f64)>,
            high: HighRewardRule,
            library: SequenceLibrary<S>,
            virtuals: VirtualLibrary<S>,
        }
        let r = Raw::<S, M>::deserialize(d)?;
        let build = || -> Result<Self> {
            let mut ts = TransitionSequenceReplay::new(r.params, r.matcher)?;
            let corrupt = |what: &str| {
                Err(ReplayError::Corrupt(format!(
                    "transition-sequence replay: {what}"
                )))
            };
            if r.high.rule() != ts.params.high_reward {
                return corrupt("high-reward rule differs from the parameters");
            }
            if r.library.tau() != ts.params.tau || r.library.capacity() != ts.params.l {
                return corrupt("library parameters differ");
            }
            if r.virtuals.capacity() != ts.params.n_v {
                return corrupt("virtual library size differs");
            }
            if r.window.len() > ts.window_cap() {
                return corrupt("window longer than max(m_b, m_t)");
            }
            for (t, d) in &r.window {
                t.check()?;
                if !(d.is_finite() && *d >= 0.0) {
                    return corrupt("window |TD error| not finite and non-negative");
                }
            }
            let w: Vec<StoredTransition<S>> = r.window.iter().map(|(t, _)| t.clone()).collect();
            crate::sequence::check_feature_chain(&w)?;
            ts.window = r.window;
            ts.high = r.high;
            ts.library = r.library;
            ts.virtuals = r.virtuals;
            Ok(ts)
        };
        build().map_err(serde::de::Error::custom)
    }
}
