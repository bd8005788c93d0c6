//! F5.4: the knowledge base after the five tasks of section 5.4.1 were
//! learned (1000 episodes each) and added task by task, drawn as a map
//! whose nodes are coloured by their most similar task, brightness = that
//! cosine similarity (thesis Fig. 5.4: 8 x 8 with linear features, 5 x 5
//! tabular), under one reading.

use std::fmt::Write as _;
use std::path::Path;

use rl_core::features::FeatureMap;
use rl_core::seed::Seed;
use rl_core::similarity::cosine_similarity;
use serde::{Deserialize, Serialize};

use super::setup::{self, Ch5Error, Divergence, Representation, SourcesConfig, TASKS};
use crate::Error;
use crate::reproduce::format::sig;
use crate::reproduce::report::report_error;
use crate::reproduce::table::Table;
use crate::reproduce::{Claim, FigureRef, MdTable, Mode, Reading, ReportSection, write_file};
use crate::targets::common::{Done, Experiment, RunCell, by_mode, run_id, write_series};
use som_transfer::{Decay, KnowledgeBase};

/// The thesis's map sides (Fig. 5.4a linear, 5.4b tabular).
const THESIS_SIDE: [(Representation, usize); 2] =
    [(Representation::Linear, 8), (Representation::Tabular, 5)];

/// Tasks whose goals are close together (1, 4, 5) and far apart (2, 3).
const CLOSE: [usize; 3] = [1, 4, 5];

/// The F5.4 target under one reading.
#[derive(Debug, Clone, Copy)]
pub struct SomMaps(pub Reading);

/// A grid point: the representation.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Point {
    /// Linear or tabular.
    pub representation: Representation,
}

/// One cell: one run's sources.
pub type Cell = RunCell<SourcesConfig, Point>;

/// One run's map and its analysis.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MapOutput {
    /// Set if a source diverged (then the rest is empty).
    pub diverged: Option<Divergence>,
    /// Each node's grid position.
    pub coords: Vec<(i32, i32)>,
    /// Each node's most similar task (1-based) and that similarity.
    pub best: Vec<(usize, f64)>,
    /// Nodes whose most similar task is task k (index k - 1).
    pub nodes_per_task: Vec<usize>,
    /// Quantization error over the tasks (mean 1 - cos to the winner);
    /// `None` when a source diverged.
    pub quantization_error: Option<f64>,
    /// Topographic error over the tasks.
    pub topographic_error: Option<f64>,
    /// Nodes after each addition (index k: after k + 1 tasks).
    pub nodes_after: Vec<usize>,
    /// Share of each source's last tenth of episodes that reached the goal.
    pub late_goals: Vec<f64>,
    /// Cosine similarity (eq. 5.1) of every pair of the learned value
    /// functions, `[i][j]` for tasks `i + 1` and `j + 1`.
    pub task_cosines: Vec<Vec<f64>>,
    /// The same after the five are centred (their mean subtracted): what
    /// tells the tasks apart once their shared component is gone.
    pub centred_cosines: Vec<Vec<f64>>,
    /// The map as built ([`MapAblation::name`] "as built"), then the
    /// ablations: the same build (stream, order of addition) with one
    /// change each.
    pub ablations: Vec<MapAblation>,
}

/// Where a knowledge base's nodes are after the five additions.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MapAblation {
    /// What differs from the build of the reading.
    pub name: String,
    /// Nodes of the final map.
    pub nodes: usize,
    /// Nodes whose most similar (stored) task is task k (index k - 1).
    pub nodes_per_task: Vec<usize>,
    /// Each task's cosine to its most similar node of the final map.
    pub winner_similarity: Vec<f64>,
    /// Mean cosine of the nodes to task 1 after the first addition and
    /// after the last.
    pub nodes_to_first: (f64, f64),
}

impl MapAblation {
    /// Measures the maps `kbs` (after each addition, `[0]` the initial
    /// map) against the `tasks` they stored.
    fn measure<T: AsRef<[f64]>>(
        name: &str,
        kbs: &[KnowledgeBase],
        tasks: &[T],
    ) -> Result<Self, Ch5Error> {
        let no_map = || Ch5Error::Shared("no map".into());
        let last = kbs.last().ok_or_else(no_map)?;
        let first_task = tasks.first().ok_or_else(no_map)?.as_ref();
        let to_first = |kb: &KnowledgeBase| -> Result<f64, Ch5Error> {
            let som = kb.som();
            let mut sum = 0.0;
            for i in 0..som.len() {
                sum += som.similarity(i, first_task)?;
            }
            Ok(sum / som.len().max(1) as f64)
        };
        Ok(MapAblation {
            name: name.into(),
            nodes: last.som().len(),
            nodes_per_task: last.som().nodes_per_task(tasks)?,
            winner_similarity: tasks
                .iter()
                .map(|t| last.most_similar_node(t.as_ref()).map(|(_, c)| c))
                .collect::<Result<_, _>>()?,
            nodes_to_first: (to_first(kbs.get(1).ok_or_else(no_map)?)?, to_first(last)?),
        })
    }
}

/// The one-change variants of the knowledge-base build of `config`: a
/// neighbourhood that fits the map (sigma0 = 1 instead of 50, which spans
/// every map F5.4 reaches for most of its training) and, under the
/// thesis's reading, the author's learning-rate decay (tau2 = 1000 instead
/// of the text's 0.1, after which kappa is negligible from the second
/// iteration on).
fn build_ablations(config: &SourcesConfig) -> Vec<(&'static str, SourcesConfig)> {
    let mut out = vec![];
    let mut narrow = config.clone();
    narrow.som.sigma0 = 1.0;
    out.push(("sigma0 = 1 instead of 50", narrow));
    if config.reading == Reading::Thesis {
        let mut slow = config.clone();
        slow.som.kappa_decay = Decay::Exponential { tau: 1000.0 };
        let mut both = slow.clone();
        both.som.sigma0 = 1.0;
        out.push((
            "kappa decay tau2 = 1000 (the author's) instead of 0.1",
            slow,
        ));
        out.push(("both: sigma0 = 1 and tau2 = 1000", both));
    }
    out
}

/// Cosine similarity (eq. 5.1) of every pair of `tasks`.
fn pairwise_cosines<T: AsRef<[f64]>>(tasks: &[T]) -> Result<Vec<Vec<f64>>, Ch5Error> {
    tasks
        .iter()
        .map(|a| {
            tasks
                .iter()
                .map(|b| {
                    cosine_similarity(a.as_ref(), b.as_ref()).map_err(|e| Ch5Error::Som(e.into()))
                })
                .collect()
        })
        .collect()
}

/// `tasks` minus their mean vector: the part of each value function that
/// differs from the others (the ablation's inputs).
fn centred(tasks: &[&[f64]]) -> Vec<Vec<f64>> {
    let dim = tasks.first().map_or(0, |t| t.len());
    let mut mean = vec![0.0; dim];
    for t in tasks {
        for (m, x) in mean.iter_mut().zip(t.iter()) {
            *m += x;
        }
    }
    let n = tasks.len().max(1) as f64;
    mean.iter_mut().for_each(|m| *m /= n);
    tasks
        .iter()
        .map(|t| t.iter().zip(&mean).map(|(x, m)| x - m).collect())
        .collect()
}

impl Experiment for SomMaps {
    type Cell = Cell;
    type Output = MapOutput;
    type RunError = Ch5Error;

    fn id(&self) -> &'static str {
        setup::target_id(self.0, "F5.4", "F5.4-author")
    }

    fn title(&self) -> &'static str {
        setup::by_reading(
            self.0,
            "SOM knowledge bases of the five tasks, linear (8 x 8) and tabular (5 x 5), nodes coloured by the most similar task (Fig. 5.4), thesis reading",
            "SOM knowledge bases of the five tasks, linear (8 x 8) and tabular (5 x 5), nodes coloured by the most similar task (Fig. 5.4), author's reading",
        )
    }

    fn reading(&self) -> Option<Reading> {
        Some(self.0)
    }

    /// 1: the task cosines and the centred ablation were added; 2: the
    /// one-change ablations of the map build (sigma0, tau2), so that cells
    /// cached by version 1 are recomputed rather than read without them.
    fn output_version(&self) -> u32 {
        2
    }

    fn grid(&self, mode: Mode) -> Vec<(String, Cell)> {
        let mut cells = vec![];
        for (representation, _) in THESIS_SIDE {
            for run in 0..by_mode(mode, 1, 3) {
                cells.push((
                    run_id(representation.name(), run),
                    RunCell {
                        point: Point { representation },
                        run,
                        config: SourcesConfig::new(mode, self.0, representation, run),
                    },
                ));
            }
        }
        cells
    }

    fn run(&self, cell: &Cell, _seed: Seed) -> Result<MapOutput, Ch5Error> {
        let shared = setup::sources(&cell.config)?;
        let s = match shared.as_ref() {
            Ok(s) => s,
            Err(d) => {
                return Ok(MapOutput {
                    diverged: Some(d.clone()),
                    coords: vec![],
                    best: vec![],
                    nodes_per_task: vec![],
                    quantization_error: None,
                    topographic_error: None,
                    nodes_after: vec![],
                    late_goals: vec![],
                    task_cosines: vec![],
                    centred_cosines: vec![],
                    ablations: vec![],
                });
            }
        };
        let kb = s
            .kbs
            .last()
            .ok_or_else(|| Ch5Error::Shared("no map".into()))?;
        let som = kb.som();
        let tasks: Vec<&[f64]> = s.learned.iter().map(|q| q.weights()).collect();
        let centred = centred(&tasks);
        let mut ablations = vec![MapAblation::measure("as built", &s.kbs, &tasks)?];
        let centred_kbs = setup::knowledge_bases(&cell.config, &centred)?;
        ablations.push(MapAblation::measure(
            "centred value functions (the five minus their mean)",
            &centred_kbs,
            &centred,
        )?);
        for (name, config) in build_ablations(&cell.config) {
            let kbs = setup::knowledge_bases(&config, &tasks)?;
            ablations.push(MapAblation::measure(name, &kbs, &tasks)?);
        }
        Ok(MapOutput {
            task_cosines: pairwise_cosines(&tasks)?,
            centred_cosines: pairwise_cosines(&centred)?,
            ablations,
            diverged: None,
            coords: som.coords().to_vec(),
            best: som
                .most_similar_task(&tasks)?
                .into_iter()
                .map(|(t, c)| (t + 1, c))
                .collect(),
            nodes_per_task: som.nodes_per_task(&tasks)?,
            quantization_error: Some(som.quantization_error(&tasks)?),
            topographic_error: Some(som.topographic_error(&tasks)?),
            nodes_after: s.kbs[1..].iter().map(|k| k.som().len()).collect(),
            late_goals: s.late_goals.clone(),
        })
    }

    fn section(&self, mode: Mode, done: &[Done<Self>], dir: &Path) -> Result<ReportSection, Error> {
        let err = report_error(self.id());
        let first = done.first().ok_or_else(|| err("no cells".into()))?;
        let mut comparison = MdTable::new(
            "Per run: the map after the five tasks, beside the thesis's Fig. 5.4 (8 x 8 linear, 5 x 5 tabular). \
             Nodes per task: how many nodes have task k as their most similar task. QE: mean 1 - cos of each task to its \
             winner; TE: share of tasks whose two best nodes are not grid neighbours.",
            &[
                "representation",
                "run",
                "map (nodes)",
                "thesis",
                "nodes after tasks 1..5",
                "nodes per task 1..5",
                "mean similarity",
                "QE",
                "TE",
                "source goals (last 10 %)",
            ],
        );
        let mut held_more = 0;
        let mut held_all = 0;
        let mut held_close = 0;
        let mut counted = 0;
        let mut closeness = vec![];
        for (c, o) in done {
            let thesis = THESIS_SIDE
                .iter()
                .find(|(r, _)| *r == c.point.representation)
                .map_or(0, |(_, s)| *s);
            if let Some(d) = &o.diverged {
                comparison.push(vec![
                    c.point.representation.name().into(),
                    c.run.to_string(),
                    format!(
                        "diverged: {} after {} episodes ({})",
                        d.what, d.episode, d.error
                    ),
                    format!("{thesis} x {thesis}"),
                    String::new(),
                    String::new(),
                    String::new(),
                    String::new(),
                    String::new(),
                    String::new(),
                ]);
                continue;
            }
            counted += 1;
            let n = o.coords.len();
            let side = (n as f64).sqrt().round() as usize;
            held_more += usize::from(n > TASKS.len());
            held_all += usize::from(o.nodes_per_task.iter().all(|&k| k > 0));
            let (close, apart) = distances(o);
            closeness.push((close, apart));
            held_close += usize::from(close < apart);
            comparison.push(vec![
                c.point.representation.name().into(),
                c.run.to_string(),
                format!("{side} x {side} ({n})"),
                format!("{thesis} x {thesis} ({})", thesis * thesis),
                format!("{:?}", o.nodes_after),
                format!("{:?}", o.nodes_per_task),
                sig(agents::stats::mean(o.best.iter().map(|b| b.1)), 3),
                sig(o.quantization_error.unwrap_or(f64::NAN), 3),
                sig(o.topographic_error.unwrap_or(f64::NAN), 3),
                o.late_goals
                    .iter()
                    .map(|g| sig(*g, 2))
                    .collect::<Vec<_>>()
                    .join(" "),
            ]);
        }
        let claims = vec![
            Claim::new(
                "these SOMs store more value functions than the number of tasks (8 x 8 and 5 x 5 for 5 tasks)",
                "the map holds more than 5 nodes after the five tasks, in every run",
                held_more == counted && counted > 0,
                format!("{held_more} of {counted} runs"),
            ),
            Claim::new(
                "the SOM stores knowledge of a variety of related tasks: every task colours some node",
                "each of the 5 tasks is the most similar task of at least one node, in every run",
                held_all == counted && counted > 0,
                format!("{held_all} of {counted} runs"),
            ),
            Claim::new(
                "nodes of tasks with close goals (1, 4, 5) are never too far from each other, while tasks 2 and 3 form separate clusters",
                "the mean grid distance between nodes of different tasks among 1, 4, 5 is below that between task-2 and task-3 nodes, in most runs",
                2 * held_close > counted,
                format!(
                    "{held_close} of {counted} runs; (1,4,5 / 2-3) distances: {}",
                    closeness
                        .iter()
                        .map(|(a, b)| format!("{} / {}", sig(*a, 3), sig(*b, 3)))
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            ),
        ];
        let tables = why_one_task(done);
        let mut figures = vec![];
        let run0: Vec<&Done<Self>> = done
            .iter()
            .filter(|(c, o)| c.run == 0 && o.diverged.is_none())
            .collect();
        if !run0.is_empty() {
            let file = format!("{}.svg", self.id().replace('.', "_").to_lowercase());
            write_file(&dir.join(&file), map_svg(self.id(), &run0).as_bytes())?;
            figures.push(FigureRef {
                file,
                caption: "run 0: each node coloured by its most similar task (1 magenta, 2 blue, 3 green, 4 cyan, 5 red), brightness = that cosine similarity (printed)".into(),
            });
        }
        let rows: Vec<Vec<f64>> = done
            .iter()
            .flat_map(|(c, o)| {
                o.coords
                    .iter()
                    .zip(&o.best)
                    .map(move |(&(r, col), &(t, s))| {
                        vec![
                            f64::from(u8::from(c.point.representation == Representation::Tabular)),
                            f64::from(c.run),
                            f64::from(r),
                            f64::from(col),
                            t as f64,
                            s,
                        ]
                    })
            })
            .collect();
        let files = write_series(
            self.id(),
            dir,
            "nodes",
            Table::from_rows(
                &["tabular", "run", "row", "col", "task", "similarity"],
                rows,
            ),
        )?;
        Ok(ReportSection {
            id: self.id().into(),
            title: self.title().into(),
            computed: format!(
                "Reading `{}`: tasks {:?} of the stimulus world learned one after another by epsilon-greedy Q(lambda) \
                 (eps 0.3, {} episodes each; weights: {:?}), each added to the knowledge base when learned (section 5.3.1: the \
                 map is trained on its nodes plus the new task; {}; G_T {}). Linear: {} weights per task; tabular: {}. \
                 The same sources advise F5.5-F5.8.",
                setup::reading_name(self.0),
                first.0.config.tasks,
                first.0.config.learn.episodes,
                first.0.config.learn.init,
                match self.0 {
                    Reading::Thesis =>
                        "the thesis text's schedule: one sample per iteration, tau1 250, tau2 0.1, kappa0 0.1 (the author's), new errors at the mean",
                    Reading::Author =>
                        "GSOM_add_new.m: 1000 passes over the inputs, tau1 1000/ln 50, kappa 0.1 exp(-n/1000), a map of at most 4 nodes re-initialised",
                },
                super::f5_5::growth_threshold(&first.0.config.som),
                setup::world(self.0).linear_features().dim() * setup::ACTIONS,
                setup::world(self.0).tabular_features().dim() * setup::ACTIONS,
            ),
            runs: format!(
                "{} run(s) per representation (thesis: one sample map each)",
                by_mode(mode, 1, 3)
            ),
            comparison,
            tables,
            claims,
            figures,
            files,
        })
    }
}

/// The measurement behind "every node is task 1's": the cosines of the
/// five learned value functions to each other, raw and centred (mean over
/// the runs, with the range), and where the nodes of the map and of its
/// one-change ablations are.
fn why_one_task(done: &[Done<SomMaps>]) -> Vec<MdTable> {
    let mut cosines = MdTable::new(
        "The five learned value functions against each other: the cosine similarity (eq. 5.1) of each pair, mean over \
         the runs (range), raw / centred (the five minus their mean vector). Raw cosines well below 1 mean the tasks \
         are distinguishable, so a map whose nodes all sit on one task (next table) does so because of how it was \
         trained, not because the tasks look alike.",
        &["representation", "task", "1", "2", "3", "4", "5"],
    );
    let mut ablation = MdTable::new(
        "Where the nodes are, and what moves them: for the map as built and for the same build (stream, order of \
         addition) with one change each, the final map's nodes, how many nodes have task k as their most similar task, \
         each task's cosine to its best node, and the nodes' mean cosine to task 1 after the first and the last addition \
         (the centred build is measured against the centred tasks).",
        &[
            "representation",
            "run",
            "build",
            "nodes",
            "nodes per task 1..5",
            "every task colours a node",
            "each task's best node: cosine 1..5",
            "nodes' mean cosine to task 1 after task 1 / after task 5",
        ],
    );
    for (representation, _) in THESIS_SIDE {
        let runs: Vec<&MapOutput> = done
            .iter()
            .filter(|(c, o)| c.point.representation == representation && o.diverged.is_none())
            .map(|(_, o)| o)
            .collect();
        if runs.is_empty() {
            continue;
        }
        let summary = |m: &dyn Fn(&MapOutput) -> f64| -> String {
            let v: Vec<f64> = runs.iter().map(|o| m(o)).collect();
            let (lo, hi) = agents::stats::min_max(v.iter().copied());
            let mean = agents::stats::mean(v.iter().copied());
            if v.len() > 1 {
                format!("{} ({}-{})", sig(mean, 3), sig(lo, 3), sig(hi, 3))
            } else {
                sig(mean, 3)
            }
        };
        for i in 0..TASKS.len() {
            let mut row = vec![representation.name().to_string(), (i + 1).to_string()];
            for j in 0..TASKS.len() {
                let at = |m: &Vec<Vec<f64>>| m.get(i).and_then(|r| r.get(j)).copied();
                row.push(format!(
                    "{} / {}",
                    summary(&|o: &MapOutput| at(&o.task_cosines).unwrap_or(f64::NAN)),
                    summary(&|o: &MapOutput| at(&o.centred_cosines).unwrap_or(f64::NAN)),
                ));
            }
            cosines.push(row);
        }
        for (c, o) in done
            .iter()
            .filter(|(c, o)| c.point.representation == representation && o.diverged.is_none())
        {
            for v in &o.ablations {
                ablation.push(vec![
                    representation.name().into(),
                    c.run.to_string(),
                    v.name.clone(),
                    v.nodes.to_string(),
                    format!("{:?}", v.nodes_per_task),
                    if v.nodes_per_task.iter().all(|&k| k > 0) {
                        "yes".into()
                    } else {
                        "no".into()
                    },
                    v.winner_similarity
                        .iter()
                        .map(|c| sig(*c, 3))
                        .collect::<Vec<_>>()
                        .join(" "),
                    format!(
                        "{} / {}",
                        sig(v.nodes_to_first.0, 4),
                        sig(v.nodes_to_first.1, 4)
                    ),
                ]);
            }
        }
    }
    vec![cosines, ablation]
}

/// Mean grid distance between nodes of different tasks among 1, 4, 5, and
/// between nodes of task 2 and task 3 (NaN when a task has no node).
fn distances(o: &MapOutput) -> (f64, f64) {
    let of = |t: usize| -> Vec<(i32, i32)> {
        o.coords
            .iter()
            .zip(&o.best)
            .filter(|(_, b)| b.0 == t)
            .map(|(c, _)| *c)
            .collect()
    };
    let mean_between = |a: &[(i32, i32)], b: &[(i32, i32)]| -> (f64, usize) {
        let mut sum = 0.0;
        for p in a {
            for q in b {
                sum += f64::from((p.0 - q.0).pow(2) + (p.1 - q.1).pow(2)).sqrt();
            }
        }
        (sum, a.len() * b.len())
    };
    let (mut s, mut n) = (0.0, 0);
    for (i, &a) in CLOSE.iter().enumerate() {
        for &b in &CLOSE[i + 1..] {
            let (ds, dn) = mean_between(&of(a), &of(b));
            s += ds;
            n += dn;
        }
    }
    let close = if n > 0 { s / n as f64 } else { f64::NAN };
    let (ds, dn) = mean_between(&of(2), &of(3));
    let apart = if dn > 0 { ds / dn as f64 } else { f64::NAN };
    (close, apart)
}

/// Task colours: 1 magenta, 2 blue, 3 green, 4 cyan, 5 red (the thesis's
/// text names blue and green for tasks 2 and 3, red, cyan and pink for 1,
/// 4 and 5).
const TASK_RGB: [(f64, f64, f64); 5] = [
    (1.0, 0.0, 1.0),
    (0.0, 0.0, 1.0),
    (0.0, 0.8, 0.0),
    (0.0, 1.0, 1.0),
    (1.0, 0.0, 0.0),
];

/// The maps of `runs` side by side as SVG: one square per node, coloured
/// by its most similar task scaled by the similarity (the author's
/// `plotSOMcolors.m`: `col*SOMres(i,2)`), the similarity printed on it.
fn map_svg(id: &str, runs: &[&Done<SomMaps>]) -> String {
    const PANEL: f64 = 360.0;
    const TOP: f64 = 40.0;
    let width = PANEL * runs.len() as f64 + 20.0;
    let mut svg = String::new();
    let _ = writeln!(
        svg,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{}" font-family="sans-serif">"#,
        PANEL + TOP + 50.0
    );
    let _ = writeln!(svg, r#"<rect width="100%" height="100%" fill="white"/>"#);
    for (p, (c, o)) in runs.iter().map(|d| (&d.0, &d.1)).enumerate() {
        let x0 = 10.0 + PANEL * p as f64;
        let rows = o.coords.iter().map(|c| c.0).max().unwrap_or(0) + 1;
        let cols = o.coords.iter().map(|c| c.1).max().unwrap_or(0) + 1;
        let cell = (PANEL - 20.0) / f64::from(rows.max(cols));
        let _ = writeln!(
            svg,
            r#"<text x="{}" y="24" font-size="15" text-anchor="middle">{id} {}: {} x {} map</text>"#,
            x0 + PANEL / 2.0,
            c.point.representation.name(),
            rows,
            cols
        );
        for (&(r, col), &(t, s)) in o.coords.iter().zip(&o.best) {
            let (cr, cg, cb) = TASK_RGB[(t.max(1) - 1) % TASK_RGB.len()];
            let b = s.clamp(0.0, 1.0);
            let rgb = |v: f64| (255.0 * v * b).round() as u8;
            let (x, y) = (x0 + f64::from(col) * cell, TOP + f64::from(r) * cell);
            let _ = writeln!(
                svg,
                r#"<rect x="{x:.1}" y="{y:.1}" width="{cell:.1}" height="{cell:.1}" fill="rgb({},{},{})" stroke="grey" stroke-width="0.5"/>"#,
                rgb(cr),
                rgb(cg),
                rgb(cb)
            );
            let text = if b > 0.6 { "black" } else { "white" };
            let _ = writeln!(
                svg,
                r#"<text x="{:.1}" y="{:.1}" font-size="{:.1}" text-anchor="middle" fill="{text}">{:.2}</text>"#,
                x + cell / 2.0,
                y + cell / 2.0 + cell * 0.1,
                (cell * 0.28).min(14.0),
                s
            );
        }
    }
    let mut x = 10.0;
    for (t, (r, g, b)) in TASK_RGB.iter().enumerate() {
        let y = PANEL + TOP + 20.0;
        let _ = writeln!(
            svg,
            r#"<rect x="{x}" y="{y}" width="14" height="14" fill="rgb({},{},{})"/><text x="{}" y="{}" font-size="13">task {}</text>"#,
            (255.0 * r) as u8,
            (255.0 * g) as u8,
            (255.0 * b) as u8,
            x + 18.0,
            y + 12.0,
            t + 1
        );
        x += 80.0;
    }
    svg.push_str("</svg>\n");
    svg
}
