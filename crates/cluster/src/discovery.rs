//! Auxiliary-task discovery (thesis Algorithm 2).
//!
//! The agent learns a primary task given as a feature pattern psi. Every
//! environment feature vector it senses is clustered by Algorithm 1; every
//! new cluster becomes an auxiliary task whose goal is that cluster, with a
//! freshly seeded (zero) value function in the Horde, learned off policy from
//! the same behaviour as the primary task. When the agent later meets one of
//! these tasks, it has a prior.

use crate::adaptive::{AdaptiveClustering, Assignment, ClusterParams};
use crate::error::Result;
use crate::pattern::FeaturePattern;
use rl_core::env::{EpisodeStatus, Events, Transition};
use rl_core::features::ActiveFeatures;
use rl_core::horde::{BehaviourStep, Demon, Horde};
use rl_core::learner::QLambdaParams;
use rl_core::task::{GoalRewards, Task};
use rl_core::value::LinearQ;
use serde::{Deserialize, Serialize};

/// What the Horde's tasks see of a state: the environment feature vector
/// and the cluster Algorithm 1 assigned it to when it was sensed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Sensed {
    /// The environment feature vector F_e.
    pub fe: Vec<f64>,
    /// The cluster it joined or seeded.
    pub cluster: usize,
}

/// When an observation counts as reaching an auxiliary task's goal.
///
/// Alg. 2 tests `F_e == phi` with `phi` the cluster's centroid; a centroid
/// of binary features is fractional, so the test needs a reading.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum GoalRule {
    /// `F_e` equals the centroid rounded to the nearest binary pattern
    /// (each element on iff its mean is at least 0.5), re-read after every
    /// update of the centroid. The closest reading of `F_e == phi`.
    #[default]
    RoundedCentroid,
    /// `F_e` was assigned to the cluster by Algorithm 1 when it was sensed.
    Member,
}

/// A task of the discovery Horde.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum DiscoveredTask {
    /// The primary task: reach a state whose features match `psi`.
    Primary {
        /// The goal pattern psi (may contain don't-cares).
        psi: FeaturePattern,
        /// Its rewards.
        rewards: GoalRewards,
    },
    /// An auxiliary task found by clustering.
    Auxiliary {
        /// The cluster that defines the goal.
        cluster: usize,
        /// The goal pattern phi (the rounded centroid).
        phi: FeaturePattern,
        /// How the goal is tested.
        rule: GoalRule,
        /// Its rewards (the primary task's, per section 3.5).
        rewards: GoalRewards,
    },
}

impl DiscoveredTask {
    /// The auxiliary task's cluster, `None` for the primary task.
    pub fn cluster(&self) -> Option<usize> {
        match self {
            DiscoveredTask::Primary { .. } => None,
            DiscoveredTask::Auxiliary { cluster, .. } => Some(*cluster),
        }
    }

    fn rewards(&self) -> GoalRewards {
        match self {
            DiscoveredTask::Primary { rewards, .. } | DiscoveredTask::Auxiliary { rewards, .. } => {
                *rewards
            }
        }
    }
}

impl Task<Sensed> for DiscoveredTask {
    fn reward(&self, t: &Transition<'_, Sensed>) -> f64 {
        self.rewards().score(self.is_goal(t.next_state), t.events)
    }

    fn is_goal(&self, s: &Sensed) -> bool {
        match self {
            DiscoveredTask::Primary { psi, .. } => psi.matches(&s.fe),
            DiscoveredTask::Auxiliary {
                cluster, phi, rule, ..
            } => match rule {
                GoalRule::RoundedCentroid => phi.matches(&s.fe),
                GoalRule::Member => s.cluster == *cluster,
            },
        }
    }
}

/// Parameters of Algorithm 2.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DiscoveryParams {
    /// Algorithm 1's tolerance and seed variance.
    pub clustering: ClusterParams,
    /// Q(lambda) parameters shared by the primary and auxiliary tasks.
    pub learning: QLambdaParams,
    /// Rewards of every task (high at the goal, low otherwise).
    pub rewards: GoalRewards,
    /// When an observation reaches an auxiliary goal.
    pub goal_rule: GoalRule,
    /// Learn at most this many auxiliary tasks (section 3.5's suggestion
    /// for when clusters are many). `None`: learn all.
    pub max_auxiliary: Option<usize>,
}

/// One behaviour step as Algorithm 2 sees it: the state the tasks saw,
/// its features, the action, the next environment-feature vector (which
/// Algorithm 1 clusters) and features, the step's events and the
/// environment's status.
#[derive(Debug, Clone, Copy)]
pub struct SensedStep<'a> {
    /// The state the action was taken in, as the previous step returned it.
    pub state: &'a Sensed,
    /// Active features of `state`.
    pub x: &'a ActiveFeatures,
    /// The action taken.
    pub action: usize,
    /// The environment features of the next state.
    pub next_fe: &'a [f64],
    /// Active features of the next state.
    pub x_next: &'a ActiveFeatures,
    /// What happened during the step (a bump).
    pub events: Events,
    /// The environment's status after the step.
    pub status: EpisodeStatus,
}

/// The result of one step of Algorithm 2.
#[derive(Debug, Clone, PartialEq)]
pub struct DiscoveryStep {
    /// The next state as the tasks see it (pass it back as `state` next step).
    pub next: Sensed,
    /// What Algorithm 1 did with the new observation.
    pub assignment: Assignment,
    /// Horde index of the auxiliary task created this step, if any (`None`
    /// under [`AuxiliaryLearning::Frozen`]: a frozen task is not in the
    /// Horde).
    pub new_task: Option<usize>,
    /// The primary task's goal was reached: the behaviour episode ends.
    pub primary_reached: bool,
}

/// Algorithm 2: a primary task, Algorithm 1 over the environment features,
/// and one auxiliary task per discovered cluster, all in one Horde.
///
/// ```
/// use cluster::adaptive::ClusterParams;
/// use cluster::discovery::{AuxiliaryTaskDiscovery, DiscoveryParams, GoalRule, SensedStep};
/// use cluster::pattern::{FeaturePattern, Want};
/// use rl_core::prelude::*;
///
/// let params = DiscoveryParams {
///     clustering: ClusterParams::new(1.0, 0.1)?,
///     learning: QLambdaParams::new(0.3, 0.9, 0.9)?,
///     rewards: GoalRewards::NAVIGATION,
///     goal_rule: GoalRule::RoundedCentroid,
///     max_auxiliary: None,
/// };
/// // Two environment features; the primary task wants the second one on.
/// let psi = FeaturePattern::new(vec![Want::DontCare, Want::On]);
/// let (dim, actions) = (10, 3);
/// let start = [0.0, 0.0];
/// let mut agent = AuxiliaryTaskDiscovery::new(psi, actions, dim, params, &start)?;
/// let x = ActiveFeatures::from_indices(dim, [0])?;
/// let x2 = ActiveFeatures::from_indices(dim, [1])?;
/// let s = agent.start_episode(&start)?;
/// let step = agent.observe(&SensedStep {
///     state: &s, x: &x, action: 1, next_fe: &[1.0, 0.0], x_next: &x2,
///     events: Events::NONE, status: EpisodeStatus::Running,
/// })?;
/// assert!(step.assignment.seeded);        // a new kind of place...
/// assert_eq!(agent.horde().len(), 3);     // ...primary + 2 auxiliary tasks
/// # Ok::<(), cluster::ClusterError>(())
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AuxiliaryTaskDiscovery {
    params: DiscoveryParams,
    clustering: AdaptiveClustering,
    horde: Horde<DiscoveredTask>,
    /// Clusters whose task was dropped by the cap; never re-added.
    dropped: Vec<usize>,
    /// Whether the auxiliary tasks learn.
    #[serde(default)]
    learning: AuxiliaryLearning,
    /// The auxiliary tasks under [`AuxiliaryLearning::Frozen`]: kept out of
    /// the Horde, so that no update reaches them.
    #[serde(default)]
    frozen: Vec<Demon<DiscoveredTask>>,
}

/// Whether the auxiliary tasks learn from the behaviour.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum AuxiliaryLearning {
    /// Algorithm 2: every auxiliary task is updated off policy at every
    /// step.
    #[default]
    OffPolicy,
    /// The published code's defect (`Q_lambda.m` lines 86-111): the
    /// auxiliary update multiplies its TD error by a trace taken from
    /// `poss_e` (line 95), which is zero and stays zero (line 96, which
    /// would mark the active features, is commented out), so the auxiliary
    /// weights never change from their initial values. Reproduced only to
    /// show which published numbers rest on it.
    Frozen,
}

impl AuxiliaryTaskDiscovery {
    /// The primary task is demon 0. `first_fe`, the features of the first
    /// state sensed, seeds the first cluster (Alg. 2 starts with k = 1).
    pub fn new(
        psi: FeaturePattern,
        num_actions: usize,
        dim: usize,
        params: DiscoveryParams,
        first_fe: &[f64],
    ) -> Result<Self> {
        if let Some(cap) = params.max_auxiliary {
            rl_core::params::nonzero("max_auxiliary", cap)?;
        }
        if psi.len() != first_fe.len() {
            return Err(rl_core::DimensionError {
                what: "primary pattern psi",
                expected: first_fe.len(),
                actual: psi.len(),
            }
            .into());
        }
        let mut horde = Horde::new(num_actions, dim)?;
        horde.add(
            DiscoveredTask::Primary {
                psi,
                rewards: params.rewards,
            },
            params.learning,
        )?;
        let clustering = AdaptiveClustering::new(first_fe.len(), params.clustering)?;
        let mut agent = AuxiliaryTaskDiscovery {
            params,
            clustering,
            horde,
            dropped: Vec::new(),
            learning: AuxiliaryLearning::OffPolicy,
            frozen: Vec::new(),
        };
        agent.sense(first_fe)?;
        Ok(agent)
    }

    /// The same agent with the auxiliary tasks learning as `learning` says
    /// (tasks already discovered included).
    ///
    /// ```
    /// use cluster::adaptive::ClusterParams;
    /// use cluster::discovery::{AuxiliaryLearning, AuxiliaryTaskDiscovery, DiscoveryParams, GoalRule, SensedStep};
    /// use cluster::pattern::{FeaturePattern, Want};
    /// use rl_core::prelude::*;
    ///
    /// let params = DiscoveryParams {
    ///     clustering: ClusterParams::new(1.0, 0.1)?,
    ///     learning: QLambdaParams::new(0.3, 0.9, 0.9)?,
    ///     rewards: GoalRewards::NAVIGATION,
    ///     goal_rule: GoalRule::RoundedCentroid,
    ///     max_auxiliary: None,
    /// };
    /// let psi = FeaturePattern::new(vec![Want::DontCare, Want::On]);
    /// let start = [0.0, 0.0];
    /// let mut agent = AuxiliaryTaskDiscovery::new(psi, 3, 10, params, &start)?
    ///     .with_auxiliary_learning(AuxiliaryLearning::Frozen)?;
    /// let (x, x2) = (ActiveFeatures::from_indices(10, [0])?, ActiveFeatures::from_indices(10, [1])?);
    /// let s = agent.start_episode(&start)?;
    /// agent.observe(&SensedStep {
    ///     state: &s, x: &x, action: 1, next_fe: &[1.0, 0.0], x_next: &x2,
    ///     events: Events::NONE, status: EpisodeStatus::Running,
    /// })?;
    /// assert_eq!(agent.horde().len(), 1); // only the primary task learns...
    /// assert!(agent.prior(0).unwrap().weights().iter().all(|&w| w == 0.0)); // ...not cluster 0's
    /// assert!(agent.primary().q.weights().iter().any(|&w| w != 0.0));
    /// # Ok::<(), cluster::ClusterError>(())
    /// ```
    pub fn with_auxiliary_learning(mut self, learning: AuxiliaryLearning) -> Result<Self> {
        if learning == self.learning {
            return Ok(self);
        }
        match learning {
            AuxiliaryLearning::Frozen => {
                self.frozen.extend(self.horde.demons()[1..].iter().cloned());
                self.horde.retain(|d| d.task.cluster().is_none());
            }
            AuxiliaryLearning::OffPolicy => {
                for d in std::mem::take(&mut self.frozen) {
                    self.horde
                        .add_with_values(d.task, d.q, self.params.learning)?;
                }
            }
        }
        self.learning = learning;
        Ok(self)
    }

    /// Whether the auxiliary tasks learn.
    pub fn auxiliary_learning(&self) -> AuxiliaryLearning {
        self.learning
    }

    /// Every auxiliary demon, learning or frozen.
    fn auxiliary_demons(&self) -> impl Iterator<Item = &Demon<DiscoveredTask>> {
        self.horde.demons()[1..].iter().chain(&self.frozen)
    }

    /// Every auxiliary demon, mutably.
    fn auxiliary_demons_mut(&mut self) -> impl Iterator<Item = &mut Demon<DiscoveredTask>> {
        self.horde.demons_mut()[1..]
            .iter_mut()
            .chain(self.frozen.iter_mut())
    }

    /// The primary task's values, to set them (for example to random
    /// initial weights). Their shape must not change: the next update
    /// reports a dimension error if it does.
    pub fn primary_values_mut(&mut self) -> &mut LinearQ {
        &mut self.horde.demons_mut()[0].q
    }

    /// The values of `cluster`'s auxiliary task, to set them (for example
    /// to random initial weights); `None` if it has no task.
    pub fn auxiliary_values_mut(&mut self, cluster: usize) -> Option<&mut LinearQ> {
        self.auxiliary_demons_mut()
            .find(|d| d.task.cluster() == Some(cluster))
            .map(|d| &mut d.q)
    }

    /// Clusters `fe` (Algorithm 1) and adds a task for a new cluster.
    fn sense(&mut self, fe: &[f64]) -> Result<(Assignment, Option<usize>)> {
        let a = self.clustering.observe(fe)?;
        let centroid = self.clustering.cluster(a.cluster)?.mean();
        let phi = FeaturePattern::rounded(centroid);
        if a.seeded {
            let task = DiscoveredTask::Auxiliary {
                cluster: a.cluster,
                phi,
                rule: self.params.goal_rule,
                rewards: self.params.rewards,
            };
            if self.learning == AuxiliaryLearning::Frozen {
                let q = LinearQ::zeros(self.horde.num_actions(), self.horde.dim())?;
                let learner = rl_core::learner::QLambda::new(self.params.learning, &q);
                self.frozen.push(Demon {
                    task,
                    q,
                    learner,
                    last_td_error: 0.0,
                    abs_td_error_sum: 0.0,
                    updates: 0,
                });
                return Ok((a, None));
            }
            let index = self.horde.add(task, self.params.learning)?;
            return Ok((a, Some(index)));
        }
        // The winner's centroid moved: its goal pattern may have too.
        for d in self.auxiliary_demons_mut() {
            if let DiscoveredTask::Auxiliary {
                cluster, phi: p, ..
            } = &mut d.task
            {
                if *cluster == a.cluster {
                    *p = phi;
                    break;
                }
            }
        }
        Ok((a, None))
    }

    /// The state the tasks see for `fe` at the start of an episode, without
    /// clustering it (the published code clusters the observation after
    /// each step only, `Q_lambda.m` line 119): its cluster is the nearest
    /// one.
    pub fn start_episode_unclustered(&mut self, fe: &[f64]) -> Result<Sensed> {
        let cluster = self.clustering.nearest(fe)?.unwrap_or(0);
        Ok(Sensed {
            fe: fe.to_vec(),
            cluster,
        })
    }

    /// The state the tasks see for `fe` at the start of an episode: `fe`
    /// is clustered like any other observation.
    pub fn start_episode(&mut self, fe: &[f64]) -> Result<Sensed> {
        let (a, _) = self.sense(fe)?;
        Ok(Sensed {
            fe: fe.to_vec(),
            cluster: a.cluster,
        })
    }

    /// One step of Algorithm 2 (lines 6-24): cluster the new observation,
    /// seed a task for a new cluster, and update every task off policy from
    /// the behaviour transition `(state, action, next)`.
    ///
    /// `status` is the environment's. If the primary task reaches its goal
    /// the behaviour episode ends: the primary task treats `s'` as terminal
    /// and every other task sees `Truncated` (it bootstraps, as `s'` is not
    /// terminal for it, and its traces are cleared before the restart).
    pub fn observe(&mut self, step: &SensedStep<'_>) -> Result<DiscoveryStep> {
        self.observe_initialising(step, &mut |_| {})
    }

    /// [`observe`](Self::observe), with `init` setting the values of a task
    /// created by this step before any update reaches it (new tasks start
    /// at zero otherwise).
    pub fn observe_initialising(
        &mut self,
        step: &SensedStep<'_>,
        init: &mut dyn FnMut(&mut LinearQ),
    ) -> Result<DiscoveryStep> {
        let SensedStep {
            state,
            x,
            action,
            next_fe,
            x_next,
            events,
            status,
        } = *step;
        let (assignment, new_task) = self.sense(next_fe)?;
        if assignment.seeded
            && let Some(q) = self.auxiliary_values_mut(assignment.cluster)
        {
            init(q);
        }
        let next = Sensed {
            fe: next_fe.to_vec(),
            cluster: assignment.cluster,
        };
        let primary_reached = self.horde.demons()[0].task.is_goal(&next);
        let behaviour = rl_core::task::behaviour_status(primary_reached, status);
        self.horde.observe(&BehaviourStep {
            state,
            x,
            action,
            next_state: &next,
            x_next,
            events,
            status: behaviour,
        })?;
        Ok(DiscoveryStep {
            next,
            assignment,
            new_task,
            primary_reached,
        })
    }

    /// Applies the cap on auxiliary tasks, if any: keeps the `max_auxiliary`
    /// auxiliary tasks with the lowest mean |TD error| (section 3.5's
    /// criterion: lower error, more reliably learned) and drops the rest.
    /// Call it at the end of each episode, so that a new task has learned
    /// for at least part of an episode before it is ranked. Returns the
    /// clusters whose tasks were dropped.
    pub fn end_episode(&mut self) -> Vec<usize> {
        self.horde.reset_episode();
        let Some(cap) = self.params.max_auxiliary else {
            return Vec::new();
        };
        let mut aux: Vec<(f64, usize)> = self
            .auxiliary_demons()
            .filter_map(|d| d.task.cluster().map(|c| (d.mean_abs_td_error(), c)))
            .collect();
        if aux.len() <= cap {
            return Vec::new();
        }
        // Lowest mean |delta| first; ties by cluster age, so it is stable.
        aux.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        let dropped: Vec<usize> = aux[cap..].iter().map(|&(_, c)| c).collect();
        self.horde
            .retain(|d| d.task.cluster().is_none_or(|c| !dropped.contains(&c)));
        self.frozen
            .retain(|d| d.task.cluster().is_none_or(|c| !dropped.contains(&c)));
        self.dropped.extend(&dropped);
        dropped
    }

    /// The Horde: demon 0 is the primary task, the rest the auxiliary
    /// tasks that learn (none under [`AuxiliaryLearning::Frozen`]).
    pub fn horde(&self) -> &Horde<DiscoveredTask> {
        &self.horde
    }

    /// The primary task's values.
    pub fn primary(&self) -> &Demon<DiscoveredTask> {
        &self.horde.demons()[0]
    }

    /// The auxiliary task of `cluster`, if it has one (learning or frozen).
    pub fn auxiliary(&self, cluster: usize) -> Option<&Demon<DiscoveredTask>> {
        self.auxiliary_demons()
            .find(|d| d.task.cluster() == Some(cluster))
    }

    /// The value function learned for `cluster`'s task: the prior for a
    /// future task with that goal.
    pub fn prior(&self, cluster: usize) -> Option<&LinearQ> {
        self.auxiliary(cluster).map(|d| &d.q)
    }

    /// The cluster whose rounded centroid is `pattern` and that has a task:
    /// the most populous if several, ties to the older cluster.
    ///
    /// ```
    /// use cluster::adaptive::ClusterParams;
    /// use cluster::discovery::{AuxiliaryTaskDiscovery, DiscoveryParams, GoalRule};
    /// use cluster::pattern::{FeaturePattern, Want};
    /// use rl_core::prelude::*;
    ///
    /// let params = DiscoveryParams {
    ///     clustering: ClusterParams::new(1.0, 0.1)?,
    ///     learning: QLambdaParams::new(0.3, 0.9, 0.9)?,
    ///     rewards: GoalRewards::NAVIGATION,
    ///     goal_rule: GoalRule::RoundedCentroid,
    ///     max_auxiliary: None,
    /// };
    /// let psi = FeaturePattern::new(vec![Want::DontCare, Want::On]);
    /// let agent = AuxiliaryTaskDiscovery::new(psi, 2, 4, params, &[1.0, 0.0])?;
    /// let light = FeaturePattern::new(vec![Want::On, Want::Off]);
    /// assert_eq!(agent.cluster_for_pattern(&light), Some(0));
    /// assert!(agent.task_for_pattern(&light).is_some());
    /// assert!(agent.task_for_pattern(&FeaturePattern::new(vec![Want::Off, Want::On])).is_none());
    /// # Ok::<(), cluster::ClusterError>(())
    /// ```
    pub fn cluster_for_pattern(&self, pattern: &FeaturePattern) -> Option<usize> {
        let clusters = self.clustering.clusters();
        (0..clusters.len())
            .filter(|&c| FeaturePattern::rounded(clusters[c].mean()) == *pattern)
            .filter(|&c| self.prior(c).is_some())
            .max_by_key(|&c| (clusters[c].members(), std::cmp::Reverse(c)))
    }

    /// The values learned for the cluster of
    /// [`cluster_for_pattern`](Self::cluster_for_pattern), if discovered:
    /// a prior for the task "reach `pattern`".
    pub fn task_for_pattern(&self, pattern: &FeaturePattern) -> Option<&LinearQ> {
        self.cluster_for_pattern(pattern)
            .and_then(|c| self.prior(c))
    }

    /// Algorithm 1's state: clusters, their statistics and sizes, and the
    /// assignment history if recording is on.
    pub fn clustering(&self) -> &AdaptiveClustering {
        &self.clustering
    }

    /// Starts recording every assignment (see
    /// [`AdaptiveClustering::with_history`]).
    pub fn record_history(&mut self) {
        self.clustering.record_history();
    }

    /// Clusters whose tasks the cap dropped.
    pub fn dropped(&self) -> &[usize] {
        &self.dropped
    }
}
