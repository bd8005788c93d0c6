//! T3.2 and F3.6: returns of the primary, light and rough tasks at episodes
//! 0/100/300/1000 for eps 0.1/0.5/0.9 (thesis Table 3.2), and the initial
//! steps to goal with and without the priors learned off policy (Fig. 3.6).
//! Run with and without the Watkins cut, which the thesis does not specify.

// The tables here are indexed by (trace rule, eps, episode, task) at once;
// index loops say that more plainly than nested zips.
#![allow(clippy::needless_range_loop)]

use std::path::Path;

use rl_core::seed::Seed;
use serde::{Deserialize, Serialize};

use agents::discovery::{Divergence, EvalPoint};
use agents::stats::{mean, std_error};

use super::run::{self, PriorsResult, RunConfig, TASKS};
use crate::Error;
use crate::reproduce::figure::{self, Colour, Legend, LinePlot, Series, Style};
use crate::reproduce::format::sig;
use crate::reproduce::report::Claim;
use crate::reproduce::table::Table;
use crate::reproduce::target::{cell_error, from_json, to_json};
use crate::reproduce::{CellOutput, CellSpec, FigureRef, MdTable, Mode, ReportSection, Target};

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

fn scale(mode: Mode) -> (u32, u32) {
    match mode {
        Mode::Quick => (4, 300),
        Mode::Full => (30, 1000),
    }
}

/// The T3.2 + F3.6 target.
#[derive(Debug, Clone, Copy, Default)]
pub struct TaskReturns;

/// One cell.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Cell {
    /// Behaviour exploration.
    pub epsilon: f64,
    /// Watkins cut.
    pub watkins: bool,
    /// Run index.
    pub run: u32,
    /// The run.
    pub config: RunConfig,
}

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

/// Initial steps to goal over runs: (without priors, with priors).
type StepsPair = (Vec<f64>, Vec<f64>);

struct Collected {
    /// `[watkins][eps][episode][task]` -> returns over runs.
    returns: Vec<Vec<Vec<Vec<Vec<f64>>>>>,
    /// `[watkins][eps][task]` -> (without, with) steps over runs.
    priors: Vec<Vec<Vec<StepsPair>>>,
    /// `[watkins][eps][task]` -> runs in which the task had been discovered by the last evaluation.
    discovered: Vec<Vec<Vec<u32>>>,
    /// `[watkins][eps]` -> episodes at which runs diverged.
    diverged: Vec<Vec<Vec<u32>>>,
}

impl Target for TaskReturns {
    fn id(&self) -> &'static str {
        "T3.2"
    }

    fn title(&self) -> &'static str {
        "returns of the primary, light and rough tasks (Table 3.2) and initial steps to goal with and without priors (Fig. 3.6)"
    }

    fn cells(&self, mode: Mode) -> Result<Vec<CellSpec>, Error> {
        let (runs, episodes) = scale(mode);
        let mut cells = Vec::new();
        for watkins in [false, true] {
            for &eps in &EPSILONS {
                for r in 0..runs {
                    let at = EPISODES
                        .iter()
                        .copied()
                        .filter(|&e| e <= episodes)
                        .collect();
                    let mut config =
                        RunConfig::new(1.0, 0.1, eps, episodes, watkins).evaluated(at, 100, 100);
                    config.priors = true;
                    let cell = Cell {
                        epsilon: eps,
                        watkins,
                        run: r,
                        config,
                    };
                    let cut = if watkins { "watkins" } else { "nocut" };
                    cells.push(CellSpec::new(format!("{cut}_eps={eps}_run={r}"), &cell)?);
                }
            }
        }
        Ok(cells)
    }

    fn run_cell(&self, cell: &CellSpec, seed: Seed) -> Result<CellOutput, Error> {
        let c: Cell = cell.config_as()?;
        let out = run::run(&c.config, seed).map_err(cell_error(self.id(), cell))?;
        to_json(
            "T3.2 output",
            &Output {
                evals: out.run.evals,
                priors: out.priors,
                clusters: out.run.clusters.last().copied().unwrap_or(0),
                diverged: out.run.diverged,
            },
        )
    }

    fn report(
        &self,
        mode: Mode,
        cells: &[(CellSpec, CellOutput)],
        out_dir: &Path,
    ) -> Result<ReportSection, Error> {
        let (runs, episodes) = scale(mode);
        let eval_eps: Vec<u32> = EPISODES
            .iter()
            .copied()
            .filter(|&e| e <= episodes)
            .collect();
        let mut col = Collected {
            returns: vec![vec![vec![vec![Vec::new(); 3]; eval_eps.len()]; 3]; 2],
            priors: vec![vec![vec![(Vec::new(), Vec::new()); 3]; 3]; 2],
            discovered: vec![vec![vec![0; 3]; 3]; 2],
            diverged: vec![vec![Vec::new(); 3]; 2],
        };
        for (spec, output) in cells {
            let c: Cell = spec.config_as()?;
            let o: Output = from_json(&format!("output of {}", spec.id), output)?;
            let w = usize::from(c.watkins);
            let Some(e) = EPSILONS.iter().position(|&x| x == c.epsilon) else {
                continue;
            };
            // A diverged run has no complete evaluations: it is counted,
            // not averaged.
            let (Some(priors), None) = (&o.priors, &o.diverged) else {
                col.diverged[w][e].push(o.diverged.as_ref().map_or(0, |d| d.episode));
                continue;
            };
            for p in &o.evals {
                if let Some(k) = eval_eps.iter().position(|&x| x == p.episode) {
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
        let m = |v: &Vec<f64>| mean(v.iter().copied());

        let mut tables = Vec::new();
        let mut comparison = MdTable::new(
            format!(
                "Average return g_k (eq. 3.6: 100 trials x 100 greedy steps) after k episodes, thesis / ours \
                 (ours: mean +- standard error over the runs of {runs} that did not diverge, no Watkins cut; \
                 the thesis: 30 runs, cut unspecified). Our runs stop at episode {episodes}."
            ),
            &[
                "eps",
                "episode",
                "primary: thesis / ours",
                "light: thesis / ours",
                "rough: thesis / ours",
            ],
        );
        for (e, &eps) in EPSILONS.iter().enumerate() {
            for (k, &ep) in eval_eps.iter().enumerate() {
                let ki = EPISODES.iter().position(|&x| x == ep).unwrap_or(0);
                let mut row = vec![eps.to_string(), ep.to_string()];
                for t in 0..3 {
                    row.push(format!(
                        "{} / {} +- {}",
                        sig(THESIS[e][ki][t], 4),
                        sig(m(&col.returns[0][e][k][t]), 4),
                        sig(std_error(&col.returns[0][e][k][t]), 2)
                    ));
                }
                comparison.push(row);
            }
        }
        let mut watkins_table = MdTable::new(
            format!("The same with the Watkins cut (ours, mean over {runs} runs): no cut / cut."),
            &["eps", "episode", "primary", "light", "rough"],
        );
        for (e, &eps) in EPSILONS.iter().enumerate() {
            for (k, &ep) in eval_eps.iter().enumerate() {
                let mut row = vec![eps.to_string(), ep.to_string()];
                for t in 0..3 {
                    row.push(format!(
                        "{} / {}",
                        sig(m(&col.returns[0][e][k][t]), 4),
                        sig(m(&col.returns[1][e][k][t]), 4)
                    ));
                }
                watkins_table.push(row);
            }
        }
        tables.push(watkins_table);
        let mut priors_table = MdTable::new(
            "Fig. 3.6: steps to the goal in the first learning episode of each task (cap 5000), \
             mean over runs: without priors / with the priors learned off policy."
                .to_string(),
            &["eps", "Watkins cut", "primary", "light", "rough"],
        );
        for w in 0..2 {
            for (e, &eps) in EPSILONS.iter().enumerate() {
                let mut row = vec![
                    eps.to_string(),
                    if w == 1 { "yes" } else { "no" }.to_string(),
                ];
                for t in 0..3 {
                    let (a, b) = &col.priors[w][e][t];
                    row.push(format!("{} / {}", sig(m(a), 4), sig(m(b), 4)));
                }
                priors_table.push(row);
            }
        }
        tables.push(priors_table);

        // Claims, judged separately for each trace rule (and on both for F3.6).
        let last = eval_eps.len() - 1;
        let mut claims = Vec::new();
        for w in 0..2 {
            let rule = if w == 1 { "Watkins cut" } else { "no cut" };
            let mut improved = Vec::new();
            let mut all_improved = true;
            for e in 0..3 {
                for t in 0..3 {
                    let first = m(&col.returns[w][e][0][t]);
                    let end = m(&col.returns[w][e][last][t]);
                    all_improved &= end > first;
                    improved.push(format!(
                        "eps {} {}: {} -> {}",
                        EPSILONS[e],
                        TASKS[t],
                        sig(first, 4),
                        sig(end, 4)
                    ));
                }
            }
            claims.push(Claim::new(
                format!("returns increase with the episodes for the primary task and for the auxiliary tasks ({rule})"),
                format!("for every eps and task the mean return at episode {} exceeds that at episode 0", eval_eps[last]),
                all_improved,
                improved.join("; "),
            ));
            let prim: Vec<f64> = (0..3).map(|e| m(&col.returns[w][e][last][0])).collect();
            claims.push(Claim::new(
                format!(
                    "greedier behaviour policies give higher returns for the primary task ({rule})"
                ),
                format!(
                    "at episode {} the primary return is highest at eps 0.1",
                    eval_eps[last]
                ),
                prim[0] > prim[1] && prim[0] > prim[2],
                format!(
                    "primary at eps 0.1 / 0.5 / 0.9: {}",
                    prim.iter()
                        .map(|v| sig(*v, 4))
                        .collect::<Vec<_>>()
                        .join(" / ")
                ),
            ));
            let light: Vec<f64> = (0..3).map(|e| m(&col.returns[w][e][last][1])).collect();
            claims.push(Claim::new(
                format!(
                    "the light task benefits from a more exploratory behaviour policy ({rule})"
                ),
                format!(
                    "at episode {} the light return at eps 0.9 exceeds that at eps 0.1",
                    eval_eps[last]
                ),
                light[2] > light[0],
                format!(
                    "light at eps 0.1 / 0.5 / 0.9: {}",
                    light
                        .iter()
                        .map(|v| sig(*v, 4))
                        .collect::<Vec<_>>()
                        .join(" / ")
                ),
            ));
        }
        for w in 0..2 {
            let rule = if w == 1 { "Watkins cut" } else { "no cut" };
            let mut fewer = true;
            let mut ev = Vec::new();
            for e in 0..3 {
                for t in 0..3 {
                    let (a, b) = &col.priors[w][e][t];
                    fewer &= m(b) < m(a);
                    ev.push(format!(
                        "eps {} {}: {} -> {}",
                        EPSILONS[e],
                        TASKS[t],
                        sig(m(a), 4),
                        sig(m(b), 4)
                    ));
                }
            }
            claims.push(Claim::new(
                format!("Fig. 3.6: the initial number of steps to the goal is significantly reduced when the learned priors are used ({rule})"),
                "for every task and eps the mean steps with priors are below those without",
                fewer,
                ev.join("; "),
            ));
        }

        // Data files and figures.
        let mut columns: Vec<(String, Vec<f64>)> = vec![(
            "episode".into(),
            eval_eps.iter().map(|&e| f64::from(e)).collect(),
        )];
        for w in 0..2 {
            for (e, &eps) in EPSILONS.iter().enumerate() {
                for t in 0..3 {
                    let cut = if w == 1 { "watkins" } else { "nocut" };
                    columns.push((
                        format!("{cut}_eps={eps}_{}", TASKS[t]),
                        (0..eval_eps.len())
                            .map(|k| m(&col.returns[w][e][k][t]))
                            .collect(),
                    ));
                }
            }
        }
        let cols: Vec<(&str, &[f64])> = columns
            .iter()
            .map(|(n, v)| (n.as_str(), v.as_slice()))
            .collect();
        let table = Table::from_columns(&cols).map_err(|message| Error::Report {
            target: self.id().into(),
            message,
        })?;
        let mut files = table.write(out_dir, "returns").map(|f| f.to_vec())?;
        let mut pcols: Vec<(String, Vec<f64>)> = vec![("eps".into(), EPSILONS.to_vec())];
        for w in 0..2 {
            for t in 0..3 {
                let cut = if w == 1 { "watkins" } else { "nocut" };
                pcols.push((
                    format!("{cut}_{}_without", TASKS[t]),
                    (0..3).map(|e| m(&col.priors[w][e][t].0)).collect(),
                ));
                pcols.push((
                    format!("{cut}_{}_with", TASKS[t]),
                    (0..3).map(|e| m(&col.priors[w][e][t].1)).collect(),
                ));
            }
        }
        let pc: Vec<(&str, &[f64])> = pcols
            .iter()
            .map(|(n, v)| (n.as_str(), v.as_slice()))
            .collect();
        let ptable = Table::from_columns(&pc).map_err(|message| Error::Report {
            target: self.id().into(),
            message,
        })?;
        files.extend(ptable.write(out_dir, "priors")?);

        let mut figures = Vec::new();
        for w in 0..2 {
            let cut = if w == 1 { "watkins" } else { "nocut" };
            let panels: Vec<LinePlot> = (0..3)
                .map(|t| {
                    let mut series = Vec::new();
                    for (e, &eps) in EPSILONS.iter().enumerate() {
                        series.push(Series {
                            label: format!("ours, eps {eps}"),
                            points: eval_eps
                                .iter()
                                .enumerate()
                                .map(|(k, &ep)| (f64::from(ep), m(&col.returns[w][e][k][t])))
                                .collect(),
                            style: Style::Line,
                            colour: Colour::Palette(e),
                        });
                        series.push(Series {
                            label: format!("thesis, eps {eps}"),
                            points: EPISODES
                                .iter()
                                .enumerate()
                                .map(|(k, &ep)| (f64::from(ep), THESIS[e][k][t]))
                                .collect(),
                            style: Style::Markers,
                            colour: Colour::Palette(e),
                        });
                    }
                    LinePlot {
                        title: format!(
                            "{} task ({})",
                            TASKS[t],
                            if w == 1 { "Watkins cut" } else { "no cut" }
                        ),
                        x_label: "episodes".into(),
                        y_label: "average return g_k".into(),
                        log_x: false,
                        y_from_zero: false,
                        legend: Legend::LowerRight,
                        series,
                    }
                })
                .collect();
            let file = format!("table3_2_{cut}.svg");
            figure::write_svg(&out_dir.join(&file), &panels, (460, 400))?;
            figures.push(FigureRef {
                file,
                caption: format!(
                    "returns vs episodes ({}); lines: ours, markers: thesis",
                    if w == 1 { "Watkins cut" } else { "no cut" }
                ),
            });
        }
        let panels: Vec<LinePlot> = (0..3)
            .map(|t| LinePlot {
                title: format!("Fig. 3.6: {} task", TASKS[t]),
                x_label: "eps".into(),
                y_label: "initial steps to goal".into(),
                log_x: false,
                y_from_zero: true,
                legend: Legend::UpperRight,
                series: (0..2)
                    .flat_map(|w| {
                        let cut = if w == 1 { ", cut" } else { "" };
                        [
                            Series {
                                label: format!("without priors{cut}"),
                                points: (0..3)
                                    .map(|e| (EPSILONS[e], m(&col.priors[w][e][t].0)))
                                    .collect(),
                                style: if w == 0 { Style::Line } else { Style::Markers },
                                colour: Colour::Palette(0),
                            },
                            Series {
                                label: format!("with priors{cut}"),
                                points: (0..3)
                                    .map(|e| (EPSILONS[e], m(&col.priors[w][e][t].1)))
                                    .collect(),
                                style: if w == 0 { Style::Line } else { Style::Markers },
                                colour: Colour::Palette(1),
                            },
                        ]
                    })
                    .collect(),
            })
            .collect();
        figure::write_svg(&out_dir.join("fig3_6.svg"), &panels, (420, 380))?;
        figures.push(FigureRef {
            file: "fig3_6.svg".into(),
            caption: "initial steps to goal without and with learned priors (lines: no cut; markers: Watkins cut)".into(),
        });

        let mut diverged_table = MdTable::new(
            "Runs that diverged (an update's TD error became infinite; the run stopped and is left out of every mean), with the episodes at which they did.".to_string(),
            &["eps", "no cut", "Watkins cut"],
        );
        for (e, &eps) in EPSILONS.iter().enumerate() {
            let cell = |w: usize| {
                let d = &col.diverged[w][e];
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
            diverged_table.push(vec![eps.to_string(), cell(0), cell(1)]);
        }
        tables.insert(0, diverged_table);
        let discovered: Vec<String> = (0..3)
            .map(|e| {
                format!(
                    "eps {}: light {}/{}, rough {}/{}",
                    EPSILONS[e], col.discovered[0][e][1], runs, col.discovered[0][e][2], runs
                )
            })
            .collect();
        let computed = format!(
            "Algorithm 2 in our ch. 3 world, epsilon-greedy behaviour on the primary task, n = 1, seed \
             variance 0.1, Q(lambda) with alpha 0.3 (divided by the number of active features), gamma 0.9, \
             lambda 0.9, rewards +100 at the goal, -100 for a bump, -10 otherwise. After 0, 100, 300 and \
             1000 episodes each task is evaluated by eq. 3.6 with its greedy policy; the light and rough \
             tasks are the auxiliary tasks whose cluster centroids round to light-only and rough-only \
             (runs in which they were discovered: {}). F3.6: after the last episode, one learning episode \
             of each task as the agent's own task (same eps, Q(lambda)), from zero values and from the \
             values learned off policy, from the same start and random stream.",
            discovered.join("; ")
        );
        Ok(ReportSection {
            id: self.id().into(),
            title: self.title().into(),
            computed,
            runs: format!(
                "{runs} runs x {episodes} episodes for each eps and trace rule (thesis: 30 runs x 1000 episodes)"
            ),
            comparison,
            tables,
            claims,
            figures,
            files,
        })
    }
}
