//! One run of Algorithm 2 in the ch. 3 sensor world, with the measurements
//! the ch. 3 targets need: clusters per episode (T3.1, F3.4), the returns of
//! the primary, light and rough tasks at chosen episodes (T3.2), the initial
//! steps to goal with and without the learned priors (F3.6), and the map of
//! where each cluster was sensed (F3.3).

// The tables here are indexed by (trace rule, eps, episode, task) at once;
// index loops say that more plainly than nested zips.
#![allow(clippy::needless_range_loop)]

use cluster::adaptive::ClusterParams;
use cluster::discovery::{AuxiliaryTaskDiscovery, DiscoveryParams, GoalRule};
use cluster::pattern::{FeaturePattern, Want};
use evobot_sim::sensor_world::{SensorFeatures, SensorState, SensorWorld};
use rl_core::prelude::*;
use serde::{Deserialize, Serialize};

/// The rewards of every ch. 3 task. The thesis says only "high" and "low";
/// we use ch. 4's navigation rewards (+100 at the goal, -100 for a bump,
/// -10 otherwise), which put untrained returns near the thesis's -2500.
pub const REWARDS: GoalRewards = GoalRewards::NAVIGATION;

/// Side of the square grid of the cluster map (F3.3): 0.75-unit places.
pub const MAP_CELLS: u32 = 40;

/// What one run does.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunConfig {
    /// Algorithm 1's tolerance n.
    pub tolerance: f64,
    /// Algorithm 1's seed variance.
    pub seed_variance: f64,
    /// Exploration of the epsilon-greedy behaviour (on the primary task).
    pub epsilon: f64,
    /// Learning episodes.
    pub episodes: u32,
    /// Q(lambda) with Watkins's cut.
    pub watkins: bool,
    /// Step limit of an episode (the thesis gives none).
    pub max_steps: u32,
    /// Evaluate after these numbers of learning episodes (0: before any).
    pub eval_at: Vec<u32>,
    /// Eq. 3.6: trials per evaluation.
    pub eval_trials: u32,
    /// Eq. 3.6: greedy steps per trial.
    pub eval_steps: u32,
    /// Measure the initial steps to goal with and without priors (F3.6).
    pub priors: bool,
    /// Record where each cluster was sensed (F3.3) on a grid of this many
    /// places per side; 0 for no map.
    pub map_cells: u32,
}

/// The tasks the ch. 3 tables report.
pub const TASKS: [&str; 3] = ["primary", "light", "rough"];

/// The goal pattern of each reported task: the primary task's psi
/// ("in the target region", the rest don't care) and the rounded centroids
/// of the light and rough clusters.
pub fn task_pattern(task: usize) -> FeaturePattern {
    use Want::{DontCare, Off, On};
    FeaturePattern::new(match task {
        0 => vec![DontCare, DontCare, DontCare, On],
        1 => vec![Off, On, Off, Off],
        _ => vec![Off, Off, On, Off],
    })
}

/// Returns of the reported tasks after `episode` learning episodes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EvalPoint {
    /// Learning episodes before the evaluation.
    pub episode: u32,
    /// `g_k` of eq. 3.6 for the primary, light and rough tasks.
    pub returns: [f64; 3],
    /// Whether the light and rough tasks had been discovered yet (an
    /// undiscovered task is evaluated with zero values: a random walk).
    pub discovered: [bool; 3],
}

/// Steps to each reported task's goal in its first learning episode.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PriorsResult {
    /// Starting from zero values.
    pub without: [u32; 3],
    /// Starting from the values learned off policy in this run.
    pub with: [u32; 3],
}

/// Why the learning loop stopped.
enum LoopError {
    /// A value became non-finite: learning diverged.
    Diverged(String),
    /// Anything else: a bug or bad input, which fails the run.
    Failed(String),
}

impl From<rl_core::RlError> for LoopError {
    fn from(e: rl_core::RlError) -> Self {
        match e {
            rl_core::RlError::NonFinite { .. } => LoopError::Diverged(e.to_string()),
            other => LoopError::Failed(other.to_string()),
        }
    }
}

/// Where and how a run diverged.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Divergence {
    /// The episode in which an update became non-finite.
    pub episode: u32,
    /// The error and the demon with the largest weight.
    pub message: String,
}

/// Everything one run measured.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunOutput {
    /// Number of clusters after each episode.
    pub clusters: Vec<u32>,
    /// Steps of each episode.
    pub steps: Vec<u32>,
    /// The rounded centroid of each cluster (`0100` = light only).
    pub patterns: Vec<String>,
    /// Members of each cluster.
    pub members: Vec<u64>,
    /// Fraction of the sensed observations in which each environment
    /// feature (obstacle, light, rough, target) was on.
    pub fe_frequency: Vec<f64>,
    /// Evaluations.
    pub evals: Vec<EvalPoint>,
    /// F3.6, if asked for.
    pub priors: Option<PriorsResult>,
    /// The episode in which each cluster was seeded.
    pub created_episode: Vec<u32>,
    /// Set when learning diverged: the run stopped at that episode.
    pub diverged: Option<Divergence>,
    /// F3.3: for each map cell (row-major from the bottom left), the
    /// cluster sensed there most often, or -1 if never visited.
    pub map: Option<Vec<i32>>,
}

/// A task over world states: reach a state whose sensed features match.
#[derive(Debug, Clone)]
pub struct FeatureGoal(pub FeaturePattern);

impl Task<SensorState> for FeatureGoal {
    fn reward(&self, t: &Transition<'_, SensorState>) -> f64 {
        REWARDS.score(self.is_goal(t.next_state), t.events)
    }
    fn is_goal(&self, s: &SensorState) -> bool {
        self.0.matches(&s.fe)
    }
}

fn err(e: impl std::fmt::Display) -> String {
    e.to_string()
}

/// The demon learning the cluster whose rounded centroid is `pattern`
/// (the most populous, if several), if discovered.
fn find_task<'a>(
    agent: &'a AuxiliaryTaskDiscovery,
    pattern: &FeaturePattern,
) -> Option<&'a LinearQ> {
    let clusters = agent.clustering().clusters();
    (0..clusters.len())
        .filter(|&c| FeaturePattern::rounded(clusters[c].mean()) == *pattern)
        .filter(|&c| agent.prior(c).is_some())
        .max_by_key(|&c| (clusters[c].members(), std::cmp::Reverse(c)))
        .and_then(|c| agent.prior(c))
}

/// The reported tasks' values: the primary demon, then the light and rough
/// clusters' demons (`None` if not discovered).
fn reported_values(agent: &AuxiliaryTaskDiscovery) -> [Option<&LinearQ>; 3] {
    [
        Some(&agent.primary().q),
        find_task(agent, &task_pattern(1)),
        find_task(agent, &task_pattern(2)),
    ]
}

/// Runs one learning run of Algorithm 2 from `seed`.
pub fn run(cfg: &RunConfig, seed: Seed) -> Result<RunOutput, String> {
    let features = SensorFeatures::thesis();
    let dim = FeatureMap::<SensorState>::dim(&features);
    let mut world = TimeLimit::new(SensorWorld::thesis(), cfg.max_steps as usize).map_err(err)?;
    let eval_world = SensorWorld::thesis();
    let primary = FeatureGoal(task_pattern(0));
    let mut env_rng = seed.child("env").rng();
    let mut policy_rng = seed.child("policy").rng();
    let behaviour = EpsilonGreedy::new(cfg.epsilon).map_err(err)?;
    let learning = QLambdaParams::new(0.3, 0.9, 0.9)
        .map_err(err)?
        .watkins(cfg.watkins)
        .step_scaling(StepScaling::ByActiveCount);
    let params = DiscoveryParams {
        clustering: ClusterParams::new(cfg.tolerance, cfg.seed_variance).map_err(err)?,
        learning,
        rewards: REWARDS,
        goal_rule: GoalRule::RoundedCentroid,
        max_auxiliary: None,
    };
    let first =
        rl_core::eval::non_goal_start(&mut world, &primary, 10_000, &mut env_rng).map_err(err)?;
    let mut agent = AuxiliaryTaskDiscovery::new(
        task_pattern(0),
        SensorWorld::ACTIONS,
        dim,
        params,
        &first.fe,
    )
    .map_err(err)?;
    let eval_params =
        EvalParams::new(cfg.eval_trials as usize, cfg.eval_steps as usize).map_err(err)?;
    let mut out = RunOutput {
        clusters: Vec::with_capacity(cfg.episodes as usize),
        steps: Vec::with_capacity(cfg.episodes as usize),
        patterns: Vec::new(),
        members: Vec::new(),
        fe_frequency: Vec::new(),
        evals: Vec::new(),
        priors: None,
        created_episode: Vec::new(),
        diverged: None,
        map: None,
    };
    let map_side = cfg.map_cells as usize;
    let mut map_counts: Vec<Vec<u32>> = if map_side > 0 {
        vec![Vec::new(); map_side * map_side]
    } else {
        Vec::new()
    };
    let evaluate = |agent: &AuxiliaryTaskDiscovery, episode: u32| -> Result<EvalPoint, String> {
        let values = reported_values(agent);
        let mut returns = [0.0; 3];
        let mut discovered = [false; 3];
        let zero = LinearQ::zeros(SensorWorld::ACTIONS, dim).map_err(err)?;
        for t in 0..3 {
            let q = values[t].unwrap_or(&zero);
            discovered[t] = values[t].is_some();
            // Each evaluation has its own stream: it never shifts the
            // behaviour's random numbers.
            let mut rng = seed
                .child("eval")
                .index(u64::from(episode))
                .index(t as u64)
                .rng();
            let mut w = eval_world.clone();
            returns[t] = average_return(
                &mut w,
                &FeatureGoal(task_pattern(t)),
                &features,
                q,
                eval_params,
                &mut rng,
            )
            .map_err(err)?;
        }
        Ok(EvalPoint {
            episode,
            returns,
            discovered,
        })
    };

    out.created_episode = vec![0; agent.clustering().len()];
    let (mut x, mut x2) = (ActiveFeatures::new(dim), ActiveFeatures::new(dim));
    let mut fe_on = [0u64; 4];
    let mut sensed_count = 0u64;
    let mut qv = vec![0.0; SensorWorld::ACTIONS];
    for episode in 0..cfg.episodes {
        if cfg.eval_at.contains(&episode) {
            out.evals.push(evaluate(&agent, episode)?);
        }
        let mut s = if episode == 0 {
            first.clone()
        } else {
            rl_core::eval::non_goal_start(&mut world, &primary, 10_000, &mut env_rng)
                .map_err(err)?
        };
        let before = agent.clustering().len();
        let mut sensed = agent.start_episode(&s.fe).map_err(err)?;
        let mut steps = 0u32;
        loop {
            features.write(&s, &mut x).map_err(err)?;
            // Off-policy Q(lambda) with linear function approximation can
            // diverge (the "deadly triad"). Any non-finite value in the
            // learning loop, whether a TD error or an action value, ends
            // the run and is recorded: it is never silently cut.
            let learned = (|| -> Result<_, LoopError> {
                agent
                    .primary()
                    .q
                    .q_values_into(&x, &mut qv)
                    .map_err(LoopError::from)?;
                let a = behaviour
                    .select(&qv, &mut policy_rng)
                    .map_err(LoopError::from)?;
                let step = world.step(a, &mut env_rng).map_err(LoopError::from)?;
                features
                    .write(&step.state, &mut x2)
                    .map_err(LoopError::from)?;
                let o = agent
                    .observe(
                        &sensed,
                        &x,
                        a,
                        &step.state.fe,
                        &x2,
                        step.events,
                        step.status,
                    )
                    .map_err(|e| match e {
                        cluster::ClusterError::Rl(e) => LoopError::from(e),
                        other => LoopError::Failed(other.to_string()),
                    })?;
                Ok((a, step, o))
            })();
            let (_action, step, o) = match learned {
                Ok(v) => v,
                Err(LoopError::Failed(message)) => return Err(message),
                Err(LoopError::Diverged(e)) => {
                    let worst = agent
                        .horde()
                        .demons()
                        .iter()
                        .enumerate()
                        .map(|(i, d)| (i, d.q.weights().iter().fold(0.0f64, |m, w| m.max(w.abs()))))
                        .max_by(|a, b| a.1.total_cmp(&b.1))
                        .map(|(i, w)| {
                            format!(
                                "demon {i} ({:?}), max |w| {w:e}",
                                agent.horde().demons()[i].task.cluster()
                            )
                        })
                        .unwrap_or_default();
                    out.diverged = Some(Divergence {
                        episode,
                        message: format!("{e}; {worst}"),
                    });
                    out.clusters.push(agent.clustering().len() as u32);
                    out.steps.push(steps);
                    return Ok(out);
                }
            };
            steps += 1;
            sensed_count += 1;
            for (n, &v) in fe_on.iter_mut().zip(&step.state.fe) {
                *n += u64::from(v >= 0.5);
            }
            if map_side > 0 {
                let cell = map_cell(&step.state, eval_world.layout().size, map_side);
                let counts = &mut map_counts[cell];
                if counts.len() <= o.assignment.cluster {
                    counts.resize(o.assignment.cluster + 1, 0);
                }
                counts[o.assignment.cluster] += 1;
            }
            sensed = o.next;
            s = step.state;
            if o.primary_reached || step.status.is_done() {
                break;
            }
        }
        agent.end_episode();
        let k = agent.clustering().len();
        out.created_episode
            .extend(std::iter::repeat_n(episode, k - before.min(k)));
        out.clusters.push(k as u32);
        out.steps.push(steps);
    }
    if cfg.eval_at.contains(&cfg.episodes) {
        out.evals.push(evaluate(&agent, cfg.episodes)?);
    }
    out.fe_frequency = fe_on
        .iter()
        .map(|&n| n as f64 / sensed_count.max(1) as f64)
        .collect();
    for c in agent.clustering().clusters() {
        out.patterns
            .push(FeaturePattern::rounded(c.mean()).to_string());
        out.members.push(c.members());
    }
    if cfg.priors {
        out.priors = Some(priors(cfg, &agent, seed, dim)?);
    }
    if map_side > 0 {
        out.map = Some(
            map_counts
                .iter()
                .map(|counts| {
                    counts
                        .iter()
                        .enumerate()
                        .filter(|&(_, &n)| n > 0)
                        .max_by_key(|&(c, &n)| (n, std::cmp::Reverse(c)))
                        .map_or(-1, |(c, _)| c as i32)
                })
                .collect(),
        );
    }
    Ok(out)
}

fn map_cell(s: &SensorState, size: f64, side: usize) -> usize {
    let idx = |v: f64| ((v / size * side as f64).floor().max(0.0) as usize).min(side - 1);
    idx(s.pos.y) * side + idx(s.pos.x)
}

/// F3.6: the first learning episode of each reported task, as the agent's
/// own task (epsilon-greedy on its values, Q(lambda) learning), from zero
/// values and from the values learned off policy in the run. Both variants
/// start from the same state with the same random stream.
fn priors(
    cfg: &RunConfig,
    agent: &AuxiliaryTaskDiscovery,
    seed: Seed,
    dim: usize,
) -> Result<PriorsResult, String> {
    let features = SensorFeatures::thesis();
    let behaviour = EpsilonGreedy::new(cfg.epsilon).map_err(err)?;
    let values = reported_values(agent);
    let mut result = PriorsResult {
        without: [0; 3],
        with: [0; 3],
    };
    for t in 0..3 {
        let task = FeatureGoal(task_pattern(t));
        for with in [false, true] {
            let mut q = match (with, values[t]) {
                (true, Some(q)) => q.clone(),
                _ => LinearQ::zeros(SensorWorld::ACTIONS, dim).map_err(err)?,
            };
            let params = QLambdaParams::new(0.3, 0.9, 0.9)
                .map_err(err)?
                .watkins(cfg.watkins)
                .step_scaling(StepScaling::ByActiveCount);
            let mut learner = QLambda::new(params, &q);
            let mut rng = seed.child("priors").index(t as u64).rng();
            let mut world = SensorWorld::thesis();
            let mut s =
                rl_core::eval::non_goal_start(&mut world, &task, 10_000, &mut rng).map_err(err)?;
            let mut steps = 0u32;
            while steps < cfg.max_steps {
                let x = features.features(&s).map_err(err)?;
                let a = behaviour
                    .select(&q.q_values(&x).map_err(err)?, &mut rng)
                    .map_err(err)?;
                let step = world.step(a, &mut rng).map_err(err)?;
                let reward = task.reward(&Transition {
                    state: &s,
                    action: a,
                    next_state: &step.state,
                    events: step.events,
                });
                let done = task.is_goal(&step.state);
                let status = if done {
                    EpisodeStatus::Terminated
                } else {
                    EpisodeStatus::Running
                };
                let x2 = features.features(&step.state).map_err(err)?;
                learner
                    .update(
                        &mut q,
                        &Experience {
                            x: &x,
                            action: a,
                            reward,
                            x_next: &x2,
                            status,
                        },
                    )
                    .map_err(err)?;
                steps += 1;
                s = step.state;
                if done {
                    break;
                }
            }
            if with {
                result.with[t] = steps;
            } else {
                result.without[t] = steps;
            }
        }
    }
    Ok(result)
}

/// Mean of `values` (0 for none).
pub fn mean(values: impl IntoIterator<Item = f64>) -> f64 {
    let (s, n) = values
        .into_iter()
        .fold((0.0, 0usize), |(s, n), v| (s + v, n + 1));
    if n == 0 { 0.0 } else { s / n as f64 }
}

/// Standard error of the mean of `values` (0 for fewer than two).
pub fn std_error(values: &[f64]) -> f64 {
    if values.len() < 2 {
        return 0.0;
    }
    let m = mean(values.iter().copied());
    let var = values.iter().map(|v| (v - m).powi(2)).sum::<f64>() / (values.len() - 1) as f64;
    (var / values.len() as f64).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn quick() -> RunConfig {
        RunConfig {
            tolerance: 1.0,
            seed_variance: 0.1,
            epsilon: 0.3,
            episodes: 5,
            watkins: false,
            max_steps: 3000,
            eval_at: vec![0, 5],
            eval_trials: 3,
            eval_steps: 20,
            priors: true,
            map_cells: 10,
        }
    }

    #[test]
    fn a_run_is_deterministic_and_finds_clusters() {
        let a = run(&quick(), Seed::root(5)).unwrap();
        let b = run(&quick(), Seed::root(5)).unwrap();
        assert_eq!(a, b);
        assert_eq!(a.clusters.len(), 5);
        assert!(a.clusters.windows(2).all(|w| w[0] <= w[1]));
        assert!(*a.clusters.last().unwrap() >= 2);
        assert_eq!(a.evals.len(), 2);
        assert!(a.map.as_ref().unwrap().iter().any(|&c| c >= 0));
        let c = run(&quick(), Seed::root(6)).unwrap();
        assert_ne!(a.steps, c.steps);
    }

    #[test]
    fn feature_goal_matches_the_target_region() {
        let t = FeatureGoal(task_pattern(0));
        let mut s = SensorState {
            pos: evobot_sim::geometry::Vec2::new(1.0, 1.0),
            heading: 0.0,
            fe: [0.0; evobot_sim::sensor_world::fe::LEN],
        };
        assert!(!t.is_goal(&s));
        s.fe[evobot_sim::sensor_world::fe::TARGET] = 1.0;
        s.fe[evobot_sim::sensor_world::fe::OBSTACLE] = 1.0;
        assert!(t.is_goal(&s));
    }
}

#[cfg(test)]
mod probe {
    use super::*;

    /// A measurement aid, not a check: `cargo test -p xtask --release probe -- --ignored --nocapture`.
    #[test]
    #[ignore]
    fn probe_run_cost() {
        for (eps, n, v0) in [(0.5, 1.0, 0.1), (0.9, 1.0, 0.1)] {
            let cfg = RunConfig {
                tolerance: n,
                seed_variance: v0,
                epsilon: eps,
                episodes: 300,
                watkins: std::env::var("WATKINS").is_ok(),
                max_steps: 5000,
                eval_at: vec![0, 100, 300],
                eval_trials: 100,
                eval_steps: 100,
                priors: true,
                map_cells: 0,
            };
            let t0 = std::time::Instant::now();
            let out = run(
                &cfg,
                Seed::root(1).child("T3.2").child("nocut_eps=0.5_run=1"),
            )
            .unwrap();
            let steps: u64 = out.steps.iter().map(|&s| u64::from(s)).sum();
            println!(
                "eps {eps} n {n} v0 {v0}: {:.2}s, {} steps ({:.0} ns/step), clusters {:?} patterns {:?}, last steps {:?}, evals {:?}, priors {:?}",
                t0.elapsed().as_secs_f64(),
                steps,
                t0.elapsed().as_nanos() as f64 / steps as f64,
                out.clusters.last(),
                out.patterns,
                &out.steps[out.steps.len() - 5..],
                out.evals.iter().map(|e| e.returns).collect::<Vec<_>>(),
                out.priors
            );
            println!("diverged: {:?}", out.diverged);
        }
    }
}
