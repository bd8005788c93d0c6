//! [`TransferConfig`]: every hyperparameter of a ch. 5 transfer run, as
//! plain serde data, checked once into a [`CheckedTransfer`] (the style of
//! the agents' [`AgentConfig`]).
//!
//! Where the thesis text and the author's published code
//! (`GKthom/SOM-based-transfer-in-RL`) differ, the difference is a field,
//! and [`TransferConfig::thesis`] / [`TransferConfig::author`] (with
//! [`SomAdvice::thesis`] / [`SomAdvice::author`]) are the two readings:
//!
//! | what | thesis text | author's code |
//! |---|---|---|
//! | most similar node recomputed ([`Recompute`]) | every step (Algorithm 7, line 4 inside the step loop) | once per episode (`Q_learnfromSOM_explore.m`: the cosine loop runs before `while`) |
//! | target's initial weights ([`TargetInit`]) | not stated; the learner's initial value 0 here, as the project's other runs | uniform in [0, 1) (`w=rand(length(feats),p.A)`, also in `Q_learn_plain.m`) |
//! | alpha per active feature ([`StepScaling`]) | not stated; shared by the active features, as the project's ch. 3 learners | per feature (`w(:,a)=w(:,a)+p.alpha*err*ef`) |
//! | weights a Q(lambda) update moves ([`TraceUpdate`]) | every traced weight (eq. 2.7) | the taken action's column only, `w(:,a) += alpha err e(:,a)`, every column's trace decaying (`Q_learnfromSOM_explore.m` lines 63-77; `rl_core`'s `ColumnQLambda`) |
//! | what the evaluations score ([`EvalTask`]) | the learning task (its rewards and starts: the thesis names no others) | a separate evaluation task: +100 in the goal, -10 elsewhere, no bump penalty, starts uniform over the arena (`calcret.m` lines 5-33, called before every episode at `Q_learnfromSOM_explore.m` line 27 and `Q_learn_plain.m` line 9); the presets keep [`EvalTask::Learning`], since only the world knows its evaluation task: a caller that has one sets [`EvalTask::Separate`] (the ch. 5 targets do) |
//!
//! Both readings agree on the rest: Q(lambda) with alpha 0.3, gamma 0.9,
//! lambda 0.9 and no Watkins cut (section 5.4.1; `parameters.m`, the code
//! never cuts traces), exploration probability 0.3, 1000 episodes, advice
//! from the winner of eq. 5.1 with ties broken at random (`argmax.m`),
//! no random actions in SOM-advised exploration (the code's `a=randi(p.A)`
//! branch is commented out) and evaluation by 100 greedy roll-outs of 100
//! steps after every episode, apart from the learning episodes (section
//! 5.4.1, Fig. 5.7; `calcret.m`: the learning curve is never the training
//! episodes' rewards).
//!
//! The PPR baseline's parameters are the thesis's (section 5.4.1, citing
//! Fernandez and Veloso): psi = 1, nu = 0.95, tau = 0, delta tau = 0.05.

use rl_core::learner::StepScaling;
#[cfg(doc)]
use rl_core::learner::{ColumnQLambda, QLambda};
use rl_core::policy::EpsilonGreedy;
use serde::{Deserialize, Serialize};
use som_transfer::TieBreak;

use super::error::TransferConfigError;
use crate::config::{AgentConfig, CheckedConfig, EvalConfig, EvalSchedule, LearnerConfig};

/// Every hyperparameter of one transfer run.
///
/// ```
/// use agents::transfer::{Method, SomAdvice, TransferConfig};
///
/// let mut cfg = TransferConfig::author(Method::SomAdvised(SomAdvice::author()));
/// assert!(cfg.check().is_ok());
/// cfg.method = Method::SomAdvised(SomAdvice { advice: 1.5, ..SomAdvice::author() });
/// assert!(cfg.check().is_err()); // a probability above 1
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TransferConfig {
    /// The target's learning rule (the agents' [`LearnerConfig`]).
    pub learner: LearnerConfig,
    /// The target's weights before the first episode.
    pub init: TargetInit,
    /// Learning episodes (the thesis's `N_E`).
    pub episodes: u32,
    /// Step limit of an episode (PRQ-learning's `H`): a time limit
    /// truncates, so values still bootstrap from the last state.
    pub max_steps: u32,
    /// Resets tried to find a start state that is not the target's goal.
    pub start_attempts: u32,
    /// Evaluation of the target's greedy policy (eq. 3.6).
    pub eval: EvalConfig,
    /// How exploratory actions are chosen.
    pub method: Method,
    /// Which weights a Q(lambda) update moves. Written only when not
    /// [`TraceUpdate::Eligible`], so the thesis reading serialises (and
    /// caches) as it always did.
    #[serde(default, skip_serializing_if = "TraceUpdate::is_eligible")]
    pub trace_update: TraceUpdate,
    /// What the evaluations score. Written only when not
    /// [`EvalTask::Learning`].
    #[serde(default, skip_serializing_if = "EvalTask::is_learning")]
    pub eval_task: EvalTask,
}

/// Which weights a Q(lambda) update of the target moves (no difference for
/// one-step Q-learning, which moves only the taken action's weights
/// anyway).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum TraceUpdate {
    /// Every weight with a trace, `w += alpha delta e` (eq. 2.7): `rl_core`'s
    /// [`QLambda`].
    #[default]
    Eligible,
    /// Only the taken action's column, `w(:, a) += alpha delta e(:, a)`,
    /// while the traces of every column decay by gamma lambda: the author's
    /// code (`Q_learnfromSOM_explore.m` lines 63-77), `rl_core`'s
    /// [`ColumnQLambda`].
    TakenColumn,
}

impl TraceUpdate {
    /// `true` for eq. 2.7.
    pub fn is_eligible(&self) -> bool {
        *self == TraceUpdate::Eligible
    }
}

/// What the greedy roll-outs of an evaluation score (eq. 3.6).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum EvalTask {
    /// The learning task in the learning world: its rewards, its starts.
    #[default]
    Learning,
    /// A separate evaluation task and world handed to the run with
    /// [`TransferRun::evaluate_on`](super::TransferRun::evaluate_on) (for
    /// the ch. 5 world, `StimulusWorld::eval_task` and `for_evaluation`:
    /// the author's `calcret.m`). A run that evaluates without one fails
    /// with a typed error rather than scoring the learning task.
    Separate,
}

impl EvalTask {
    /// `true` for the learning task.
    pub fn is_learning(&self) -> bool {
        *self == EvalTask::Learning
    }
}

/// The target's weights before learning.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum TargetInit {
    /// Every weight at the learner's `initial_value` (the agents' rule,
    /// [`CheckedConfig::initial_values`]).
    LearnerValue,
    /// Every weight drawn uniformly from `[low, high)` (stream `seed/init`).
    Uniform {
        /// Lower end.
        low: f64,
        /// Upper end (above `low`).
        high: f64,
    },
}

/// How the target's actions are chosen.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Method {
    /// The thesis's comparison (Figs. 5.5, 5.7): epsilon-greedy on the
    /// target's own weights. No sources are consulted.
    EpsilonGreedy {
        /// Probability of a uniformly random action.
        epsilon: f64,
    },
    /// Algorithm 7: exploratory actions are the greedy actions of the SOM
    /// node most similar to the target's weights.
    SomAdvised(SomAdvice),
    /// The PPR baseline (Fig. 5.8): PRQ-learning with pi-reuse
    /// exploration (Fernandez and Veloso 2006).
    PolicyReuse(PolicyReuse),
}

impl Method {
    /// The thesis's epsilon-greedy comparison, epsilon = 0.3.
    pub fn epsilon_greedy() -> Self {
        Method::EpsilonGreedy { epsilon: 0.3 }
    }
}

/// When the most similar node (eq. 5.1) is looked up again.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Recompute {
    /// At the start of every episode, from the weights learned so far (the
    /// author's `Q_learnfromSOM_explore.m`).
    PerEpisode,
    /// At every step (Algorithm 7, line 4). Computed on the steps that take
    /// advice, from the weights at that step: the winner is used nowhere
    /// else, so this is Algorithm 7's choice without the unused look-ups.
    PerStep,
}

/// Algorithm 7's settings.
///
/// Each step: with probability `advice` the action is greedy on the
/// advising node's weights; otherwise epsilon-greedy on the target's own
/// weights with the random share chosen so that a uniformly random action
/// has probability `random` overall. `random = 0` is Algorithm 7;
/// `random > 0` is the epsilon-beta-greedy variant (`rl_core`'s
/// `EpsilonBetaGreedy` with epsilon = `random`, beta = `advice`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SomAdvice {
    /// Probability of following the advising node (Algorithm 7's epsilon).
    pub advice: f64,
    /// Probability of a uniformly random action (0 in Algorithm 7).
    pub random: f64,
    /// When the advising node is looked up.
    pub recompute: Recompute,
    /// Which of several equally similar nodes advises.
    pub tie_break: TieBreak,
    /// Samples kept of the similarity/advising-node trace (Fig. 5.6); when
    /// full, every other sample is dropped and the sampling stride doubles.
    pub trace_capacity: u32,
}

impl SomAdvice {
    /// Trace samples kept by the presets: enough for a smooth Fig. 5.6.
    pub const DEFAULT_TRACE_CAPACITY: u32 = 4096;

    /// The thesis text: advice with probability 0.3 (section 5.4.1's
    /// epsilon), the winner at every step (Algorithm 7), random ties.
    pub fn thesis() -> Self {
        SomAdvice {
            advice: 0.3,
            random: 0.0,
            recompute: Recompute::PerStep,
            tie_break: TieBreak::Random,
            trace_capacity: Self::DEFAULT_TRACE_CAPACITY,
        }
    }

    /// The author's code: advice with probability `p.epsilon = 0.3`, the
    /// winner once per episode, random ties (`Q_learnfromSOM_explore.m`).
    pub fn author() -> Self {
        SomAdvice {
            recompute: Recompute::PerEpisode,
            ..Self::thesis()
        }
    }
}

/// PRQ-learning's settings (Fernandez and Veloso 2006, Tables 1-2).
///
/// Each episode one policy is chosen among the new task's own, `Pi_Omega`
/// (index 0), and the sources (index `i + 1` for source `i`), with
/// probability `exp(tau W_j) / sum_p exp(tau W_p)`; `W_j` is the average
/// discounted return of the episodes that chose `j` (0 before any). Then
/// `tau += delta_tau`. An episode of `Pi_Omega` follows the target's values
/// with exploration `omega_epsilon`; an episode of source `i` is pi-reuse:
/// at step `h` (from 0) the source's greedy action with probability
/// `psi nu^h`, otherwise epsilon-greedy on the target's values.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PolicyReuse {
    /// Initial reuse probability psi of a pi-reuse episode, in [0, 1].
    pub psi: f64,
    /// Decay nu of the reuse probability per step, in [0, 1].
    pub nu: f64,
    /// Initial softmax parameter tau (an inverse temperature), >= 0.
    pub tau: f64,
    /// Increase of tau per episode, >= 0.
    pub delta_tau: f64,
    /// Exploration of the epsilon-greedy steps of a pi-reuse episode.
    pub epsilon: f64,
    /// Exploration of a `Pi_Omega` episode. PRQ-learning's Table 2 runs
    /// these fully greedily (0).
    pub omega_epsilon: f64,
}

impl PolicyReuse {
    /// The thesis's parameters (section 5.4.1): psi = 1, nu = 0.95,
    /// tau = 0, delta tau = 0.05; epsilon 0.3 ("the Q-learning parameters
    /// were left unchanged"); greedy `Pi_Omega` episodes as published.
    pub fn thesis() -> Self {
        PolicyReuse {
            psi: 1.0,
            nu: 0.95,
            tau: 0.0,
            delta_tau: 0.05,
            epsilon: 0.3,
            omega_epsilon: 0.0,
        }
    }
}

impl TransferConfig {
    /// Step limit of the presets: the author's `count>10000` guard.
    pub const MAX_STEPS: u32 = 10_000;

    /// The thesis text's reading (section 5.4.1, Algorithm 7): Q(lambda)
    /// with alpha 0.3, gamma 0.9, lambda 0.9, no cut, alpha shared by the
    /// active features; zero initial weights; 1000 episodes; evaluation
    /// after every episode by 100 greedy roll-outs of 100 steps.
    ///
    /// ```
    /// use agents::transfer::{Method, TransferConfig};
    /// let cfg = TransferConfig::thesis(Method::epsilon_greedy());
    /// assert_eq!((cfg.episodes, cfg.learner.alpha), (1000, 0.3));
    /// ```
    pub fn thesis(method: Method) -> Self {
        TransferConfig {
            learner: LearnerConfig::q_lambda(0.3, 0.9, 0.9, false),
            init: TargetInit::LearnerValue,
            episodes: 1000,
            max_steps: Self::MAX_STEPS,
            start_attempts: 10_000,
            eval: EvalConfig {
                trials: 100,
                steps: 100,
                schedule: EvalSchedule::Every(1),
            },
            method,
            trace_update: TraceUpdate::Eligible,
            eval_task: EvalTask::Learning,
        }
    }

    /// The author's code's reading (`parameters.m`,
    /// `Q_learnfromSOM_explore.m`): as [`thesis`](Self::thesis) but alpha
    /// per active feature, initial weights uniform in [0, 1) and the update
    /// of the taken action's trace column only
    /// ([`TraceUpdate::TakenColumn`]). The author's separate evaluation
    /// task (`calcret.m`) is the world's: set [`EvalTask::Separate`] and
    /// hand it to the run.
    pub fn author(method: Method) -> Self {
        let mut c = Self::thesis(method);
        c.learner.step_scaling = StepScaling::PerFeature;
        c.trace_update = TraceUpdate::TakenColumn;
        c.init = TargetInit::Uniform {
            low: 0.0,
            high: 1.0,
        };
        c
    }

    /// Checks every value and builds the `rl-core` objects.
    pub fn check(&self) -> Result<CheckedTransfer, TransferConfigError> {
        // The learner, episodes, step limit, starts and evaluation are the
        // agents' own settings: check them there, once.
        let mut agent = AgentConfig::new(self.learner, 0.0, self.episodes, self.max_steps);
        agent.start_attempts = self.start_attempts;
        agent.eval = self.eval.clone();
        let agent = agent.check()?;
        match self.init {
            // Checked by the agents' configuration.
            TargetInit::LearnerValue => {}
            TargetInit::Uniform { low, high } => {
                finite("initial weight low", low)?;
                finite("initial weight high", high)?;
                if high <= low {
                    return Err(TransferConfigError::OutOfRange {
                        name: "initial weight high",
                        range: "(low, inf)",
                        value: high,
                    });
                }
            }
        }
        let method = match self.method {
            Method::EpsilonGreedy { epsilon } => CheckedMethod::EpsilonGreedy(policy(epsilon)?),
            Method::SomAdvised(a) => {
                probability("advice probability", a.advice)?;
                probability("random-action probability", a.random)?;
                probability("advice + random-action probability", a.advice + a.random)?;
                if a.trace_capacity < 2 {
                    return Err(TransferConfigError::TraceCapacity(a.trace_capacity));
                }
                // Random actions among the steps that take no advice.
                let rest = if a.advice < 1.0 {
                    (a.random / (1.0 - a.advice)).min(1.0)
                } else {
                    0.0
                };
                CheckedMethod::SomAdvised {
                    advice: a,
                    otherwise: policy(rest)?,
                }
            }
            Method::PolicyReuse(p) => {
                probability("psi", p.psi)?;
                probability("nu", p.nu)?;
                non_negative("tau", p.tau)?;
                non_negative("delta tau", p.delta_tau)?;
                CheckedMethod::PolicyReuse {
                    reuse: p,
                    explore: policy(p.epsilon)?,
                    omega: policy(p.omega_epsilon)?,
                }
            }
        };
        Ok(CheckedTransfer {
            config: self.clone(),
            agent,
            method,
        })
    }
}

fn finite(name: &'static str, value: f64) -> Result<(), TransferConfigError> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(TransferConfigError::OutOfRange {
            name,
            range: "finite values",
            value,
        })
    }
}

fn probability(name: &'static str, value: f64) -> Result<(), TransferConfigError> {
    if (0.0..=1.0).contains(&value) {
        Ok(())
    } else {
        Err(TransferConfigError::OutOfRange {
            name,
            range: "[0, 1]",
            value,
        })
    }
}

fn non_negative(name: &'static str, value: f64) -> Result<(), TransferConfigError> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(TransferConfigError::OutOfRange {
            name,
            range: "[0, inf)",
            value,
        })
    }
}

fn policy(epsilon: f64) -> Result<EpsilonGreedy, TransferConfigError> {
    probability("epsilon", epsilon)?;
    EpsilonGreedy::new(epsilon).map_err(|_| TransferConfigError::OutOfRange {
        name: "epsilon",
        range: "[0, 1]",
        value: epsilon,
    })
}

/// A [`TransferConfig`] whose every value was checked, with the objects
/// built from it.
#[derive(Debug, Clone)]
pub struct CheckedTransfer {
    config: TransferConfig,
    agent: CheckedConfig,
    method: CheckedMethod,
}

/// The checked method, with its policies built.
#[derive(Debug, Clone, Copy)]
pub(crate) enum CheckedMethod {
    EpsilonGreedy(EpsilonGreedy),
    SomAdvised {
        advice: SomAdvice,
        /// The policy of the steps that take no advice.
        otherwise: EpsilonGreedy,
    },
    PolicyReuse {
        reuse: PolicyReuse,
        /// The epsilon-greedy steps of a pi-reuse episode.
        explore: EpsilonGreedy,
        /// The steps of a `Pi_Omega` episode.
        omega: EpsilonGreedy,
    },
}

impl CheckedTransfer {
    /// The configuration checked.
    pub fn config(&self) -> &TransferConfig {
        &self.config
    }

    /// The agents' checked configuration of the learner, episodes, step
    /// limit, starts and evaluation.
    pub fn agent(&self) -> &CheckedConfig {
        &self.agent
    }

    pub(crate) fn method(&self) -> CheckedMethod {
        self.method
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_check_and_bad_values_are_typed_errors() {
        let methods = [
            Method::epsilon_greedy(),
            Method::SomAdvised(SomAdvice::thesis()),
            Method::SomAdvised(SomAdvice::author()),
            Method::PolicyReuse(PolicyReuse::thesis()),
        ];
        for m in methods {
            assert!(TransferConfig::thesis(m).check().is_ok());
            assert!(TransferConfig::author(m).check().is_ok());
        }
        type Change = Box<dyn Fn(&mut TransferConfig)>;
        let som = |f: fn(&mut SomAdvice)| -> Change {
            Box::new(move |c: &mut TransferConfig| {
                let mut a = SomAdvice::thesis();
                f(&mut a);
                c.method = Method::SomAdvised(a);
            })
        };
        let ppr = |f: fn(&mut PolicyReuse)| -> Change {
            Box::new(move |c: &mut TransferConfig| {
                let mut p = PolicyReuse::thesis();
                f(&mut p);
                c.method = Method::PolicyReuse(p);
            })
        };
        let bad: Vec<Change> = vec![
            Box::new(|c| c.learner.alpha = 0.0),
            Box::new(|c| c.episodes = 0),
            Box::new(|c| c.max_steps = 0),
            Box::new(|c| c.eval.trials = 0),
            Box::new(|c| c.learner.initial_value = f64::NAN),
            Box::new(|c| {
                c.init = TargetInit::Uniform {
                    low: f64::NEG_INFINITY,
                    high: 1.0,
                }
            }),
            Box::new(|c| {
                c.init = TargetInit::Uniform {
                    low: 1.0,
                    high: 1.0,
                }
            }),
            Box::new(|c| c.method = Method::EpsilonGreedy { epsilon: -0.1 }),
            som(|a| a.advice = 1.1),
            som(|a| a.random = f64::NAN),
            som(|a| {
                a.advice = 0.7;
                a.random = 0.4;
            }),
            som(|a| a.trace_capacity = 1),
            ppr(|p| p.psi = 2.0),
            ppr(|p| p.nu = -1.0),
            ppr(|p| p.tau = -0.5),
            ppr(|p| p.delta_tau = f64::INFINITY),
            ppr(|p| p.epsilon = 1.5),
            ppr(|p| p.omega_epsilon = f64::NAN),
        ];
        for (i, f) in bad.iter().enumerate() {
            let mut c = TransferConfig::thesis(Method::epsilon_greedy());
            f(&mut c);
            assert!(c.check().is_err(), "bad config {i} accepted");
        }
    }

    #[test]
    fn readings_differ_where_the_sources_differ() {
        let (t, a) = (SomAdvice::thesis(), SomAdvice::author());
        assert_eq!(t.recompute, Recompute::PerStep);
        assert_eq!(a.recompute, Recompute::PerEpisode);
        let m = Method::SomAdvised(a);
        assert_eq!(TransferConfig::thesis(m).init, TargetInit::LearnerValue);
        assert_eq!(
            TransferConfig::author(m).learner.step_scaling,
            StepScaling::PerFeature
        );
        assert_eq!(
            TransferConfig::thesis(m).trace_update,
            TraceUpdate::Eligible
        );
        assert_eq!(
            TransferConfig::author(m).trace_update,
            TraceUpdate::TakenColumn
        );
        assert_eq!(TransferConfig::thesis(m).eval_task, EvalTask::Learning);
    }

    #[test]
    fn default_rules_are_not_written_so_old_forms_and_keys_stay() {
        let thesis = TransferConfig::thesis(Method::SomAdvised(SomAdvice::thesis()));
        let json = serde_json::to_string(&thesis).unwrap();
        assert!(!json.contains("trace_update") && !json.contains("eval_task"));
        // A form written before the fields existed reads as eq. 2.7 on the
        // learning task.
        let back: TransferConfig = serde_json::from_str(&json).unwrap();
        assert_eq!(back, thesis);
        let mut author = TransferConfig::author(Method::epsilon_greedy());
        author.eval_task = EvalTask::Separate;
        let json = serde_json::to_string(&author).unwrap();
        assert!(json.contains(r#""trace_update":"TakenColumn""#));
        assert!(json.contains(r#""eval_task":"Separate""#));
        assert_eq!(
            serde_json::from_str::<TransferConfig>(&json).unwrap(),
            author
        );
    }

    #[test]
    fn advice_and_random_shares_add_up() {
        let mut a = SomAdvice::thesis();
        a.random = 0.2;
        let c = TransferConfig::thesis(Method::SomAdvised(a))
            .check()
            .unwrap();
        let CheckedMethod::SomAdvised { otherwise, .. } = c.method() else {
            panic!("not SOM-advised")
        };
        // P(random) = (1 - advice) * rest = 0.7 * (0.2 / 0.7).
        assert!(((1.0 - 0.3) * otherwise.epsilon().get() - 0.2).abs() < 1e-12);
    }

    #[test]
    fn configs_round_trip_through_json() {
        for m in [
            Method::SomAdvised(SomAdvice::author()),
            Method::PolicyReuse(PolicyReuse::thesis()),
        ] {
            let c = TransferConfig::author(m);
            let back: TransferConfig =
                serde_json::from_str(&serde_json::to_string(&c).unwrap()).unwrap();
            assert_eq!(back, c);
        }
    }
}
