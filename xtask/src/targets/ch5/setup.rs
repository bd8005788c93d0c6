//! The ch. 5 binding shared by F5.4-F5.9: the stimulus world
//! (`evobot_sim::stimulus_world`), its learners (`agents::transfer`) and
//! the knowledge base (`som_transfer`) under the thesis's reading and the
//! author's (issue 10), the source tasks learned and stored task by task,
//! and transfer runs that report a divergence instead of failing.
//!
//! | what | thesis reading | author reading |
//! |---|---|---|
//! | world | [`StimulusWorld::thesis`]: 100 bins per axis, 204 linear features | [`StimulusWorld::author`]: 30 bins per axis, 64 features |
//! | learner | [`TransferConfig::thesis`]: zero weights, alpha shared by the active features, eq. 2.7 moves every traced weight | [`TransferConfig::author`]: weights uniform in `[0, 1)`, alpha per feature, only the taken action's trace column moves (`Q_learnfromSOM_explore.m` lines 63-77, `Q_learn.m` 36-53) |
//! | evaluation | the learning task in the learning world | [`EvalTask::Separate`]: [`StimulusWorld::eval_task`] (no bump penalty) from [`StimulusWorld::for_evaluation`]'s starts (`calcret.m`) |
//! | advice | per step (Algorithm 7) | once per episode (`Q_learnfromSOM_explore.m`) |
//! | SOM | [`SomParams::thesis_text`] with the author's kappa0 = 0.1, map kept | [`SomParams::author`], a map of at most 4 nodes re-initialised (`GSOM_add_new.m`) |
//!
//! Both readings run Q(lambda) with alpha 0.3, gamma 0.9, lambda 0.9 and no
//! Watkins cut (section 5.4.1, `parameters.m`); the thesis's with
//! `rl_core`'s `QLambda` (eq. 2.7), the author's with `rl_core`'s
//! `ColumnQLambda` (`w(:,a) += alpha err e(:,a)`, every trace column
//! decaying). A divergence of either is caught ([`Divergence`]).

use std::collections::HashMap;
use std::sync::{Arc, Mutex, OnceLock};

use agents::EvalSchedule;
use agents::transfer::{
    EvalTask, Method, SomAdvice, SourceLibrary, TransferConfig, TransferError, TransferOutput,
    TransferRun,
};
use evobot_sim::stimulus_world::{
    StimulusFeatures, StimulusState, StimulusTabular, StimulusTask, StimulusWorld,
};
use rl_core::RlError;
use rl_core::features::{ActiveFeatures, FeatureMap};
use rl_core::seed::Seed;
use rl_core::value::LinearQ;
use serde::{Deserialize, Serialize};
use som_transfer::{KnowledgeBase, SmallMap, SomError, SomParams};

use crate::reproduce::{Mode, Reading};
use crate::targets::common::by_mode;

/// The side of the initial map: the thesis's N = 4 (section 5.4.1).
pub const INITIAL_SIDE: usize = 2;

/// The five tasks of section 5.4.1, in the order they are learned and
/// stored (the thesis numbers them in that order: "task 1 ... is the first
/// task learned by the agent").
pub const TASKS: [usize; 5] = [1, 2, 3, 4, 5];

/// The root of the source tasks' streams: every ch. 5 figure of a reading
/// uses the same learned tasks and knowledge bases for run `r` (F5.4 draws
/// the maps F5.5-F5.8 are advised by); `--seed` varies the target runs.
pub const SOURCES_SEED: u64 = 2018;

/// The thesis's id of a target under `reading`: `base` for the thesis's,
/// `base-author` for the author's.
pub fn target_id(reading: Reading, thesis: &'static str, author: &'static str) -> &'static str {
    by_reading(reading, thesis, author)
}

/// `thesis` under the thesis's reading, `author` under the author's (a
/// target's id, title or parameter).
pub fn by_reading<T>(reading: Reading, thesis: T, author: T) -> T {
    match reading {
        Reading::Thesis => thesis,
        Reading::Author => author,
    }
}

/// The reading's name, as in the report.
pub fn reading_name(reading: Reading) -> &'static str {
    match reading {
        Reading::Thesis => "thesis",
        Reading::Author => "author",
    }
}

/// How value functions are represented (Fig. 5.4a and b).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Representation {
    /// F = F_e + F_a: the stimuli and one-hot bins per axis.
    Linear,
    /// One feature per cell of the bin grid.
    Tabular,
}

impl Representation {
    /// The name used in cell ids and the report.
    pub fn name(self) -> &'static str {
        match self {
            Representation::Linear => "linear",
            Representation::Tabular => "tabular",
        }
    }
}

/// The world's features under one representation.
pub enum Features {
    /// Linear features.
    Linear(StimulusFeatures),
    /// Tabular cells.
    Tabular(StimulusTabular),
}

impl FeatureMap<StimulusState> for Features {
    fn dim(&self) -> usize {
        match self {
            Features::Linear(f) => f.dim(),
            Features::Tabular(f) => f.dim(),
        }
    }

    fn write(&self, s: &StimulusState, out: &mut ActiveFeatures) -> rl_core::Result<()> {
        match self {
            Features::Linear(f) => f.write(s, out),
            Features::Tabular(f) => f.write(s, out),
        }
    }
}

/// The world of `reading`.
pub fn world(reading: Reading) -> StimulusWorld {
    match reading {
        Reading::Thesis => StimulusWorld::thesis(),
        Reading::Author => StimulusWorld::author(),
    }
}

/// The features of `world` under `representation`.
pub fn features(world: &StimulusWorld, representation: Representation) -> Features {
    match representation {
        Representation::Linear => Features::Linear(world.linear_features()),
        Representation::Tabular => Features::Tabular(world.tabular_features()),
    }
}

/// The transfer preset of `reading` with `method`. The author's reading
/// evaluates on the world's evaluation task (`calcret.m`: no bump penalty,
/// starts uniform over the arena), which [`learn`] hands to the run.
pub fn preset(reading: Reading, method: Method) -> TransferConfig {
    match reading {
        Reading::Thesis => TransferConfig::thesis(method),
        Reading::Author => TransferConfig {
            eval_task: EvalTask::Separate,
            ..TransferConfig::author(method)
        },
    }
}

/// Algorithm 7's settings under `reading` with advice probability `advice`.
pub fn advice(reading: Reading, advice: f64) -> SomAdvice {
    let a = match reading {
        Reading::Thesis => SomAdvice::thesis(),
        Reading::Author => SomAdvice::author(),
    };
    SomAdvice { advice, ..a }
}

/// The map's hyperparameters under `reading`. The thesis gives no kappa0;
/// the author's 0.1 (`GSOM_add_new.m`, `etao=0.1`) is used.
pub fn som_params(reading: Reading) -> SomParams {
    match reading {
        Reading::Thesis => SomParams::thesis_text(0.1).expect("kappa0 = 0.1 lies in (0, 1]"),
        Reading::Author => SomParams::author(),
    }
}

/// What a map still at its initial size does when a task is added.
pub fn small_map(reading: Reading) -> SmallMap {
    match reading {
        Reading::Thesis => SmallMap::Keep,
        Reading::Author => SmallMap::Reinitialise,
    }
}

/// Learning episodes of a target or source task: the thesis's 1000 in full
/// mode.
pub fn episodes(mode: Mode) -> u32 {
    by_mode(mode, 60, 1000)
}

/// A target's learning configuration under `reading`: the preset with
/// `episodes` episodes and the thesis's evaluation after every episode
/// (100 greedy roll-outs of 100 steps; 20 in quick mode).
pub fn target_config(mode: Mode, reading: Reading, method: Method) -> TransferConfig {
    let mut c = preset(reading, method);
    c.episodes = episodes(mode);
    c.eval.trials = by_mode(mode, 20, 100);
    c.eval.schedule = EvalSchedule::Every(1);
    c
}

/// The source tasks of one run: learned one after another by
/// epsilon-greedy Q-learning (epsilon 0.3) and added to a knowledge base
/// task by task (section 5.3.1).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SourcesConfig {
    /// The reading.
    pub reading: Reading,
    /// Linear or tabular value functions.
    pub representation: Representation,
    /// Task numbers, in learning and storing order.
    pub tasks: Vec<usize>,
    /// The sources' learning (epsilon-greedy, no evaluation).
    pub learn: TransferConfig,
    /// The map.
    pub som: SomParams,
    /// What a small map does on an addition.
    pub small_map: SmallMap,
    /// Side of the initial map.
    pub initial_side: usize,
    /// Root of the sources' streams ([`SOURCES_SEED`]).
    pub seed: u64,
    /// Which run's sources.
    pub run: u32,
}

impl SourcesConfig {
    /// The five tasks of `reading`, learned for [`episodes`] episodes each,
    /// for run `run`.
    pub fn new(mode: Mode, reading: Reading, representation: Representation, run: u32) -> Self {
        let mut learn = preset(reading, Method::epsilon_greedy());
        learn.episodes = episodes(mode);
        learn.eval.schedule = EvalSchedule::At(vec![]);
        SourcesConfig {
            reading,
            representation,
            tasks: TASKS.to_vec(),
            learn,
            som: som_params(reading),
            small_map: small_map(reading),
            initial_side: INITIAL_SIDE,
            seed: SOURCES_SEED,
            run,
        }
    }
}

/// A run that stopped because its weights diverged (a non-finite TD
/// error): where, and the error.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Divergence {
    /// What diverged (a source task or a method).
    pub what: String,
    /// Episodes completed before it.
    pub episode: u32,
    /// The error.
    pub error: String,
}

/// Why a ch. 5 cell failed.
#[derive(Debug, thiserror::Error)]
pub enum Ch5Error {
    /// A transfer run failed for a reason other than divergence.
    #[error(transparent)]
    Transfer(#[from] TransferError),
    /// The knowledge base failed.
    #[error(transparent)]
    Som(#[from] SomError),
    /// The world refused a task.
    #[error("world: {0}")]
    World(String),
    /// A memoised computation failed in another cell.
    #[error("{0}")]
    Shared(String),
}

/// The learned source tasks of one run and the knowledge base after each
/// addition.
#[derive(Debug, Clone)]
pub struct Sources {
    /// The sources' learned weights, in [`SourcesConfig::tasks`] order.
    pub learned: Vec<LinearQ>,
    /// `kbs[k]`: the knowledge base holding the first `k` tasks (`kbs[0]`
    /// is the initial random map).
    pub kbs: Vec<KnowledgeBase>,
    /// Goals reached in the last tenth of each source's episodes.
    pub late_goals: Vec<f64>,
}

/// Either the sources or the divergence that stopped them.
pub type SourcesResult = Result<Sources, Divergence>;

/// Memoised sources: at most this many are kept; when full, the memo is
/// emptied (they are recomputed on demand, bit for bit).
const MEMO_CAPACITY: usize = 48;

type Memo = Mutex<HashMap<String, Arc<OnceLock<Result<Arc<SourcesResult>, String>>>>>;

fn memo() -> &'static Memo {
    static MEMO: OnceLock<Memo> = OnceLock::new();
    MEMO.get_or_init(|| Mutex::new(HashMap::new()))
}

/// The sources of `config`, computed once per process (cells of several
/// targets and grid points share them).
pub fn sources(config: &SourcesConfig) -> Result<Arc<SourcesResult>, Ch5Error> {
    let key = serde_json::to_string(config).map_err(|e| Ch5Error::Shared(e.to_string()))?;
    let slot = {
        let mut m = memo().lock().unwrap_or_else(|p| p.into_inner());
        if m.len() >= MEMO_CAPACITY && !m.contains_key(&key) {
            m.clear();
        }
        m.entry(key).or_default().clone()
    };
    slot.get_or_init(|| {
        compute_sources(config)
            .map(Arc::new)
            .map_err(|e| e.to_string())
    })
    .clone()
    .map_err(Ch5Error::Shared)
}

/// The root of run `config.run`'s streams (its sources' learning and its
/// knowledge base).
fn run_root(config: &SourcesConfig) -> Seed {
    Seed::root(config.seed)
        .child(reading_name(config.reading))
        .child(config.representation.name())
        .index(u64::from(config.run))
}

/// The knowledge base of `config` after each addition of `tasks`, in
/// order (`[0]` is the initial random map; section 5.3.1: each addition
/// trains the map on its nodes plus the new task), drawn from the run's
/// knowledge-base stream. [`sources`] builds its maps with it; F5.4's
/// ablation builds a second one from transformed value functions on the
/// same stream, so both start from the same initial map.
pub fn knowledge_bases<T: AsRef<[f64]>>(
    config: &SourcesConfig,
    tasks: &[T],
) -> Result<Vec<KnowledgeBase>, Ch5Error> {
    let dim = tasks.first().map_or(0, |t| t.as_ref().len());
    let mut rng = run_root(config).child("kb").rng();
    grow_knowledge_base(
        dim,
        (config.initial_side, config.som, config.small_map),
        tasks,
        &mut rng,
    )
}

/// A knowledge base of `dim`-long value functions from a random
/// `side x side` map, after each addition of `tasks` in order (`[0]` is the
/// initial map), every draw from `rng`: the one build of every ch. 5 map
/// (the stimulus world's and the robot's, F5.11).
pub fn grow_knowledge_base<T: AsRef<[f64]>>(
    dim: usize,
    (side, som, small_map): (usize, SomParams, SmallMap),
    tasks: &[T],
    rng: &mut rl_core::seed::RlRng,
) -> Result<Vec<KnowledgeBase>, Ch5Error> {
    let mut kb = KnowledgeBase::new(dim, side, som, small_map, rng)?;
    let mut kbs = vec![kb.clone()];
    for t in tasks {
        kb.add_task(t.as_ref(), rng)?;
        kbs.push(kb.clone());
    }
    Ok(kbs)
}

fn compute_sources(config: &SourcesConfig) -> Result<SourcesResult, Ch5Error> {
    let world = world(config.reading);
    let features = features(&world, config.representation);
    let root = run_root(config);
    let mut learned = Vec::new();
    let mut late_goals = Vec::new();
    for &number in &config.tasks {
        let task = world
            .task(number)
            .map_err(|e| Ch5Error::World(e.to_string()))?;
        let none = SourceLibrary::new(vec![])?;
        let seed = root.child("task").index(number as u64);
        let run = learn(&world, &features, &task, none, &config.learn, seed)?;
        if let Some(mut d) = run.diverged {
            d.what = format!("source task {number}");
            return Ok(Err(d));
        }
        let tail = (run.output.episodes.len() / 10).max(1);
        let reached = run.output.episodes.iter().rev().take(tail);
        late_goals.push(reached.filter(|e| e.reached_goal).count() as f64 / tail as f64);
        learned.push(run.q);
    }
    let weights: Vec<&[f64]> = learned.iter().map(LinearQ::weights).collect();
    let kbs = knowledge_bases(config, &weights)?;
    Ok(Ok(Sources {
        learned,
        kbs,
        late_goals,
    }))
}

/// A finished (or diverged) learning run.
pub struct Learning {
    /// What it measured up to the end or the divergence.
    pub output: TransferOutput,
    /// The learned weights.
    pub q: LinearQ,
    /// Set if the weights diverged.
    pub diverged: Option<Divergence>,
}

/// Runs `config` on `task` like `agents::transfer::run`, but a divergence (a
/// non-finite TD error or value) ends the run early and is returned in
/// [`Learning::diverged`] with what was measured so far. With
/// [`EvalTask::Separate`] the evaluations score `world`'s evaluation task
/// of `task` from its evaluation starts.
pub fn learn(
    world: &StimulusWorld,
    features: &Features,
    task: &StimulusTask,
    library: SourceLibrary,
    config: &TransferConfig,
    seed: Seed,
) -> Result<Learning, Ch5Error> {
    let eval_task = world.eval_task(task);
    let mut run = TransferRun::new(world.clone(), features, task, library, config, seed)?;
    if config.eval_task == EvalTask::Separate {
        run = run.evaluate_on(world.for_evaluation(), &eval_task)?;
    }
    let schedule = config.eval.schedule.clone();
    let mut diverged = None;
    let step = |run: &mut TransferRun<'_, _, _, _>, k: u32| -> Result<(), TransferError> {
        if k > 0 {
            run.episode()?;
        }
        if schedule.due(k) {
            run.evaluate()?;
        }
        Ok(())
    };
    for k in 0..=config.episodes {
        match step(&mut run, k) {
            Ok(()) => {}
            Err(TransferError::Rl(e @ RlError::NonFinite { .. })) => {
                diverged = Some(Divergence {
                    what: String::new(),
                    episode: run.output().episodes.len() as u32,
                    error: e.to_string(),
                });
                break;
            }
            Err(e) => return Err(e.into()),
        }
    }
    let learned = run.finish();
    Ok(Learning {
        output: learned.output,
        q: learned.q,
        diverged,
    })
}

/// The world's actions.
pub const ACTIONS: usize = StimulusWorld::ACTIONS;
