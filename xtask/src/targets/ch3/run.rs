//! One run of Algorithm 2 in the ch. 3 sensor world, with the measurements
//! the ch. 3 targets need: clusters per episode (T3.1, F3.4), the returns of
//! the primary, light and rough tasks at chosen episodes (T3.2), the initial
//! steps to goal with and without the learned priors (F3.6), and the map of
//! where each cluster was sensed (F3.3). The run itself is
//! `agents::discovery`; this module binds it to the sensor world.

use agents::discovery::{
    DiscoveryOutput, DiscoveryRun, DiscoveryWorld, FeatureGoal, Sensor, first_episode_steps,
};
use agents::{
    AgentConfig, AgentError, DiscoveryConfig, EvalConfig, EvalSchedule, InitialWeights,
    LearnerConfig,
};
use cluster::discovery::{AuxiliaryLearning, GoalRule};
use cluster::pattern::{FeaturePattern, Want};
use evobot_sim::sensor_world::{SensorFeatures, SensorState, SensorWorld, SensorWorldConfig};
use rl_core::prelude::*;
use serde::{Deserialize, Serialize};

/// The rewards of every ch. 3 task. The thesis says only "high" and "low";
/// we use ch. 4's navigation rewards (+100 at the goal, -100 for a bump,
/// -10 otherwise), which put untrained returns near the thesis's -2500.
pub const REWARDS: GoalRewards = GoalRewards::NAVIGATION;

/// The published seed variance, `init_var = 1` (`parameters.m` line 26),
/// used by the author's reading of F3.3 and T3.2 (T3.1 sweeps it).
pub const AUTHOR_SEED_VARIANCE: f64 = 1.0;

/// Side of the square grid of the cluster map (F3.3): 0.75-unit places.
pub const MAP_CELLS: u32 = 40;

/// What one run does.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunConfig {
    /// The agent: every hyperparameter of the run.
    pub agent: AgentConfig,
    /// Measure the initial steps to goal with and without priors (F3.6).
    pub priors: bool,
    /// Record where each cluster was sensed (F3.3) on a grid of this many
    /// places per side; 0 for no map.
    pub map_cells: u32,
    /// The world: our reading of section 3.3, or the published one.
    /// Written only when not ours, so a thesis cell's key is what it was.
    #[serde(default, skip_serializing_if = "SensorWorldConfig::is_thesis")]
    pub world: SensorWorldConfig,
}

impl RunConfig {
    /// Algorithm 2 with Algorithm 1's `tolerance` and `seed_variance`, an
    /// eps-greedy behaviour, Q(lambda) with alpha 0.3, gamma 0.9, lambda 0.9
    /// (section 3.4) and alpha shared by the active features, optionally
    /// Watkins's cut; episodes of at most 5000 steps (the thesis gives no
    /// limit); no evaluation, no priors, no map.
    pub fn new(
        tolerance: f64,
        seed_variance: f64,
        epsilon: f64,
        episodes: u32,
        watkins: bool,
    ) -> Self {
        let mut agent = AgentConfig::new(
            LearnerConfig::q_lambda(0.3, 0.9, 0.9, watkins),
            epsilon,
            episodes,
            5000,
        );
        agent.eval = EvalConfig {
            trials: 1,
            steps: 1,
            schedule: EvalSchedule::At(vec![]),
        };
        agent.discovery = Some(DiscoveryConfig {
            tolerance,
            seed_variance,
            rewards: REWARDS,
            goal_rule: GoalRule::RoundedCentroid,
            max_auxiliary: None,
            variance_rule: cluster::adaptive::VarianceRule::Eq32,
            starts: agents::DiscoveryStarts::EveryEpisode,
            initial_weights: InitialWeights::Zero,
            auxiliary_learning: AuxiliaryLearning::OffPolicy,
        });
        RunConfig {
            agent,
            priors: false,
            map_cells: 0,
            world: SensorWorldConfig::thesis(),
        }
    }

    /// The published episode limit: `break_thresh = 15000` (`parameters.m`
    /// line 12; `Q_lambda.m` lines 121-126 stop after step 15001).
    pub const AUTHOR_MAX_STEPS: u32 = 15_000;

    /// [`RunConfig::new`] under the author's reading (`main_final.m`,
    /// `Q_lambda.m`, `k_means.m`, `update_stats.m`, `parameters.m`,
    /// `transition.m`, `sense_world.m`): the published world
    /// ([`SensorWorldConfig::author`]), the published square-root variance
    /// update, one start per run whose observation is clustered once,
    /// Watkins's cut (`Q_lambda.m` lines 52-54), alpha applied to every
    /// active feature unscaled (line 61), U(0, 1) initial weights
    /// (`main_final.m` lines 13, 15, 35), episodes of at most 15000 steps,
    /// and the published auxiliary update that never changes the auxiliary
    /// weights (`Q_lambda.m` lines 86-111; [`AuxiliaryLearning::Frozen`], a
    /// defect kept behind this explicit option). The goal is terminal for
    /// the primary task in both readings (`Q_lambda.m` lines 60-61: no
    /// bootstrap at the goal).
    pub fn author(tolerance: f64, seed_variance: f64, epsilon: f64, episodes: u32) -> Self {
        let mut c = Self::new(tolerance, seed_variance, epsilon, episodes, true);
        c.agent.learner.step_scaling = rl_core::learner::StepScaling::PerFeature;
        c.agent.max_steps = Self::AUTHOR_MAX_STEPS;
        if let Some(d) = &mut c.agent.discovery {
            d.variance_rule = cluster::adaptive::VarianceRule::PublishedSqrt;
            d.starts = agents::DiscoveryStarts::FixedPerRun;
            d.initial_weights = InitialWeights::PUBLISHED;
            d.auxiliary_learning = AuxiliaryLearning::Frozen;
        }
        c.world = SensorWorldConfig::author();
        c
    }

    /// [`RunConfig::new`] (`author` false) or [`RunConfig::author`] (true);
    /// `watkins` applies to the thesis's reading only (the published rule
    /// cuts).
    pub fn for_reading(
        author: bool,
        tolerance: f64,
        seed_variance: f64,
        epsilon: f64,
        episodes: u32,
        watkins: bool,
    ) -> Self {
        if author {
            Self::author(tolerance, seed_variance, epsilon, episodes)
        } else {
            Self::new(tolerance, seed_variance, epsilon, episodes, watkins)
        }
    }

    /// The initial weights of the run's tasks.
    pub fn initial_weights(&self) -> InitialWeights {
        self.agent
            .discovery
            .map_or(InitialWeights::Zero, |d| d.initial_weights)
    }

    /// Evaluates the reported tasks after `at` learning episodes with
    /// `trials` x `steps` (eq. 3.6).
    pub fn evaluated(mut self, at: Vec<u32>, trials: u32, steps: u32) -> Self {
        self.agent.eval = EvalConfig {
            trials,
            steps,
            schedule: EvalSchedule::At(at),
        };
        self
    }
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

/// Steps to each reported task's goal in its first learning episode.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PriorsResult {
    /// Starting from zero values.
    pub without: [u32; 3],
    /// Starting from the values learned off policy in this run.
    pub with: [u32; 3],
}

/// Everything one run measured.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunOutput {
    /// What Algorithm 2's run measured.
    pub run: DiscoveryOutput,
    /// F3.6, if asked for.
    pub priors: Option<PriorsResult>,
    /// F3.3: for each map cell (row-major from the bottom left), the
    /// cluster sensed there most often, or -1 if never visited.
    pub map: Option<Vec<i32>>,
}

/// The sensor world's `F_e`.
#[derive(Debug, Clone, Copy)]
pub struct Fe;

impl Sensor<SensorState> for Fe {
    fn sense<'s>(&self, s: &'s SensorState) -> &'s [f64] {
        &s.fe
    }
}

/// Runs one learning run of Algorithm 2 from `seed`.
pub fn run(cfg: &RunConfig, seed: Seed) -> Result<RunOutput, AgentError> {
    let (env, features) = cfg.world.build()?;
    let size = env.layout().size;
    let world = DiscoveryWorld {
        env,
        features: &features,
        sensor: Fe,
        primary: task_pattern(0),
        reported: (0..TASKS.len()).map(task_pattern).collect(),
    };
    let side = cfg.map_cells as usize;
    let mut map_counts: Vec<Vec<u32>> = vec![Vec::new(); side * side];
    let mut record = |s: &SensorState, cluster: usize| {
        if side > 0 {
            let counts = &mut map_counts[map_cell(s, size, side)];
            if counts.len() <= cluster {
                counts.resize(cluster + 1, 0);
            }
            counts[cluster] += 1;
        }
    };
    let (out, run) = DiscoveryRun::run(world, &cfg.agent, seed, &mut record)?;
    let priors = match (cfg.priors, out.diverged.is_none()) {
        (true, true) => Some(priors(cfg, &run, seed)?),
        _ => None,
    };
    let map = (side > 0 && out.diverged.is_none()).then(|| {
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
            .collect()
    });
    Ok(RunOutput {
        run: out,
        priors,
        map,
    })
}

fn map_cell(s: &SensorState, size: f64, side: usize) -> usize {
    let idx = |v: f64| ((v / size * side as f64).floor().max(0.0) as usize).min(side - 1);
    idx(s.pos.y) * side + idx(s.pos.x)
}

/// F3.6: the first learning episode of each reported task, as the agent's
/// own task (epsilon-greedy on its values, Q(lambda) learning), from the
/// run's initial weights (zero in the thesis's reading; U(0, 1), as the
/// published `main_initialcount.m` lines 5-7, in the author's) and from the
/// values learned off policy in the run. Both variants start from the same
/// state with the same random stream.
fn priors(
    cfg: &RunConfig,
    run: &DiscoveryRun<'_, SensorWorld, SensorFeatures, Fe>,
    seed: Seed,
) -> Result<PriorsResult, AgentError> {
    let (world, features) = cfg.world.build()?;
    let dim = FeatureMap::<SensorState>::dim(&features);
    let initial = cfg.initial_weights();
    let values = run.reported_values();
    let mut result = PriorsResult {
        without: [0; 3],
        with: [0; 3],
    };
    for (t, learned) in values.iter().enumerate() {
        let task = FeatureGoal {
            pattern: task_pattern(t),
            rewards: REWARDS,
            sensor: Fe,
        };
        for with in [false, true] {
            let q = match (with, *learned) {
                (true, Some(q)) => q.clone(),
                _ => {
                    let mut q = LinearQ::zeros(SensorWorld::ACTIONS, dim)?;
                    if initial != InitialWeights::Zero {
                        let stream = seed.child("priors").index(t as u64).child("init");
                        initial.fill(&mut q, &mut stream.rng());
                    }
                    q
                }
            };
            let mut rng = seed.child("priors").index(t as u64).rng();
            let mut world = world.clone();
            let steps =
                first_episode_steps(&mut world, &features, &task, q, run.checked(), &mut rng)?;
            if with {
                result.with[t] = steps;
            } else {
                result.without[t] = steps;
            }
        }
    }
    Ok(result)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn quick() -> RunConfig {
        let mut c = RunConfig::new(1.0, 0.1, 0.3, 5, false).evaluated(vec![0, 5], 3, 20);
        c.agent.max_steps = 3000;
        c.priors = true;
        c.map_cells = 10;
        c
    }

    #[test]
    fn a_run_is_deterministic_and_finds_clusters() {
        let a = run(&quick(), Seed::root(5)).unwrap();
        let b = run(&quick(), Seed::root(5)).unwrap();
        assert_eq!(a, b);
        assert_eq!(a.run.clusters.len(), 5);
        assert!(a.run.clusters.windows(2).all(|w| w[0] <= w[1]));
        assert!(*a.run.clusters.last().unwrap() >= 2);
        assert_eq!(a.run.evals.len(), 2);
        assert!(a.priors.is_some());
        assert!(a.map.as_ref().unwrap().iter().any(|&c| c >= 0));
        let c = run(&quick(), Seed::root(6)).unwrap();
        assert_ne!(a.run.steps, c.run.steps);
    }

    #[test]
    fn the_author_reading_runs_in_the_published_world_and_thesis_keys_are_unchanged() {
        let thesis = serde_json::to_string(&RunConfig::new(1.0, 0.1, 0.3, 5, false)).unwrap();
        for key in ["world", "initial_weights", "auxiliary_learning"] {
            assert!(!thesis.contains(key), "{key} in a thesis cell's key");
        }
        let mut c = RunConfig::author(1.0, 1.0, 0.3, 3).evaluated(vec![0, 3], 2, 20);
        c.agent.max_steps = 2000;
        c.priors = true;
        let back: RunConfig = serde_json::from_str(&serde_json::to_string(&c).unwrap()).unwrap();
        assert_eq!(back, c);
        let a = run(&c, Seed::root(9)).unwrap();
        assert_eq!(a, run(&c, Seed::root(9)).unwrap());
        assert!(a.run.clusters[0] >= 1);
        // Every evaluation is a finite return.
        let first = &a.run.evals[0];
        assert!(first.returns.iter().all(|r| r.is_finite()));
        assert!(a.priors.is_some());
    }

    #[test]
    fn feature_goal_matches_the_target_region() {
        let t = FeatureGoal {
            pattern: task_pattern(0),
            rewards: REWARDS,
            sensor: Fe,
        };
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
