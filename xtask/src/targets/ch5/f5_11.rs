//! F5.11: the robot experiment of section 5.4.2 in simulation. One EvoBot
//! in the 1.8 m x 1.8 m arena of Fig. 5.10 (`evobot_sim::robot_arena`)
//! first explores at random for an hour of robot time, clustering its
//! environment features (Algorithm 1) and learning one value function per
//! discovered cluster off policy (Algorithm 2, `agents::discovery`); the
//! value functions of the clusters at S1, S2 and S3 are stored in a SOM
//! knowledge base (Algorithm 6); then each target task T1-T3 is learned for
//! 300 s with SOM-advised exploration (Algorithm 7) and with epsilon-greedy
//! exploration, epsilon = 0.7, and their returns are compared (Fig. 5.11).
//!
//! The author published no code for this experiment, so it has one
//! reading. Choices where the thesis is silent (each also in
//! docs/thesis-map.md):
//! - the hour of exploration is 12,000 actions of 300 ms (the arena's 3.3
//!   Hz), one episode from one random start;
//! - Algorithm 1 with n = 1 and a seed variance of 0.1, rewards +100 /
//!   -100 (too close to an obstacle) / -10 as the targets';
//! - the sources learn by Q(lambda) (alpha 0.3, gamma 0.9, lambda 0.9, the
//!   simulations' parameters, "the same as those used in the
//!   simulations") with Watkins's cut, since the behaviour is uniformly
//!   random and the learning off policy;
//! - a run of 300 s is one episode of at most 1000 actions from a random
//!   start that ends at the goal (10 cm radius); its return is the sum of
//!   its rewards;
//! - every target is advised by the knowledge base of S1-S3 as it stands
//!   after the exploration (the thesis learns the targets "sequentially";
//!   whether each learned target was added to the map first is not said).

use std::path::Path;

use agents::discovery::{DiscoveryRun, DiscoveryWorld, Sensor};
use agents::transfer::{self, Method, SourceLibrary, TransferConfig, TransferError};
use agents::{AgentConfig, DiscoveryConfig, EvalConfig, EvalSchedule, LearnerConfig};
use cluster::discovery::GoalRule;
use cluster::pattern::{FeaturePattern, Want};
use evobot_sim::robot_arena::{RobotArena, RobotFeatures, RobotGoal, RobotState};
use rl_core::RlError;
use rl_core::features::FeatureMap;
use rl_core::seed::Seed;
use rl_core::task::GoalRewards;
use serde::{Deserialize, Serialize};
use som_transfer::{SmallMap, SomParams};

use super::compare::mean_or_nan;
use super::setup::{self, Ch5Error};
use crate::Error;
use crate::reproduce::figure::{Colour, Legend, LinePlot, Series, write_figure};
use crate::reproduce::format::sig;
use crate::reproduce::report::report_error;
use crate::reproduce::table::Table;
use crate::reproduce::{Claim, FigureRef, MdTable, Mode, Reading, ReportSection};
use crate::targets::common::{Done, Experiment, RunCell, by_mode, run_id, write_series};

/// The target tasks T1-T3.
pub const TARGETS: usize = 3;

/// The root of the exploration phase's streams; `--seed` varies the
/// target runs (as [`setup::SOURCES_SEED`] does for F5.4-F5.9).
pub const EXPLORATION_SEED: u64 = 5411;

/// The F5.11 target.
#[derive(Debug, Clone, Copy)]
pub struct RobotTransfer;

/// Everything one run does.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RobotConfig {
    /// The exploration phase: Algorithm 2 with a uniformly random
    /// behaviour, one episode of the exploration's length.
    pub explore: AgentConfig,
    /// Goal radius of every task, mm.
    pub goal_radius_mm: f64,
    /// The knowledge base's map.
    pub som: SomParams,
    /// What a small map does on an addition.
    pub small_map: SmallMap,
    /// Side of the initial map.
    pub initial_side: usize,
    /// The target runs, in report order: epsilon-greedy, SOM-advised, and
    /// the ablation advised by the sources' own value functions.
    pub methods: Vec<RobotMethod>,
    /// Root of the exploration's streams ([`EXPLORATION_SEED`]).
    pub seed: u64,
}

impl RobotConfig {
    /// The experiment of section 5.4.2 with `explore_steps` actions of
    /// exploration and target runs of `target_steps` actions, exploration
    /// (and advice) probability `epsilon`.
    pub fn new(explore_steps: u32, target_steps: u32, epsilon: f64) -> Self {
        let mut explore = AgentConfig::new(
            LearnerConfig::q_lambda(0.3, 0.9, 0.9, true),
            1.0,
            1,
            explore_steps,
        );
        explore.eval = EvalConfig {
            trials: 1,
            steps: 1,
            schedule: EvalSchedule::At(vec![]),
        };
        explore.discovery = Some(DiscoveryConfig {
            tolerance: 1.0,
            seed_variance: 0.1,
            rewards: GoalRewards::NAVIGATION,
            goal_rule: GoalRule::RoundedCentroid,
            max_auxiliary: None,
            variance_rule: cluster::adaptive::VarianceRule::Eq32,
            starts: agents::DiscoveryStarts::FixedPerRun,
            initial_weights: agents::InitialWeights::Zero,
            auxiliary_learning: cluster::AuxiliaryLearning::OffPolicy,
        });
        let advised = Method::SomAdvised(setup::advice(Reading::Thesis, epsilon));
        let target = |method| {
            let mut c = TransferConfig::thesis(method);
            c.episodes = 1;
            c.max_steps = target_steps;
            c.eval.schedule = EvalSchedule::At(vec![]);
            c
        };
        RobotConfig {
            explore,
            goal_radius_mm: 100.0,
            som: setup::som_params(Reading::Thesis),
            small_map: setup::small_map(Reading::Thesis),
            initial_side: setup::INITIAL_SIDE,
            methods: vec![
                RobotMethod {
                    name: "eps-greedy".into(),
                    advisor: Advisor::None,
                    config: target(Method::EpsilonGreedy { epsilon }),
                },
                RobotMethod {
                    name: "SOM-advised".into(),
                    advisor: Advisor::KnowledgeBase,
                    config: target(advised),
                },
                RobotMethod {
                    name: "source-advised (ablation)".into(),
                    advisor: Advisor::Sources,
                    config: target(advised),
                },
            ],
            seed: EXPLORATION_SEED,
        }
    }
}

/// Who advises a target run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Advisor {
    /// Nobody (epsilon-greedy).
    None,
    /// The SOM knowledge base's nodes (Algorithm 7).
    KnowledgeBase,
    /// The ablation: the sources' learned value functions themselves, as
    /// if the map held exactly one node per source.
    Sources,
}

/// One method of the comparison.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RobotMethod {
    /// Its name in the report.
    pub name: String,
    /// Who advises it.
    pub advisor: Advisor,
    /// Its learning.
    pub config: TransferConfig,
}

/// What one run measured.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RobotOutput {
    /// Rounded centroid of every cluster the exploration formed.
    pub clusters: Vec<String>,
    /// Whether the cluster of S1, S2, S3 (patterns 100, 010, 001) formed.
    pub sources_found: [bool; 3],
    /// Fraction of the exploration's observations at S1, S2, S3.
    pub fe_frequency: Vec<f64>,
    /// Nodes of the knowledge base.
    pub kb_nodes: usize,
    /// Nodes whose most similar stored source is each source found, in
    /// S order (empty entries for sources not found).
    pub nodes_per_source: Vec<usize>,
    /// Per source found (S order): the average return (eq. 3.6, 10 trials
    /// of 300 greedy actions) of its learned values on its own task, and of
    /// zero values (a random walk) from the same starts.
    pub source_eval: Vec<[f64; 2]>,
    /// Per target: the return of each method, in [`RobotConfig::methods`]
    /// order.
    pub returns: Vec<Vec<f64>>,
    /// Per target: whether each method's run reached the goal.
    pub reached: Vec<Vec<bool>>,
    /// Per target: the actions of each method's run.
    pub steps: Vec<Vec<u32>>,
    /// Set if learning diverged (the run then stopped).
    pub diverged: Option<String>,
}

/// The environment features of a robot state (S1-S3).
#[derive(Debug, Clone, Copy)]
pub struct SiteSensor;

impl Sensor<RobotState> for SiteSensor {
    fn sense<'s>(&self, state: &'s RobotState) -> &'s [f64] {
        &state.fe
    }
}

/// The pattern of site `k` alone (`100`, `010`, `001`).
fn site_pattern(k: usize) -> FeaturePattern {
    FeaturePattern::new(
        (0..3)
            .map(|i| if i == k { Want::On } else { Want::Off })
            .collect(),
    )
}

/// Runs the experiment of `config` (run `run`); the target runs draw from
/// `seed`.
pub fn run(config: &RobotConfig, run: u32, seed: Seed) -> Result<RobotOutput, Ch5Error> {
    let env = RobotArena::thesis();
    let layout = env.layout().clone();
    let features = RobotFeatures::thesis();
    // Exploration: the primary pattern 111 (all three sites at once) is
    // never met, so the one episode lasts the whole hour.
    let reported: Vec<FeaturePattern> = std::iter::once(FeaturePattern::new(vec![Want::On; 3]))
        .chain((0..3).map(site_pattern))
        .collect();
    let discovery = DiscoveryWorld {
        env: env.clone(),
        features: &features,
        sensor: SiteSensor,
        primary: reported[0].clone(),
        reported,
    };
    let explore_seed = Seed::root(config.seed)
        .child("explore")
        .index(u64::from(run));
    let (out, explored) =
        DiscoveryRun::run(discovery, &config.explore, explore_seed, &mut |_, _| {})
            .map_err(|e| Ch5Error::World(e.to_string()))?;
    let mut output = RobotOutput {
        clusters: out.patterns.clone(),
        sources_found: [false; 3],
        fe_frequency: out.fe_frequency.clone(),
        kb_nodes: 0,
        nodes_per_source: vec![],
        source_eval: vec![],
        returns: vec![],
        reached: vec![],
        steps: vec![],
        diverged: out
            .diverged
            .as_ref()
            .map(|d| format!("exploration: {}", d.message)),
    };
    if output.diverged.is_some() {
        return Ok(output);
    }
    let values = explored.reported_values();
    let mut sources = Vec::new();
    for k in 0..3 {
        if let Some(q) = values[k + 1] {
            output.sources_found[k] = true;
            sources.push(q.clone());
        }
    }
    if sources.is_empty() {
        return Ok(output);
    }
    // How good is each source at its own task? (The advice is only as good
    // as the sources' greedy actions.)
    let zero = rl_core::value::LinearQ::zeros(env_actions(), features.dim())
        .map_err(TransferError::from)?;
    let eval = rl_core::eval::EvalParams::new(10, 300).map_err(TransferError::from)?;
    let mut k_found = 0;
    for k in 0..3 {
        if !output.sources_found[k] {
            continue;
        }
        let task = explored
            .reported_task(k + 1)
            .ok_or_else(|| Ch5Error::World(format!("no task S{}", k + 1)))?;
        let mut pair = [0.0; 2];
        for (i, q) in [&sources[k_found], &zero].into_iter().enumerate() {
            let mut rng = Seed::root(config.seed)
                .child("source-eval")
                .index(u64::from(run))
                .index(k as u64)
                .rng();
            let mut w = env.clone();
            pair[i] = rl_core::eval::average_return(&mut w, &task, &features, q, eval, &mut rng)
                .map_err(TransferError::from)?;
        }
        output.source_eval.push(pair);
        k_found += 1;
    }
    let weights: Vec<Vec<f64>> = sources.iter().map(|q| q.weights().to_vec()).collect();
    let dim = features.dim() * env_actions();
    let mut rng = Seed::root(config.seed)
        .child("kb")
        .index(u64::from(run))
        .rng();
    let kb = setup::grow_knowledge_base(
        dim,
        (config.initial_side, config.som, config.small_map),
        &weights,
        &mut rng,
    )?
    .pop()
    .ok_or_else(|| Ch5Error::Shared("no map".into()))?;
    output.kb_nodes = kb.som().len();
    output.nodes_per_source = kb.som().nodes_per_task(&weights)?;
    for t in 0..TARGETS {
        let task = RobotGoal::target(&layout, t, config.goal_radius_mm)
            .ok_or_else(|| Ch5Error::World(format!("no target T{}", t + 1)))?;
        let mut returns = Vec::new();
        let mut reached = Vec::new();
        let mut steps = Vec::new();
        for (m, method) in config.methods.iter().enumerate() {
            let library = match method.advisor {
                Advisor::None => SourceLibrary::new(vec![])?,
                Advisor::KnowledgeBase => SourceLibrary::from_knowledge_base(&kb, env_actions())?,
                Advisor::Sources => SourceLibrary::new(sources.clone())?,
            };
            // Every method of a target starts from the same stream, so the
            // start pose and the first exploration coins are shared.
            let s = seed.child("target").index(t as u64);
            match transfer::run(env.clone(), &features, &task, library, &method.config, s) {
                Ok(learned) => {
                    let e = learned.output.episodes.first().copied();
                    returns.push(e.map_or(f64::NAN, |e| e.total_reward));
                    reached.push(e.is_some_and(|e| e.reached_goal));
                    steps.push(e.map_or(0, |e| e.steps));
                }
                Err(TransferError::Rl(e @ RlError::NonFinite { .. })) => {
                    output.diverged = Some(format!("T{} {}: {e}", t + 1, config.methods[m].name));
                    return Ok(output);
                }
                Err(e) => return Err(e.into()),
            }
        }
        output.returns.push(returns);
        output.reached.push(reached);
        output.steps.push(steps);
    }
    Ok(output)
}

fn env_actions() -> usize {
    evobot_sim::robot_arena::RobotAction::ALL.len()
}

/// One cell: one run (exploration, knowledge base, three targets x two
/// methods).
pub type Cell = RunCell<RobotConfig>;

/// Exploration actions: an hour at 3.3 Hz in full mode, a tenth in quick.
fn explore_steps(mode: Mode) -> u32 {
    by_mode(mode, 1200, 12_000)
}

impl Experiment for RobotTransfer {
    type Cell = Cell;
    type Output = RobotOutput;
    type RunError = Ch5Error;

    fn id(&self) -> &'static str {
        "F5.11"
    }

    fn title(&self) -> &'static str {
        "Robot experiment (section 5.4.2, Fig. 5.11): SOM-advised vs epsilon-greedy returns on targets T1-T3, simulated EvoBot"
    }

    fn grid(&self, mode: Mode) -> Vec<(String, Cell)> {
        let runs = by_mode(mode, 2, 10);
        (0..runs)
            .map(|run| {
                let config =
                    RobotConfig::new(explore_steps(mode), RobotArena::STEPS_PER_300_S as u32, 0.7);
                (
                    run_id("", run),
                    RunCell {
                        point: (),
                        run,
                        config,
                    },
                )
            })
            .collect()
    }

    fn run(&self, cell: &Cell, seed: Seed) -> Result<RobotOutput, Ch5Error> {
        run(&cell.config, cell.run, seed)
    }

    fn section(
        &self,
        _mode: Mode,
        done: &[Done<Self>],
        dir: &Path,
    ) -> Result<ReportSection, Error> {
        let err = report_error(self.id());
        let first = done.first().ok_or_else(|| err("no cells".into()))?;
        let c = &first.0.config;
        let names: Vec<&str> = c.methods.iter().map(|m| m.name.as_str()).collect();
        let outs: Vec<&RobotOutput> = done.iter().map(|(_, o)| o).collect();
        let finished: Vec<&RobotOutput> = outs
            .iter()
            .copied()
            .filter(|o| o.returns.len() == TARGETS)
            .collect();
        // returns[t][m]: the runs' returns of method m on target t.
        let returns: Vec<Vec<Vec<f64>>> = (0..TARGETS)
            .map(|t| {
                (0..names.len())
                    .map(|m| finished.iter().map(|o| o.returns[t][m]).collect())
                    .collect()
            })
            .collect();
        let mut header = vec!["target".to_string(), "runs".to_string()];
        header.extend(names.iter().map(|n| format!("{n} return")));
        header.extend(names[1..].iter().map(|n| format!("{n} - {}", names[0])));
        header.push(format!("goal reached ({})", names.join(" / ")));
        header.push("share of actions too close to an obstacle (same order)".into());
        header.push("thesis".into());
        let header: Vec<&str> = header.iter().map(String::as_str).collect();
        let mut comparison = MdTable::new(
            "Return of one 300 s run (1000 actions; ends at the goal) per target, mean over the runs that finished; \
             differences paired by run (the methods of a run share its start and random stream) +- their standard \
             error. The ablation is advised by the sources' own value functions instead of the map's nodes. The \
             thesis's Fig. 5.11 prints no numbers: its text is in the 'thesis' column.",
            &header,
        );
        for (t, r) in returns.iter().enumerate() {
            let mut row = vec![format!("T{}", t + 1), finished.len().to_string()];
            row.extend(r.iter().map(|v| sig(mean_or_nan(v), 4)));
            for v in &r[1..] {
                let (d, se) = paired_difference(v, &r[0]);
                row.push(format!("{} +- {}", sig(d, 3), sig(se, 2)));
            }
            row.push(
                (0..names.len())
                    .map(|m| {
                        finished
                            .iter()
                            .filter(|o| o.reached[t][m])
                            .count()
                            .to_string()
                    })
                    .collect::<Vec<_>>()
                    .join(" / "),
            );
            row.push(
                (0..names.len())
                    .map(|m| {
                        let f: Vec<f64> = finished
                            .iter()
                            .map(|o| {
                                too_close_fraction(o.returns[t][m], o.steps[t][m], o.reached[t][m])
                            })
                            .collect();
                        sig(mean_or_nan(&f), 2)
                    })
                    .collect::<Vec<_>>()
                    .join(" / "),
            );
            row.push("SOM higher; every return negative".into());
            comparison.push(row);
        }
        let found = |k: usize| outs.iter().filter(|o| o.sources_found[k]).count();
        let mut exploration = MdTable::new(
            "The exploration phase per run: clusters formed (rounded centroids over S1 S2 S3), the fraction of \
             observations at each site, and the knowledge base built from the sources found (nodes whose most \
             similar source is each source).",
            &[
                "run",
                "clusters",
                "at S1 / S2 / S3",
                "sources found",
                "KB nodes",
                "nodes per source",
                "each source's greedy return on its own task (learned / zero values)",
            ],
        );
        for (cell, o) in done {
            exploration.push(vec![
                cell.run.to_string(),
                o.clusters.join(" "),
                o.fe_frequency
                    .iter()
                    .map(|f| sig(*f, 2))
                    .collect::<Vec<_>>()
                    .join(" / "),
                (0..3)
                    .filter(|&k| o.sources_found[k])
                    .map(|k| format!("S{}", k + 1))
                    .collect::<Vec<_>>()
                    .join(" "),
                o.kb_nodes.to_string(),
                format!("{:?}", o.nodes_per_source),
                o.source_eval
                    .iter()
                    .map(|p| format!("{} / {}", sig(p[0], 3), sig(p[1], 3)))
                    .collect::<Vec<_>>()
                    .join(", "),
            ]);
        }
        let diverged: Vec<String> = done
            .iter()
            .filter_map(|(cell, o)| {
                o.diverged
                    .as_ref()
                    .map(|d| format!("run {}: {d}", cell.run))
            })
            .collect();
        let all_found = (0..3).all(|k| found(k) == outs.len());
        let listing = |m: usize| {
            returns
                .iter()
                .enumerate()
                .map(|(t, r)| {
                    let (d, se) = paired_difference(&r[m], &r[0]);
                    format!(
                        "T{}: {} vs {} (paired {} +- {} SE)",
                        t + 1,
                        sig(mean_or_nan(&r[m]), 4),
                        sig(mean_or_nan(&r[0]), 4),
                        sig(d, 3),
                        sig(se, 2)
                    )
                })
                .collect::<Vec<_>>()
                .join("; ")
        };
        let higher = |m: usize| {
            returns
                .iter()
                .filter(|r| mean_or_nan(&r[m]) > mean_or_nan(&r[0]))
                .count()
        };
        let negative = finished
            .iter()
            .all(|o| o.returns.iter().all(|p| p.iter().all(|&g| g < 0.0)));
        let one_node = outs
            .iter()
            .filter(|o| o.nodes_per_source.iter().filter(|&&n| n > 0).count() <= 1)
            .count();
        // Are the sources better than a random walk at their own tasks?
        let evals: Vec<[f64; 2]> = outs
            .iter()
            .flat_map(|o| o.source_eval.iter().copied())
            .collect();
        let better = evals.iter().filter(|p| p[0] > p[1]).count();
        let source_quality = format!(
            "Each source's greedy policy on its own task: {better} of {} better than zero values (mean {} vs {}).",
            evals.len(),
            sig(
                mean_or_nan(&evals.iter().map(|p| p[0]).collect::<Vec<_>>()),
                4
            ),
            sig(
                mean_or_nan(&evals.iter().map(|p| p[1]).collect::<Vec<_>>()),
                4
            )
        );
        let mut claims = vec![
            Claim::new(
                "during the random exploration the environment features are clustered, identifying the tasks of \
                 navigating to S1, S2 and S3",
                "in every run the clusters 100, 010 and 001 form",
                all_found,
                format!(
                    "S1 / S2 / S3 found in {} / {} / {} of {} runs",
                    found(0),
                    found(1),
                    found(2),
                    outs.len()
                ),
            ),
            Claim::new(
                "SOM-based exploration accumulates a higher average return than epsilon-greedy exploration (Fig. 5.11)",
                "for each of T1-T3, the mean return of SOM-advised runs exceeds that of epsilon-greedy runs",
                higher(1) == TARGETS && !finished.is_empty(),
                format!(
                    "{} of {TARGETS} targets; {}. The map's nodes are all most similar to one source in {one_node} of {} \
                     runs; advised by the sources themselves (ablation): {} of {TARGETS} targets higher; {}. {source_quality}",
                    higher(1),
                    listing(1),
                    outs.len(),
                    higher(2),
                    listing(2)
                ),
            ),
            Claim::new(
                "the sum of rewards (return) in all the runs is negative",
                "every run's return is below 0, every method",
                negative && !finished.is_empty(),
                format!("{} runs finished", finished.len()),
            ),
        ];
        if !diverged.is_empty() {
            claims.push(Claim::new(
                "learning stays finite",
                "no run diverged",
                false,
                diverged.join("; "),
            ));
        }
        let figures = vec![figure(&names, &returns, dir)?];
        let files = series(self.id(), &names, done, dir)?;
        Ok(ReportSection {
            id: self.id().into(),
            title: self.title().into(),
            computed: format!(
                "One simulated EvoBot (the firmware model of evobot-sim, IR 170/x, slip) in the Fig. 5.10 arena \
                 (our layout: the figure is not dimensioned). Exploration: {} random actions of 300 ms from one random \
                 start, Algorithm 1 (n = 1, seed variance 0.1) on the S1-S3 features, one Q(lambda) value function per \
                 cluster off policy (alpha 0.3, gamma 0.9, lambda 0.9, Watkins's cut), 803 features x 5 actions. \
                 The S1-S3 value functions are stored in a SOM (initial 2 x 2 map, the thesis reading's parameters). \
                 Targets: one run of at most {} actions (300 s) per target and method, eps = advice probability = 0.7, \
                 Q(lambda) as in section 5.4.1, from zero weights. Choices where the thesis is silent: module docs of \
                 xtask/src/targets/ch5/f5_11.rs and docs/thesis-map.md.",
                c.explore.max_steps, c.methods[0].config.max_steps
            ),
            runs: format!(
                "{} runs (thesis: 10 runs of 300 s per target); exploration {} actions ({} robot-minutes; thesis: 1 hour)",
                done.len(),
                c.explore.max_steps,
                sig(f64::from(c.explore.max_steps) * 0.3 / 60.0, 3)
            ),
            comparison,
            tables: vec![exploration],
            claims,
            figures,
            files,
        })
    }
}

/// The fraction of a run's actions that ended too close to an obstacle
/// (-100), recovered from its return: every action scores -10, -100 when
/// too close, +100 at the goal (the last action, if reached; the goal test
/// comes first in `GoalRewards::score`).
fn too_close_fraction(total: f64, steps: u32, reached: bool) -> f64 {
    let n = f64::from(steps);
    if n == 0.0 {
        return f64::NAN;
    }
    let (goal, others) = if reached { (100.0, n - 1.0) } else { (0.0, n) };
    // total = goal - 10 (others - close) - 100 close
    let close = (-(total - goal) - 10.0 * others) / 90.0;
    close / n
}

/// Mean of `a - b` paired by index, and its standard error.
fn paired_difference(a: &[f64], b: &[f64]) -> (f64, f64) {
    let d: Vec<f64> = a.iter().zip(b).map(|(x, y)| x - y).collect();
    super::compare::mean_and_error(&d)
}

fn figure(names: &[&str], returns: &[Vec<Vec<f64>>], dir: &Path) -> Result<FigureRef, Error> {
    let mut series = Vec::new();
    let width = 0.5 / names.len().max(1) as f64;
    for (m, name) in names.iter().enumerate() {
        let dx = (m as f64 - (names.len() as f64 - 1.0) / 2.0) * width;
        let colour = Colour::Palette(m);
        let runs: Vec<(f64, f64)> = returns
            .iter()
            .enumerate()
            .flat_map(|(t, r)| r[m].iter().map(move |&y| ((t + 1) as f64 + dx, y)))
            .collect();
        series.push(Series::markers(format!("{name} (runs)"), runs, colour));
        let means = returns
            .iter()
            .enumerate()
            .map(|(t, r)| ((t + 1) as f64 + dx, mean_or_nan(&r[m])));
        series.push(Series::line(format!("{name} (mean)"), means, colour));
    }
    let plot = LinePlot::new(
        "Return of a 300 s run per target task (1 = T1, 2 = T2, 3 = T3)",
        "target task",
        "return (sum of rewards)",
        series,
    )
    .legend_at(Legend::LowerRight);
    write_figure(
        dir,
        "returns.svg",
        "F5.11: return of each 300 s run (markers) and the mean over the runs (lines) per target task and method",
        &[plot],
        (720, 420),
    )
}

fn series(
    id: &str,
    names: &[&str],
    done: &[Done<RobotTransfer>],
    dir: &Path,
) -> Result<Vec<String>, Error> {
    let mut headers = vec!["run".to_string()];
    let mut columns: Vec<Vec<f64>> = vec![done.iter().map(|(c, _)| f64::from(c.run)).collect()];
    for t in 0..TARGETS {
        for (m, name) in names.iter().enumerate() {
            headers.push(format!("T{} {name}", t + 1));
            columns.push(
                done.iter()
                    .map(|(_, o)| {
                        o.returns
                            .get(t)
                            .and_then(|p| p.get(m))
                            .copied()
                            .unwrap_or(f64::NAN)
                    })
                    .collect(),
            );
        }
    }
    let refs: Vec<(&str, &[f64])> = headers
        .iter()
        .map(String::as_str)
        .zip(columns.iter().map(Vec::as_slice))
        .collect();
    write_series(id, dir, "returns", Table::from_columns(&refs))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_too_close_share_is_recovered_from_the_return() {
        // 10 actions, 3 too close, no goal: 7 x -10 + 3 x -100.
        assert!((too_close_fraction(-370.0, 10, false) - 0.3).abs() < 1e-12);
        // 10 actions, the last at the goal, 2 too close: 100 - 70 - 200.
        assert!((too_close_fraction(-170.0, 10, true) - 0.2).abs() < 1e-12);
        assert!(too_close_fraction(0.0, 0, false).is_nan());
    }

    #[test]
    fn paired_differences_and_their_error() {
        let (d, se) = paired_difference(&[3.0, 5.0, 7.0], &[1.0, 2.0, 3.0]);
        assert!((d - 3.0).abs() < 1e-12);
        // Differences 2, 3, 4: sd 1, se 1 / sqrt 3.
        assert!((se - 1.0 / 3f64.sqrt()).abs() < 1e-12);
        assert!(paired_difference(&[1.0], &[0.0]).1.is_nan());
    }

    #[test]
    fn the_quick_grid_explores_less_than_the_full_one() {
        let q = RobotTransfer.grid(Mode::Quick);
        let f = RobotTransfer.grid(Mode::Full);
        assert_eq!((q.len(), f.len()), (2, 10));
        assert_eq!(f[0].1.config.explore.max_steps, 12_000);
        assert_eq!(f[0].1.config.methods.len(), 3);
    }
}
