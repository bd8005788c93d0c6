//! T3.2 and F3.6: returns of the primary, light and rough tasks at episodes
//! 0/100/300/1000 for eps 0.1/0.5/0.9 (thesis Table 3.2), and the initial
//! steps to goal with and without the priors learned off policy (Fig. 3.6).
//! Run with and without the Watkins cut, which the thesis does not specify.

use std::path::Path;

use agents::AgentError;
use agents::discovery::{Divergence, EvalPoint};
use agents::stats::{mean, std_error};
use rl_core::seed::Seed;
use serde::{Deserialize, Serialize};

use super::run::{self, PriorsResult, RunConfig, TASKS};
use crate::Error;
use crate::reproduce::figure::{Colour, Legend, LinePlot, Series, Style, write_figure};
use crate::reproduce::format::{sig, sig_list};
use crate::reproduce::table::Table;
use crate::reproduce::{Claim, FigureRef, MdTable, Mode, Reading, ReportSection};
use crate::targets::common::{Done, Experiment, RunCell, by_mode, runs_at, write_series};

/// Exploration parameters of Table 3.2.
pub const EPSILONS: [f64; 3] = [0.1, 0.5, 0.9];
/// Episodes of Table 3.2.
pub const EPISODES: [u32; 4] = [0, 100, 300, 1000];
/// Table 3.2: `THESIS[eps][episode][task]`.
pub const THESIS: [[[f64; 3]; 4]; 3] = [
    [
        [-2490.0, -2571.0, -2247.0],
        [-433.3, 276.5, -64.11],
        [1634.0, 689.9, 1758.0],
        [3128.0, 766.8, 2244.0],
    ],
    [
        [-2453.0, -2414.0, -2168.0],
        [-1107.0, 1180.0, 780.1],
        [824.8, 1954.0, 1332.0],
        [1031.0, 2247.0, 2430.0],
    ],
    [
        [-2463.0, -2280.0, -2186.0],
        [-275.7, 2423.0, 1351.0],
        [1055.0, 2884.0, 1914.0],
        [1316.0, 3075.0, 2226.0],
    ],
];

/// (runs, episodes) per eps and trace rule.
fn scale(mode: Mode) -> (u32, u32) {
    by_mode(mode, (4, 300), (30, 1000))
}

/// The episodes of Table 3.2 that a run of `episodes` episodes reaches.
fn evaluated_episodes(episodes: u32) -> Vec<u32> {
    EPISODES
        .iter()
        .copied()
        .filter(|&e| e <= episodes)
        .collect()
}

/// The trace rules compared, as indices: 0 without, 1 with the Watkins cut.
const RULES: [usize; 2] = [0, 1];

/// A rule's name in ids and file names. The thesis's reading compares
/// the trace rules (0: no cut, 1: Watkins's cut); the author's, which
/// always cuts, compares the published auxiliary update (0: the auxiliary
/// weights never change) with a working one (1: Algorithm 2's).
fn rule_id(reading: Reading, w: usize) -> &'static str {
    match (reading, w) {
        (Reading::Thesis, 1) => "watkins",
        (Reading::Thesis, _) => "nocut",
        (Reading::Author, 1) => "learning",
        (Reading::Author, _) => "frozen",
    }
}

/// A rule's name in the report's text.
fn rule_name(reading: Reading, w: usize) -> &'static str {
    match (reading, w) {
        (Reading::Thesis, 1) => "Watkins cut",
        (Reading::Thesis, _) => "no cut",
        (Reading::Author, 1) => "auxiliary update working",
        (Reading::Author, _) => "published auxiliary update",
    }
}

/// Mean of `values` (0 for none).
fn mean_of(values: &[f64]) -> f64 {
    mean(values.iter().copied())
}

/// The T3.2 + F3.6 target under one reading (ids `T3.2`, `T3.2-author`).
#[derive(Debug, Clone, Copy)]
pub struct TaskReturns(pub Reading);

/// A point of the grid: the behaviour's exploration and the trace rule.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Point {
    /// Behaviour exploration.
    pub epsilon: f64,
    /// Watkins cut.
    pub watkins: bool,
    /// The auxiliary tasks learn although the reading's update would not
    /// (the author's reading with the published defect fixed). Written
    /// only when set.
    #[serde(default, skip_serializing_if = "is_false")]
    pub aux_learning: bool,
}

fn is_false(b: &bool) -> bool {
    !*b
}

impl Point {
    /// The rule index of this point under `reading` (see [`rule_id`]).
    fn rule(&self, reading: Reading) -> usize {
        match reading {
            Reading::Thesis => usize::from(self.watkins),
            Reading::Author => usize::from(self.aux_learning),
        }
    }
}

/// One cell: a run at one point of the grid.
pub type Cell = RunCell<RunConfig, Point>;

/// What a cell keeps.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Output {
    /// Evaluations at the episodes of Table 3.2 that were run.
    pub evals: Vec<EvalPoint>,
    /// F3.6 (absent if the run diverged).
    pub priors: Option<PriorsResult>,
    /// Clusters at the end.
    pub clusters: u32,
    /// Set if learning diverged and the run stopped early.
    pub diverged: Option<Divergence>,
}

impl Experiment for TaskReturns {
    type Cell = Cell;
    type Output = Output;
    type RunError = AgentError;

    fn id(&self) -> &'static str {
        match self.0 {
            Reading::Thesis => "T3.2",
            Reading::Author => "T3.2-author",
        }
    }

    fn title(&self) -> &'static str {
        match self.0 {
            Reading::Thesis => {
                "returns of the primary, light and rough tasks (Table 3.2) and initial steps to goal with and without priors (Fig. 3.6)"
            }
            Reading::Author => {
                "returns of the primary, light and rough tasks (Table 3.2) and initial steps to goal with and without priors (Fig. 3.6) under the author's reading"
            }
        }
    }

    fn reading(&self) -> Option<Reading> {
        Some(self.0)
    }

    fn grid(&self, mode: Mode) -> Vec<(String, Cell)> {
        let reading = self.0;
        let (runs, episodes) = scale(mode);
        let points = [false, true].into_iter().flat_map(|second| {
            EPSILONS.iter().map(move |&epsilon| match reading {
                Reading::Thesis => Point {
                    epsilon,
                    watkins: second,
                    aux_learning: false,
                },
                Reading::Author => Point {
                    epsilon,
                    watkins: true,
                    aux_learning: second,
                },
            })
        });
        points
            .flat_map(|p| {
                let id = format!("{}_eps={}", rule_id(reading, p.rule(reading)), p.epsilon);
                runs_at(id, runs, p, move |_| {
                    let base = match reading {
                        Reading::Thesis => RunConfig::new(1.0, 0.1, p.epsilon, episodes, p.watkins),
                        Reading::Author => {
                            let mut c = RunConfig::author(
                                1.0,
                                run::AUTHOR_SEED_VARIANCE,
                                p.epsilon,
                                episodes,
                            );
                            if p.aux_learning
                                && let Some(d) = &mut c.agent.discovery
                            {
                                d.auxiliary_learning = cluster::AuxiliaryLearning::OffPolicy;
                            }
                            c
                        }
                    };
                    let mut config = base.evaluated(evaluated_episodes(episodes), 100, 100);
                    config.priors = true;
                    config
                })
            })
            .collect()
    }

    fn run(&self, cell: &Cell, seed: Seed) -> Result<Output, AgentError> {
        let out = run::run(&cell.config, seed)?;
        Ok(Output {
            evals: out.run.evals,
            priors: out.priors,
            clusters: out.run.clusters.last().copied().unwrap_or(0),
            diverged: out.run.diverged,
        })
    }

    fn section(&self, mode: Mode, done: &[Done<Self>], dir: &Path) -> Result<ReportSection, Error> {
        let (runs, episodes) = scale(mode);
        let col = Collected::collect(done, evaluated_episodes(episodes), runs, self.0);
        let mut files = col.write_returns(self.id(), dir)?;
        files.extend(col.write_priors(self.id(), dir)?);
        Ok(ReportSection {
            id: self.id().into(),
            title: self.title().into(),
            computed: col.computed(),
            runs: format!(
                "{runs} runs x {episodes} episodes for each eps and trace rule (thesis: 30 runs x 1000 episodes)"
            ),
            comparison: col.comparison(episodes),
            tables: vec![
                col.diverged_table(),
                col.watkins_table(),
                col.priors_table(),
            ],
            claims: RULES
                .iter()
                .flat_map(|&w| col.return_claims(w))
                .chain(RULES.iter().map(|&w| col.priors_claim(w)))
                .collect(),
            figures: col.write_figures(dir)?,
            files,
        })
    }
}

/// Initial steps to goal over runs: (without priors, with priors).
type StepsPair = (Vec<f64>, Vec<f64>);

/// The runs' measurements, grouped by trace rule, eps, episode and task.
struct Collected {
    /// The episodes evaluated.
    eval_eps: Vec<u32>,
    /// Runs per eps and trace rule.
    runs: u32,
    /// `[watkins][eps][episode][task]` -> returns over runs.
    returns: Vec<Vec<Vec<Vec<Vec<f64>>>>>,
    /// `[watkins][eps][task]` -> (without, with) steps over runs.
    priors: Vec<Vec<Vec<StepsPair>>>,
    /// `[watkins][eps][task]` -> runs in which the task had been discovered by the last evaluation.
    discovered: Vec<Vec<Vec<u32>>>,
    /// `[watkins][eps]` -> episodes at which runs diverged.
    diverged: Vec<Vec<Vec<u32>>>,
    /// The reading (what the two rules are, see [`rule_id`]).
    reading: Reading,
    /// The step limit of the F3.6 episodes.
    cap: u32,
}

impl Collected {
    fn collect(
        done: &[Done<TaskReturns>],
        eval_eps: Vec<u32>,
        runs: u32,
        reading: Reading,
    ) -> Self {
        let mut col = Collected {
            reading,
            cap: done.first().map_or(5000, |(c, _)| c.config.agent.max_steps),
            returns: vec![vec![vec![vec![Vec::new(); 3]; eval_eps.len()]; 3]; 2],
            priors: vec![vec![vec![(Vec::new(), Vec::new()); 3]; 3]; 2],
            discovered: vec![vec![vec![0; 3]; 3]; 2],
            diverged: vec![vec![Vec::new(); 3]; 2],
            eval_eps,
            runs,
        };
        for (c, o) in done {
            let w = c.point.rule(reading);
            let Some(e) = EPSILONS.iter().position(|&x| x == c.point.epsilon) else {
                continue;
            };
            // A diverged run has no complete evaluations: it is counted,
            // not averaged.
            let (Some(priors), None) = (&o.priors, &o.diverged) else {
                col.diverged[w][e].push(o.diverged.as_ref().map_or(0, |d| d.episode));
                continue;
            };
            for p in &o.evals {
                if let Some(k) = col.eval_eps.iter().position(|&x| x == p.episode) {
                    for t in 0..3 {
                        col.returns[w][e][k][t].push(p.returns[t]);
                    }
                }
            }
            if let Some(last) = o.evals.last() {
                for t in 0..3 {
                    col.discovered[w][e][t] += u32::from(last.discovered[t]);
                }
            }
            for t in 0..3 {
                col.priors[w][e][t].0.push(f64::from(priors.without[t]));
                col.priors[w][e][t].1.push(f64::from(priors.with[t]));
            }
        }
        col
    }

    /// Mean return of rule `w`, eps `e`, the `k`-th evaluated episode and
    /// task `t`.
    fn mean_return(&self, w: usize, e: usize, k: usize, t: usize) -> f64 {
        mean_of(&self.returns[w][e][k][t])
    }

    /// A table with one row per eps and evaluated episode: eps, episode and
    /// `cell(e, k, t)` for each task.
    fn episode_rows(
        &self,
        mut table: MdTable,
        cell: impl Fn(usize, usize, usize) -> String,
    ) -> MdTable {
        for (e, &eps) in EPSILONS.iter().enumerate() {
            for (k, &ep) in self.eval_eps.iter().enumerate() {
                let mut row = vec![eps.to_string(), ep.to_string()];
                row.extend((0..3).map(|t| cell(e, k, t)));
                table.push(row);
            }
        }
        table
    }

    /// Table 3.2, the thesis's returns beside ours (no cut).
    fn comparison(&self, episodes: u32) -> MdTable {
        let runs = self.runs;
        let table = MdTable::new(
            format!(
                "Average return g_k (eq. 3.6: 100 trials x 100 greedy steps) after k episodes, thesis / ours \
                 (ours: mean +- standard error over the runs of {runs} that did not diverge, {}; \
                 the thesis: 30 runs, cut unspecified). Our runs stop at episode {episodes}.",
                match self.reading {
                    Reading::Thesis => "no Watkins cut",
                    Reading::Author => {
                        "the author's reading with the published auxiliary update, under which the light and rough \
                         tasks keep their U(0, 1) initial weights"
                    }
                }
            ),
            &[
                "eps",
                "episode",
                "primary: thesis / ours",
                "light: thesis / ours",
                "rough: thesis / ours",
            ],
        );
        self.episode_rows(table, |e, k, t| {
            let ki = EPISODES
                .iter()
                .position(|&x| x == self.eval_eps[k])
                .unwrap_or(0);
            format!(
                "{} / {} +- {}",
                sig(THESIS[e][ki][t], 4),
                sig(self.mean_return(0, e, k, t), 4),
                sig(std_error(&self.returns[0][e][k][t]), 2)
            )
        })
    }

    /// Our returns without and with the Watkins cut.
    fn watkins_table(&self) -> MdTable {
        let table = MdTable::new(
            format!(
                "The same with the {} (ours, mean over {} runs): {} / {}.",
                match self.reading {
                    Reading::Thesis => "Watkins cut",
                    Reading::Author =>
                        "auxiliary update working (Algorithm 2's off-policy update instead of the published one)",
                },
                self.runs,
                match self.reading {
                    Reading::Thesis => "no cut",
                    Reading::Author => "published",
                },
                match self.reading {
                    Reading::Thesis => "cut",
                    Reading::Author => "working",
                },
            ),
            &["eps", "episode", "primary", "light", "rough"],
        );
        self.episode_rows(table, |e, k, t| {
            format!(
                "{} / {}",
                sig(self.mean_return(0, e, k, t), 4),
                sig(self.mean_return(1, e, k, t), 4)
            )
        })
    }

    /// Fig. 3.6 in numbers: steps to goal without and with priors.
    fn priors_table(&self) -> MdTable {
        let mut table = MdTable::new(
            format!(
                "Fig. 3.6: steps to the goal in the first learning episode of each task (cap {}), \
                 mean over runs: without priors / with the priors learned off policy.",
                self.cap
            ),
            &[
                "eps",
                match self.reading {
                    Reading::Thesis => "Watkins cut",
                    Reading::Author => "auxiliary update working",
                },
                "primary",
                "light",
                "rough",
            ],
        );
        for w in RULES {
            for (e, &eps) in EPSILONS.iter().enumerate() {
                let mut row = vec![
                    eps.to_string(),
                    if w == 1 { "yes" } else { "no" }.to_string(),
                ];
                for (a, b) in &self.priors[w][e] {
                    row.push(format!("{} / {}", sig(mean_of(a), 4), sig(mean_of(b), 4)));
                }
                table.push(row);
            }
        }
        table
    }

    /// The runs that diverged, per eps and trace rule.
    fn diverged_table(&self) -> MdTable {
        let runs = self.runs;
        let mut table = MdTable::new(
            "Runs that diverged (an update's TD error became infinite; the run stopped and is left out of every mean), with the episodes at which they did.".to_string(),
            &["eps", rule_name(self.reading, 0), rule_name(self.reading, 1)],
        );
        for (e, &eps) in EPSILONS.iter().enumerate() {
            let cell = |w: usize| {
                let d = &self.diverged[w][e];
                if d.is_empty() {
                    format!("0 of {runs}")
                } else {
                    format!(
                        "{} of {runs} (episodes {})",
                        d.len(),
                        d.iter().map(u32::to_string).collect::<Vec<_>>().join(", ")
                    )
                }
            };
            table.push(vec![eps.to_string(), cell(0), cell(1)]);
        }
        table
    }

    /// For rule `w`: returns increase, greedier behaviour helps the primary
    /// task, more exploration helps the light task.
    fn return_claims(&self, w: usize) -> Vec<Claim> {
        let rule = rule_name(self.reading, w);
        let last = self.eval_eps.len() - 1;
        let at_last = self.eval_eps[last];
        let (changes, improved) = changes(|e, t| {
            (
                self.mean_return(w, e, 0, t),
                self.mean_return(w, e, last, t),
            )
        });
        let by_eps =
            |t: usize| -> Vec<f64> { (0..3).map(|e| self.mean_return(w, e, last, t)).collect() };
        let (prim, light) = (by_eps(0), by_eps(1));
        vec![
            Claim::new(
                format!(
                    "returns increase with the episodes for the primary task and for the auxiliary tasks ({rule})"
                ),
                format!(
                    "for every eps and task the mean return at episode {at_last} exceeds that at episode 0"
                ),
                changes.iter().all(|(first, end)| end > first),
                improved,
            ),
            Claim::new(
                format!(
                    "greedier behaviour policies give higher returns for the primary task ({rule})"
                ),
                format!("at episode {at_last} the primary return is highest at eps 0.1"),
                prim[0] > prim[1] && prim[0] > prim[2],
                format!(
                    "primary at eps 0.1 / 0.5 / 0.9: {}",
                    sig_list(&prim, 4, " / ")
                ),
            ),
            Claim::new(
                format!(
                    "the light task benefits from a more exploratory behaviour policy ({rule})"
                ),
                format!("at episode {at_last} the light return at eps 0.9 exceeds that at eps 0.1"),
                light[2] > light[0],
                format!(
                    "light at eps 0.1 / 0.5 / 0.9: {}",
                    sig_list(&light, 4, " / ")
                ),
            ),
        ]
    }

    /// Fig. 3.6 for rule `w`: the priors reduce the initial steps to goal.
    fn priors_claim(&self, w: usize) -> Claim {
        let (changes, evidence) = changes(|e, t| {
            let (a, b) = &self.priors[w][e][t];
            (mean_of(a), mean_of(b))
        });
        Claim::new(
            format!(
                "Fig. 3.6: the initial number of steps to the goal is significantly reduced when the learned priors are used ({})",
                rule_name(self.reading, w)
            ),
            "for every task and eps the mean steps with priors are below those without",
            changes.iter().all(|(without, with)| with < without),
            evidence,
        )
    }

    /// `returns.csv` and `.json`: mean returns per evaluated episode.
    fn write_returns(&self, target: &str, dir: &Path) -> Result<Vec<String>, Error> {
        let mut columns: Vec<(String, Vec<f64>)> = vec![(
            "episode".into(),
            self.eval_eps.iter().map(|&e| f64::from(e)).collect(),
        )];
        for w in RULES {
            for (e, &eps) in EPSILONS.iter().enumerate() {
                for (t, task) in TASKS.iter().enumerate() {
                    columns.push((
                        format!("{}_eps={eps}_{task}", rule_id(self.reading, w)),
                        (0..self.eval_eps.len())
                            .map(|k| self.mean_return(w, e, k, t))
                            .collect(),
                    ));
                }
            }
        }
        write_series(target, dir, "returns", Table::from_named_columns(&columns))
    }

    /// `priors.csv` and `.json`: mean steps to goal without and with priors
    /// per eps.
    fn write_priors(&self, target: &str, dir: &Path) -> Result<Vec<String>, Error> {
        let mut columns: Vec<(String, Vec<f64>)> = vec![("eps".into(), EPSILONS.to_vec())];
        for w in RULES {
            for (t, task) in TASKS.iter().enumerate() {
                let steps = |with: bool| {
                    (0..3)
                        .map(|e| {
                            let (a, b) = &self.priors[w][e][t];
                            mean_of(if with { b } else { a })
                        })
                        .collect()
                };
                columns.push((
                    format!("{}_{task}_without", rule_id(self.reading, w)),
                    steps(false),
                ));
                columns.push((
                    format!("{}_{task}_with", rule_id(self.reading, w)),
                    steps(true),
                ));
            }
        }
        write_series(target, dir, "priors", Table::from_named_columns(&columns))
    }

    /// The returns vs episodes for each trace rule, and Fig. 3.6.
    fn write_figures(&self, dir: &Path) -> Result<Vec<FigureRef>, Error> {
        let mut figures = Vec::new();
        for w in RULES {
            let panels: Vec<LinePlot> = (0..3).map(|t| self.returns_panel(w, t)).collect();
            figures.push(write_figure(
                dir,
                &format!("table3_2_{}.svg", rule_id(self.reading, w)),
                format!(
                    "returns vs episodes ({}); lines: ours, markers: thesis",
                    rule_name(self.reading, w)
                ),
                &panels,
                (460, 400),
            )?);
        }
        let panels: Vec<LinePlot> = (0..3).map(|t| self.priors_panel(t)).collect();
        figures.push(write_figure(
            dir,
            "fig3_6.svg",
            format!(
                "initial steps to goal without and with learned priors (lines: {}; markers: {})",
                rule_name(self.reading, 0),
                rule_name(self.reading, 1)
            ),
            &panels,
            (420, 380),
        )?);
        Ok(figures)
    }

    /// Task `t`'s returns vs episodes under rule `w`: ours and the thesis's
    /// for each eps.
    fn returns_panel(&self, w: usize, t: usize) -> LinePlot {
        let mut series = Vec::new();
        for (e, &eps) in EPSILONS.iter().enumerate() {
            series.push(Series::line(
                format!("ours, eps {eps}"),
                self.eval_eps
                    .iter()
                    .enumerate()
                    .map(|(k, &ep)| (f64::from(ep), self.mean_return(w, e, k, t))),
                Colour::Palette(e),
            ));
            series.push(Series::markers(
                format!("thesis, eps {eps}"),
                EPISODES
                    .iter()
                    .enumerate()
                    .map(|(k, &ep)| (f64::from(ep), THESIS[e][k][t])),
                Colour::Palette(e),
            ));
        }
        LinePlot::new(
            format!("{} task ({})", TASKS[t], rule_name(self.reading, w)),
            "episodes",
            "average return g_k",
            series,
        )
    }

    /// Fig. 3.6 for task `t`: steps to goal vs eps, without and with
    /// priors, for both trace rules.
    fn priors_panel(&self, t: usize) -> LinePlot {
        let series = RULES
            .iter()
            .flat_map(|&w| {
                let cut = match (w, self.reading) {
                    (1, Reading::Thesis) => ", cut",
                    (1, Reading::Author) => ", aux. update working",
                    _ => "",
                };
                let style = if w == 0 { Style::Line } else { Style::Markers };
                let steps = |with: bool| {
                    (0..3).map(move |e| {
                        let (a, b) = &self.priors[w][e][t];
                        (EPSILONS[e], mean_of(if with { b } else { a }))
                    })
                };
                [
                    Series {
                        style,
                        ..Series::line(
                            format!("without priors{cut}"),
                            steps(false),
                            Colour::Palette(0),
                        )
                    },
                    Series {
                        style,
                        ..Series::line(format!("with priors{cut}"), steps(true), Colour::Palette(1))
                    },
                ]
            })
            .collect();
        LinePlot::new(
            format!("Fig. 3.6: {} task", TASKS[t]),
            "eps",
            "initial steps to goal",
            series,
        )
        .starting_at_zero()
        .legend_at(Legend::UpperRight)
    }

    /// The setup, and in how many runs the auxiliary tasks were discovered.
    fn computed(&self) -> String {
        let runs = self.runs;
        let discovered: Vec<String> = (0..3)
            .map(|e| {
                let d = &self.discovered[0][e];
                format!(
                    "eps {}: light {}/{runs}, rough {}/{runs}",
                    EPSILONS[e], d[1], d[2]
                )
            })
            .collect();
        if self.reading == Reading::Author {
            return format!(
                "Algorithm 2 under the author's reading (RunConfig::author, the fields of T3.1-author: the published \
                 world, variance update, one start per run, Watkins's cut, alpha 0.3 on every active feature, U(0, 1) \
                 initial weights, episodes of at most 15000 steps), epsilon-greedy behaviour on the primary task, n = 1, \
                 seed variance 1 (parameters.m lines 25-26), gamma 0.9, lambda 0.9, rewards +100 at the goal and -10 \
                 otherwise (a blocked move stays without a bump, so the bump penalty never fires, as published). \
                 Evaluation: eq. 3.6 as in the thesis's reading (100 trials x 100 greedy steps from random non-goal \
                 starts) in the published world; calcret.m's evaluation (the goal reward counted twice, starts rounded \
                 from U(0, 30) and clamped, walls included) is not reproduced: it cannot give Table 3.2's episode-0 values. \
                 Numbers that rest on the published auxiliary update (Q_lambda.m lines 86-111: its trace is poss_e, which \
                 stays zero, so the auxiliary weights never change; AuxiliaryLearning::Frozen, a defect kept behind an \
                 explicit option): every light and rough return of the 'published' rule (those tasks are evaluated with \
                 their U(0, 1) initial weights) and every F3.6 'with priors' count of the light and rough tasks (their \
                 priors are U(0, 1) weights, as are the 'without' values, main_initialcount.m lines 5-7). The primary \
                 task does not rest on it. The 'working' rule runs Algorithm 2's off-policy update instead, from the \
                 same seeds. Runs in which the light and rough tasks were discovered: {}. F3.6: after the last episode, \
                 one learning episode of each task as the agent's own task (same eps, Q(lambda)), from U(0, 1) values and \
                 from the values of the run, from the same start and random stream.",
                discovered.join("; ")
            );
        }
        format!(
            "Algorithm 2 in our ch. 3 world, epsilon-greedy behaviour on the primary task, n = 1, seed \
             variance 0.1, Q(lambda) with alpha 0.3 (divided by the number of active features), gamma 0.9, \
             lambda 0.9, rewards +100 at the goal, -100 for a bump, -10 otherwise. After 0, 100, 300 and \
             1000 episodes each task is evaluated by eq. 3.6 with its greedy policy; the light and rough \
             tasks are the auxiliary tasks whose cluster centroids round to light-only and rough-only \
             (runs in which they were discovered: {}). F3.6: after the last episode, one learning episode \
             of each task as the agent's own task (same eps, Q(lambda)), from zero values and from the \
             values learned off policy, from the same start and random stream.",
            discovered.join("; ")
        )
    }
}

/// For every eps and task, `pair(e, t)` = (before, after), with the
/// evidence text `eps <eps> <task>: <before> -> <after>; ...`.
fn changes(pair: impl Fn(usize, usize) -> (f64, f64)) -> (Vec<(f64, f64)>, String) {
    let mut pairs = Vec::new();
    let mut text = Vec::new();
    for (e, eps) in EPSILONS.iter().enumerate() {
        for (t, task) in TASKS.iter().enumerate() {
            let (before, after) = pair(e, t);
            pairs.push((before, after));
            text.push(format!(
                "eps {eps} {task}: {} -> {}",
                sig(before, 4),
                sig(after, 4)
            ));
        }
    }
    (pairs, text.join("; "))
}
