//! F5.7: the average return of SOM-advised and epsilon-greedy learning per
//! task and exploration rate (thesis section 5.4.1, Fig. 5.7), under one
//! reading. Task k is learned with the knowledge base of the tasks learned
//! before it, 1 to k - 1 (task 1, "the first task learned by the agent",
//! with the initial random map), as the author's `main_multiobj_SOM.m`
//! does: there each task is learned advised by the SOM as it stands.

use std::path::Path;

use rl_core::seed::Seed;
use serde::{Deserialize, Serialize};

use super::compare::{self, CompareConfig, CompareOutput, MethodSpec, MethodSummary};
use super::f5_5;
use super::setup::{self, Ch5Error, Representation, SourcesConfig, TASKS};
use crate::Error;
use crate::reproduce::figure::{Colour, Legend, LinePlot, Series, write_figure};
use crate::reproduce::format::sig;
use crate::reproduce::report::report_error;
use crate::reproduce::table::Table;
use crate::reproduce::{Claim, MdTable, Mode, Reading, ReportSection};
use crate::targets::common::{Done, Experiment, RunCell, by_mode, run_id, write_series};

/// The exploration rates of the full grid. The thesis plots "different
/// values of epsilon" without listing them and names epsilon = 1; 0.3 is
/// section 5.4.1's and 0.7 the robot experiments'.
pub const EPSILONS: [f64; 3] = [0.3, 0.7, 1.0];

/// The tasks related to earlier ones (goals beside task 1's).
const RELATED: [usize; 2] = [4, 5];
/// The unrelated tasks.
const UNRELATED: [usize; 2] = [2, 3];

/// The F5.7 target under one reading.
#[derive(Debug, Clone, Copy)]
pub struct PerTask(pub Reading);

/// A grid point: target task and exploration rate.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Point {
    /// The target task.
    pub task: usize,
    /// Exploration (and advice) probability.
    pub epsilon: f64,
}

/// One cell: one run of both methods at one point.
pub type Cell = RunCell<CompareConfig, Point>;

fn epsilons(mode: Mode) -> Vec<f64> {
    by_mode(mode, vec![0.3], EPSILONS.to_vec())
}

impl Experiment for PerTask {
    type Cell = Cell;
    type Output = CompareOutput;
    type RunError = Ch5Error;

    fn id(&self) -> &'static str {
        setup::target_id(self.0, "F5.7", "F5.7-author")
    }

    fn title(&self) -> &'static str {
        setup::by_reading(
            self.0,
            "SOM-advised vs epsilon-greedy average return per task and epsilon (Fig. 5.7), thesis reading",
            "SOM-advised vs epsilon-greedy average return per task and epsilon (Fig. 5.7), author's reading",
        )
    }

    fn reading(&self) -> Option<Reading> {
        Some(self.0)
    }

    fn grid(&self, mode: Mode) -> Vec<(String, Cell)> {
        let reading = self.0;
        let runs = by_mode(mode, 2, 10);
        let mut cells = vec![];
        for epsilon in epsilons(mode) {
            for task in TASKS {
                for run in 0..runs {
                    let config = CompareConfig {
                        sources: SourcesConfig::new(mode, reading, Representation::Linear, run),
                        target: task,
                        stored: task - 1,
                        methods: vec![
                            MethodSpec::epsilon_greedy(mode, reading, epsilon),
                            MethodSpec::som_advised(mode, reading, epsilon),
                        ],
                        keep_trace: false,
                    };
                    let id = run_id(&format!("eps={epsilon}_task={task}"), run);
                    cells.push((
                        id,
                        RunCell {
                            point: Point { task, epsilon },
                            run,
                            config,
                        },
                    ));
                }
            }
        }
        cells
    }

    fn run(&self, cell: &Cell, seed: Seed) -> Result<CompareOutput, Ch5Error> {
        compare::run(&cell.config, seed)
    }

    fn section(&self, mode: Mode, done: &[Done<Self>], dir: &Path) -> Result<ReportSection, Error> {
        let err = report_error(self.id());
        let first = done.first().ok_or_else(|| err("no cells".into()))?;
        let mut rows = vec![];
        for epsilon in epsilons(mode) {
            for task in TASKS {
                let outs: Vec<&CompareOutput> = done
                    .iter()
                    .filter(|(c, _)| c.point == Point { task, epsilon })
                    .map(|(_, o)| o)
                    .collect();
                let eg = MethodSummary::of(0, outs.iter().copied());
                let som = MethodSummary::of(1, outs.iter().copied());
                let nodes = outs.first().map_or(0, |o| o.kb_nodes);
                rows.push(Row {
                    task,
                    epsilon,
                    nodes,
                    eg,
                    som,
                });
            }
        }
        let mut comparison = MdTable::new(
            "G_e per task and eps: the mean over the episodes of the greedy policy's average return (eq. 3.6, evaluated \
             after every episode from random starts), mean over the runs; difference SOM - eps-greedy paired by seed \
             +- its standard error. 'comparable': within 2 SE or 5 %. The thesis's Fig. 5.7 has no printed numbers; its text \
             is in the 'thesis' column.",
            &[
                "eps",
                "task",
                "tasks in KB (nodes)",
                "runs",
                "eps-greedy G_e",
                "SOM G_e",
                "SOM - eps-greedy",
                "ours",
                "thesis",
            ],
        );
        for r in &rows {
            let (d, se) = compare::paired(&r.som, &r.eg, compare::g_e);
            comparison.push(vec![
                r.epsilon.to_string(),
                r.task.to_string(),
                format!("{} ({})", r.task - 1, r.nodes),
                format!(
                    "{} / {} ({} diverged)",
                    r.eg.runs,
                    r.som.runs,
                    r.eg.diverged + r.som.diverged
                ),
                sig(r.eg.mean_g_e(), 4),
                sig(r.som.mean_g_e(), 4),
                format!("{} +- {}", sig(d, 3), sig(se, 2)),
                r.verdict().into(),
                match r.task {
                    1 => "no transfer advantage (first task learned)",
                    2 | 3 => "comparable (unrelated)",
                    _ => "SOM higher (related)",
                }
                .into(),
            ]);
        }
        let limit = setup::world(self.0).config().max_steps;
        let mut reach = MdTable::new(
            format!(
                "Why the advised runs at high eps are slow: the share of learning episodes that reached the goal, the \
                 interactions per learning episode (an episode is cut after {limit} steps) and the share of the \
                 SOM-advised run's actions that the advising node chose, means over the runs. Measured, not part of the \
                 thesis's figure."
            ),
            &[
                "eps",
                "task",
                "eps-greedy: goal reached",
                "SOM: goal reached",
                "eps-greedy: steps / episode",
                "SOM: steps / episode",
                "SOM: actions advised",
            ],
        );
        for r in &rows {
            // A method without runs (every run diverged) has no figures.
            let pct = |v: &[f64]| {
                if v.is_empty() {
                    "diverged".to_string()
                } else {
                    format!("{:.1} %", 100.0 * compare::mean_or_nan(v))
                }
            };
            let per_episode = |v: &[f64]| {
                if v.is_empty() {
                    "diverged".to_string()
                } else {
                    sig(compare::mean_or_nan(v), 3)
                }
            };
            reach.push(vec![
                r.epsilon.to_string(),
                r.task.to_string(),
                pct(&r.eg.goal_share),
                pct(&r.som.goal_share),
                per_episode(&r.eg.steps_per_episode),
                per_episode(&r.som.steps_per_episode),
                pct(&r.som.guided_share),
            ]);
        }
        let claims = claims(&rows);
        let figures = vec![figure(self.id(), &rows, &epsilons(mode), dir)?];
        let files = series(self.id(), &rows, dir)?;
        Ok(ReportSection {
            id: self.id().into(),
            title: self.title().into(),
            computed: format!(
                "Task k learned with the knowledge base of tasks 1..k-1 (task 1: the initial random 2 x 2 map), \
                 advice probability = eps. {}",
                f5_5::computed(self.0, &first.0.config)
            ),
            runs: format!(
                "{} runs x {} episodes per task, eps and method (thesis: 10 runs, 1000 episodes); eps {:?}",
                by_mode(mode, 2, 10),
                first.0.config.methods[0].config.episodes,
                epsilons(mode)
            ),
            comparison,
            tables: vec![reach],
            claims,
            figures,
            files,
        })
    }
}

/// One (task, eps) point's summaries.
struct Row {
    task: usize,
    epsilon: f64,
    nodes: usize,
    eg: MethodSummary,
    som: MethodSummary,
}

impl Row {
    /// Whether both methods have runs to compare (a method whose every
    /// run diverged has no G_e).
    fn compared(&self) -> bool {
        self.eg.runs > 0 && self.som.runs > 0
    }

    /// "higher", "comparable" or "lower" for SOM against eps-greedy, or
    /// which method has no run to compare.
    fn verdict(&self) -> &'static str {
        if self.eg.runs == 0 {
            "not compared: every eps-greedy run diverged"
        } else if self.som.runs == 0 {
            "not compared: every SOM run diverged"
        } else if compare::comparable(&self.som, &self.eg) {
            "comparable"
        } else if self.som.mean_g_e() > self.eg.mean_g_e() {
            "SOM higher"
        } else {
            "SOM lower"
        }
    }
}

fn claims(rows: &[Row]) -> Vec<Claim> {
    let pick = |tasks: &[usize]| -> Vec<&Row> {
        rows.iter().filter(|r| tasks.contains(&r.task)).collect()
    };
    let list = |rs: &[&Row]| -> String {
        rs.iter()
            .map(|r| {
                format!(
                    "task {} eps {}: {} vs {}",
                    r.task,
                    r.epsilon,
                    sig(r.som.mean_g_e(), 4),
                    sig(r.eg.mean_g_e(), 4)
                )
            })
            .collect::<Vec<_>>()
            .join("; ")
    };
    // Points where a method diverged in every run have no G_e to compare:
    // they are left out of the count and named in the evidence.
    let left_out = |tasks: &[usize]| -> String {
        let out: Vec<String> = rows
            .iter()
            .filter(|r| tasks.contains(&r.task) && !r.compared())
            .map(|r| format!("task {} eps {}", r.task, r.epsilon))
            .collect();
        if out.is_empty() {
            String::new()
        } else {
            format!(
                "; not compared (a method diverged in every run): {}",
                out.join(", ")
            )
        }
    };
    let pick = |tasks: &[usize]| -> Vec<&Row> {
        pick(tasks).into_iter().filter(|r| r.compared()).collect()
    };
    let related = pick(&RELATED);
    let unrelated = pick(&UNRELATED);
    let first = pick(&[1]);
    let higher = related
        .iter()
        .filter(|r| r.som.mean_g_e() > r.eg.mean_g_e())
        .count();
    let comparable = unrelated
        .iter()
        .filter(|r| compare::comparable(&r.som, &r.eg))
        .count();
    let no_gain = first
        .iter()
        .filter(|r| {
            let (d, se) = compare::paired(&r.som, &r.eg, compare::g_e);
            // NaN (a single run) counts as no gain.
            d.partial_cmp(&(2.0 * se)) != Some(std::cmp::Ordering::Greater)
        })
        .count();
    vec![
        Claim::new(
            "SOM-based exploration consistently results in higher average returns for related tasks 4 and 5",
            "SOM's G_e exceeds eps-greedy's for tasks 4 and 5 at every eps where both have runs",
            higher == related.len() && !related.is_empty(),
            format!(
                "{higher} of {}: {}{}",
                related.len(),
                list(&related),
                left_out(&RELATED)
            ),
        ),
        Claim::new(
            "its performance on the unrelated tasks 2 and 3 is generally comparable to that of epsilon-greedy",
            "for tasks 2 and 3, the paired difference is within 2 SE or 5 % at every eps where both have runs",
            comparable == unrelated.len() && !unrelated.is_empty(),
            format!(
                "{comparable} of {}: {}{}",
                unrelated.len(),
                list(&unrelated),
                left_out(&UNRELATED)
            ),
        ),
        Claim::new(
            "the transfer advantage is not observed for task 1, the first task learned",
            "for task 1, SOM is not better than eps-greedy by more than 2 SE at any eps where both have runs",
            no_gain == first.len() && !first.is_empty(),
            format!(
                "{no_gain} of {}: {}{}",
                first.len(),
                list(&first),
                left_out(&[1])
            ),
        ),
    ]
}

/// One panel per eps: G_e against the task for both methods.
fn figure(
    id: &str,
    rows: &[Row],
    epsilons: &[f64],
    dir: &Path,
) -> Result<crate::reproduce::FigureRef, Error> {
    let panels: Vec<LinePlot> = epsilons
        .iter()
        .map(|&eps| {
            let at: Vec<&Row> = rows.iter().filter(|r| r.epsilon == eps).collect();
            let pts = |f: fn(&Row) -> f64| -> Vec<(f64, f64)> {
                at.iter().map(|r| (r.task as f64, f(r))).collect()
            };
            let eg = |r: &Row| r.eg.mean_g_e();
            let som = |r: &Row| r.som.mean_g_e();
            LinePlot::new(
                format!("{id}: eps {eps}"),
                "task",
                "G_e (mean g over the episodes)",
                vec![
                    Series::line("eps-greedy", pts(eg), Colour::Palette(0)),
                    Series::markers("", pts(eg), Colour::Palette(0)),
                    Series::line("SOM-advised", pts(som), Colour::Palette(1)),
                    Series::markers("", pts(som), Colour::Palette(1)),
                ],
            )
            .legend_at(Legend::LowerLeft)
        })
        .collect();
    write_figure(
        dir,
        &format!("{}.svg", id.replace('.', "_").to_lowercase()),
        "G_e per task for each eps, mean over the runs: eps-greedy and SOM-advised",
        &panels,
        (420, 360),
    )
}

fn series(id: &str, rows: &[Row], dir: &Path) -> Result<Vec<String>, Error> {
    let col = |f: &dyn Fn(&Row) -> f64| -> Vec<f64> { rows.iter().map(f).collect() };
    let columns = vec![
        ("eps".to_string(), col(&|r| r.epsilon)),
        ("task".to_string(), col(&|r| r.task as f64)),
        ("eps_greedy_g_e".to_string(), col(&|r| r.eg.mean_g_e())),
        ("som_g_e".to_string(), col(&|r| r.som.mean_g_e())),
        ("eps_greedy_early".to_string(), col(&|r| r.eg.mean_early())),
        ("som_early".to_string(), col(&|r| r.som.mean_early())),
        ("kb_nodes".to_string(), col(&|r| r.nodes as f64)),
    ];
    write_series(id, dir, "per_task", Table::from_named_columns(&columns))
}
