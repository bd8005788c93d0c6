//! F5.9: the number of SOM nodes storing up to 1000 tasks, for several
//! growth thresholds G_T (thesis section 5.4.1, Fig. 5.9), under one
//! reading.
//!
//! As the author's `main.m` and `SOMscalingcode.m` do it: 1000 point goals
//! uniform over `[1, 29]^2` (`1 + 28 rand`), each learned for 1000
//! episodes by epsilon-greedy Q(lambda) from its own seed; then, for each
//! repeat, tasks are added to an empty knowledge base one at a time, the
//! first task first and then drawn with replacement from the 1000, each
//! addition training the map on its nodes plus the new task (300 passes in
//! the author's code, whose schedule constants stay those of 1000 passes:
//! `GSOM_add_new.m` hard-codes `tau1 = 1000/log(Zo)` and `exp(-(n-1)/1000)`).
//!
//! The 1000 learned tasks are shared by every cell of a reading: they are
//! learned in chunks, each computed once per process by whichever cell
//! needs it first; cells start at different chunks, so the pool's workers
//! learn different chunks at the same time.

use std::collections::HashMap;
use std::path::Path;
use std::sync::{Arc, Mutex, OnceLock};

use agents::EvalSchedule;
use agents::transfer::{Method, TransferConfig};
use rl_core::features::FeatureMap;
use rl_core::seed::Seed;
use serde::{Deserialize, Serialize};
use som_transfer::{GrowthKind, KnowledgeBase, NewNodeError, SmallMap, SomParams, SquareGrowth};

use super::setup::{self, Ch5Error, INITIAL_SIDE, Representation};
use crate::Error;
use crate::reproduce::figure::{Colour, Legend, LinePlot, Series, write_figure};
use crate::reproduce::format::sig;
use crate::reproduce::report::report_error;
use crate::reproduce::table::Table;
use crate::reproduce::{Claim, MdTable, Mode, Reading, ReportSection};
use crate::targets::common::{Done, Experiment, RunCell, by_mode, run_id, write_series};

/// The growth thresholds compared (the thesis's Fig. 5.9 shows "different
/// values of G_T" without listing them; 0.3 is section 5.4.1's). Under the
/// author's schedule G_T = 0.1 grows the map at almost every pass (a
/// quick run passed 10,000 nodes), so the smallest is 0.3.
pub const GROWTH_THRESHOLDS: [f64; 3] = [0.3, 0.5, 1.0];

/// The map never grows past this many nodes (16 x 16). An addition costs
/// about `passes x N^2` node updates, so an uncapped map that keeps
/// growing would take hours; a run that reaches the cap is reported.
pub const MAX_NODES: usize = 256;

/// The task counts of the table (`SOMscalingcode.m`'s `tsks`).
const CHECKPOINTS: [usize; 8] = [5, 10, 50, 100, 250, 500, 750, 1000];

/// Tasks per memoised chunk.
const CHUNK: usize = 25;

/// Root of the point tasks' streams (goals and learning).
pub const TASKS_SEED: u64 = 2019;

/// The F5.9 target under one reading.
#[derive(Debug, Clone, Copy)]
pub struct SomScaling(pub Reading);

/// The pool of learned point tasks.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PoolConfig {
    /// The reading (world and learner).
    pub reading: Reading,
    /// Point tasks learned.
    pub tasks: usize,
    /// Their learning.
    pub learn: TransferConfig,
    /// Root of their streams.
    pub seed: u64,
    /// Tasks per chunk.
    pub chunk: usize,
}

/// One repeat at one G_T.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ScalingConfig {
    /// The learned tasks.
    pub pool: PoolConfig,
    /// Tasks added, one at a time.
    pub additions: usize,
    /// The map (with this cell's G_T).
    pub som: SomParams,
    /// What a small map does on an addition.
    pub small_map: SmallMap,
}

/// A grid point: the growth threshold.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Point {
    /// G_T.
    pub g_t: f64,
}

/// One cell: one repeat at one G_T.
pub type Cell = RunCell<ScalingConfig, Point>;

/// What a repeat measured.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ScalingOutput {
    /// Nodes after each addition.
    pub nodes: Vec<u32>,
    /// Pool tasks whose learning diverged (left out of the draws).
    pub diverged: usize,
    /// Pool tasks whose last tenth of episodes all reached the goal.
    pub learned_well: usize,
}

fn scale(mode: Mode) -> (usize, u32, Vec<f64>) {
    by_mode(
        mode,
        (16, 2, vec![0.5, 1.0]),
        (1000, 10, GROWTH_THRESHOLDS.to_vec()),
    )
}

/// The map of `reading` with growth threshold `g_t`: the author's with 300
/// passes per addition (`SOMscalingcode.m`: `p.SOM_iter=300`), the
/// thesis's text with its 1000 iterations.
fn som(reading: Reading, g_t: f64) -> SomParams {
    let mut p = setup::som_params(reading);
    if reading == Reading::Author {
        p.iterations = 300;
    }
    // The presets' new-node errors: 0 in the author's code, the mean of the
    // old ones in Algorithm 6.
    let new_error = match reading {
        Reading::Author => NewNodeError::Zero,
        Reading::Thesis => NewNodeError::Mean,
    };
    let growth = SquareGrowth::new(g_t, new_error).expect("the G_T constants are positive");
    p.growth = GrowthKind::Square(growth);
    p.max_nodes = MAX_NODES;
    p
}

impl Experiment for SomScaling {
    type Cell = Cell;
    type Output = ScalingOutput;
    type RunError = Ch5Error;

    fn id(&self) -> &'static str {
        setup::target_id(self.0, "F5.9", "F5.9-author")
    }

    fn title(&self) -> &'static str {
        match self.0 {
            Reading::Thesis => {
                "SOM nodes against the number of stored tasks, up to 1000, for several G_T (Fig. 5.9), thesis reading"
            }
            Reading::Author => {
                "SOM nodes against the number of stored tasks, up to 1000, for several G_T (Fig. 5.9), author's reading"
            }
        }
    }

    fn reading(&self) -> Option<Reading> {
        Some(self.0)
    }

    fn grid(&self, mode: Mode) -> Vec<(String, Cell)> {
        let (tasks, repeats, thresholds) = scale(mode);
        let mut learn = setup::preset(self.0, Method::epsilon_greedy());
        learn.episodes = setup::episodes(mode);
        learn.eval.schedule = EvalSchedule::At(vec![]);
        let pool = PoolConfig {
            reading: self.0,
            tasks,
            learn,
            seed: TASKS_SEED,
            chunk: CHUNK,
        };
        let mut cells = vec![];
        for g_t in thresholds {
            for run in 0..repeats {
                cells.push((
                    run_id(&format!("gt={g_t}"), run),
                    RunCell {
                        point: Point { g_t },
                        run,
                        config: ScalingConfig {
                            pool: pool.clone(),
                            additions: tasks,
                            som: som(self.0, g_t),
                            small_map: setup::small_map(self.0),
                        },
                    },
                ));
            }
        }
        cells
    }

    fn run(&self, cell: &Cell, seed: Seed) -> Result<ScalingOutput, Ch5Error> {
        let c = &cell.config;
        let start = (cell.run as usize * 7 + (cell.point.g_t * 31.0) as usize) % chunks(&c.pool);
        let pool = pool(&c.pool, start)?;
        let all: Vec<&Option<Vec<f64>>> =
            pool.iter().flat_map(|c| c.iter().map(|(w, _)| w)).collect();
        let usable: Vec<&Vec<f64>> = all.iter().filter_map(|w| w.as_ref()).collect();
        let diverged = all.len() - usable.len();
        if usable.is_empty() {
            return Ok(ScalingOutput {
                nodes: vec![],
                diverged,
                learned_well: 0,
            });
        }
        let mut rng = seed.child("kb").rng();
        let draw = seed.child("draw");
        let dim = usable[0].len();
        let mut kb = KnowledgeBase::new(dim, INITIAL_SIDE, c.som, c.small_map, &mut rng)?;
        let mut nodes = Vec::with_capacity(c.additions);
        for k in 0..c.additions {
            // Once the map can no longer grow (the 16 x 16 cap: the next
            // square, 289, exceeds it) its node count is final, so the
            // remaining additions are counted without training the map:
            // the counts are those of training every addition (their draws
            // come from their own seeds, and nothing else reads `rng`).
            // This is what makes a capped repeat cheap: an addition at
            // 256 nodes costs about 300 x 257 x 256 x 257 operations.
            if !kb.som().params().growth.can_grow(kb.som()) {
                nodes.push(kb.som().len() as u32);
                continue;
            }
            // The first task first, then draws with replacement
            // (`SOMscalingcode.m`: `ips={ww{1}}`, then `ww{randi(length(ww))}`).
            // Draw k is the value of its own seed modulo the pool size
            // (uniform up to a bias below pool / 2^64).
            let i = if k == 0 {
                0
            } else {
                (draw.index(k as u64).value() % usable.len() as u64) as usize
            };
            kb.add_task(usable[i], &mut rng)?;
            nodes.push(kb.som().len() as u32);
        }
        Ok(ScalingOutput {
            nodes,
            diverged,
            learned_well: pool
                .iter()
                .map(|c| c.iter().filter(|(_, w)| *w).count())
                .sum(),
        })
    }

    fn section(&self, mode: Mode, done: &[Done<Self>], dir: &Path) -> Result<ReportSection, Error> {
        let err = report_error(self.id());
        let first = done.first().ok_or_else(|| err("no cells".into()))?;
        let (tasks, repeats, thresholds) = scale(mode);
        let curves: Vec<(f64, Vec<f64>)> = thresholds
            .iter()
            .map(|&g| {
                let runs: Vec<Vec<f64>> = done
                    .iter()
                    .filter(|(c, _)| c.point.g_t == g)
                    .map(|(_, o)| o.nodes.iter().map(|&n| f64::from(n)).collect())
                    .collect();
                (g, agents::stats::mean_curve(&runs))
            })
            .collect();
        let checkpoints: Vec<usize> = CHECKPOINTS
            .iter()
            .copied()
            .filter(|&k| k <= tasks)
            .collect();
        let checkpoints = if checkpoints.is_empty() {
            vec![tasks]
        } else {
            checkpoints
        };
        let mut header = vec!["G_T".to_string()];
        header.extend(checkpoints.iter().map(|k| format!("{k} tasks")));
        let mut comparison = MdTable::new(
            "Mean nodes (and nodes per task) after k tasks, over the repeats. The thesis's Fig. 5.9 has no printed \
             numbers: its claim is that nodes per task falls as tasks accumulate.",
            &header,
        );
        for (g, c) in &curves {
            let mut row = vec![g.to_string()];
            for &k in &checkpoints {
                row.push(match c.get(k - 1) {
                    Some(n) => format!("{} ({})", sig(*n, 3), sig(n / k as f64, 2)),
                    None => "-".into(),
                });
            }
            comparison.push(row);
        }
        let per_task = |c: &[f64], k: usize| c.get(k - 1).map_or(f64::NAN, |n| n / k as f64);
        let small = checkpoints.first().copied().unwrap_or(1);
        let big = tasks;
        let mid = checkpoints
            .iter()
            .copied()
            .rev()
            .find(|&k| k > small && k < big)
            .unwrap_or(big);
        let falls = curves
            .iter()
            .filter(|(_, c)| {
                per_task(c, big) < per_task(c, mid) && per_task(c, mid) < per_task(c, small)
            })
            .count();
        let inefficient = curves
            .iter()
            .filter(|(_, c)| c.get(small - 1).is_some_and(|&n| n > small as f64))
            .count();
        let evidence = |k: usize| {
            curves
                .iter()
                .map(|(g, c)| format!("G_T {g}: {}", sig(per_task(c, k), 3)))
                .collect::<Vec<_>>()
                .join(", ")
        };
        let claims = vec![
            Claim::new(
                "as the number of learned tasks increases, the number of SOM nodes required per task decreases",
                format!("for every G_T, nodes per task at {big} tasks < at {mid} < at {small}"),
                falls == curves.len() && !curves.is_empty(),
                format!(
                    "nodes per task at {small}: {}; at {mid}: {}; at {big}: {}",
                    evidence(small),
                    evidence(mid),
                    evidence(big)
                ),
            ),
            Claim::new(
                "for a small number of tasks the SOM representation may not be efficient: more nodes than tasks",
                format!("after {small} tasks the map has more than {small} nodes, for most G_T"),
                2 * inefficient > curves.len(),
                format!("{inefficient} of {} G_T: {}", curves.len(), evidence(small)),
            ),
        ];
        let xs: Vec<f64> = (1..=tasks).map(|k| k as f64).collect();
        let lines = |f: &dyn Fn(usize, f64) -> f64| -> Vec<Series> {
            curves
                .iter()
                .enumerate()
                .map(|(i, (g, c))| {
                    Series::line(
                        format!("G_T {g}"),
                        c.iter().enumerate().map(|(k, &n)| (xs[k], f(k + 1, n))),
                        Colour::Palette(i),
                    )
                })
                .collect()
        };
        let panels = [
            LinePlot::new(
                format!("{}: SOM nodes", self.id()),
                "tasks stored",
                "nodes",
                lines(&|_, n| n),
            )
            .legend_at(Legend::LowerRight),
            LinePlot::new(
                format!("{}: nodes per task", self.id()),
                "tasks stored",
                "nodes per task",
                lines(&|k, n| n / k as f64),
            )
            .logarithmic_x()
            .legend_at(Legend::UpperRight),
        ];
        let figure = write_figure(
            dir,
            &format!("{}.svg", self.id().replace('.', "_").to_lowercase()),
            "mean SOM nodes, and nodes per task, against the tasks stored, for each G_T",
            &panels,
            (520, 380),
        )?;
        let mut columns: Vec<(String, Vec<f64>)> = vec![("tasks".into(), xs.clone())];
        for (g, c) in &curves {
            columns.push((format!("nodes_gt{g}"), c.clone()));
        }
        let files = write_series(self.id(), dir, "nodes", Table::from_named_columns(&columns))?;
        let o = &first.1;
        let capped = done
            .iter()
            .filter(|(_, o)| o.nodes.last().is_some_and(|&n| n as usize >= MAX_NODES))
            .count();
        Ok(ReportSection {
            id: self.id().into(),
            title: self.title().into(),
            computed: format!(
                "Reading `{}`: {} point goals (radius 1) uniform over [1, 29]^2, each learned by epsilon-greedy Q(lambda) \
                 (eps 0.3, {} episodes, linear features, {} weights per task) from the fixed root {}; {} diverged and were left \
                 out, {} reached the goal in all of their last tenth of episodes. Each repeat adds {} tasks to an empty 2 x 2 map, \
                 the first task first and then drawn with replacement; each addition trains on the nodes plus the task ({} iterations{}).",
                setup::reading_name(self.0),
                tasks,
                first.0.config.pool.learn.episodes,
                setup::world(self.0).linear_features().dim() * setup::ACTIONS,
                TASKS_SEED,
                o.diverged,
                o.learned_well,
                first.0.config.additions,
                first.0.config.som.iterations,
                match self.0 {
                    Reading::Author => ", the schedule of 1000 as GSOM_add_new.m hard-codes it",
                    Reading::Thesis => ", the thesis text's schedule",
                }
            ),
            runs: format!(
                "{repeats} repeats x {} additions per G_T (thesis: up to 1000 tasks; author's code: 10 repeats); \
                 {capped} of {} repeats reached the cap of {MAX_NODES} nodes",
                first.0.config.additions,
                done.len()
            ),
            comparison,
            tables: vec![],
            claims,
            figures: vec![figure],
            files,
        })
    }
}

fn chunks(p: &PoolConfig) -> usize {
    p.tasks.div_ceil(p.chunk.max(1)).max(1)
}

/// A chunk's learned tasks: each task's weights, or `None` if it diverged;
/// and whether it learned well.
type Chunk = Vec<(Option<Vec<f64>>, bool)>;

type ChunkMemo = Mutex<HashMap<String, Arc<OnceLock<Result<Arc<Chunk>, String>>>>>;

/// Chunks kept; when full the memo is emptied (recomputed bit for bit).
const CHUNK_CAPACITY: usize = 256;

fn chunk_memo() -> &'static ChunkMemo {
    static MEMO: OnceLock<ChunkMemo> = OnceLock::new();
    MEMO.get_or_init(|| Mutex::new(HashMap::new()))
}

fn chunk(p: &PoolConfig, index: usize) -> Result<Arc<Chunk>, Ch5Error> {
    let key = serde_json::to_string(&(p, index)).map_err(|e| Ch5Error::Shared(e.to_string()))?;
    let slot = {
        let mut m = chunk_memo().lock().unwrap_or_else(|e| e.into_inner());
        if m.len() >= CHUNK_CAPACITY && !m.contains_key(&key) {
            m.clear();
        }
        m.entry(key).or_default().clone()
    };
    slot.get_or_init(|| {
        learn_chunk(p, index)
            .map(Arc::new)
            .map_err(|e| e.to_string())
    })
    .clone()
    .map_err(Ch5Error::Shared)
}

fn learn_chunk(p: &PoolConfig, index: usize) -> Result<Chunk, Ch5Error> {
    let world = setup::world(p.reading);
    let features = setup::features(&world, Representation::Linear);
    let root = Seed::root(p.seed).child(setup::reading_name(p.reading));
    let goals = world.random_point_tasks(p.tasks, &mut root.child("goals").rng());
    let lo = index * p.chunk;
    let hi = (lo + p.chunk).min(p.tasks);
    let mut out = Vec::with_capacity(hi.saturating_sub(lo));
    for (i, task) in goals.iter().enumerate().take(hi).skip(lo) {
        let seed = root.child("task").index(i as u64);
        let l = setup::learn(
            &world,
            &features,
            task,
            agents::transfer::SourceLibrary::new(vec![])?,
            &p.learn,
            seed,
        )?;
        let tail = (l.output.episodes.len() / 10).max(1);
        let well = l.output.episodes.len() == p.learn.episodes as usize
            && l.output
                .episodes
                .iter()
                .rev()
                .take(tail)
                .all(|e| e.reached_goal);
        out.push(match l.diverged {
            Some(_) => (None, false),
            None => (Some(l.q.weights().to_vec()), well),
        });
    }
    Ok(out)
}

/// Every chunk of the pool, in order, learning them from chunk `start` on.
fn pool(p: &PoolConfig, start: usize) -> Result<Vec<Arc<Chunk>>, Ch5Error> {
    let n = chunks(p);
    let mut parts: Vec<Option<Arc<Chunk>>> = vec![None; n];
    for k in 0..n {
        let i = (start + k) % n;
        parts[i] = Some(chunk(p, i)?);
    }
    Ok(parts.into_iter().flatten().collect())
}
