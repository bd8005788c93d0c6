//! F4.5: transition-sequence, uniform, prioritized and no replay applied to
//! the primary task of the navigation world, for several exploration rates
//! (thesis Fig. 4.5, section 4.4 "Application to the Primary Task").

use std::path::Path;

use rl_core::seed::Seed;
use serde::{Deserialize, Serialize};

use agents::primary::PrimaryOutput;
use agents::stats::{head_mean, mean, mean_curve, tail_mean};
use agents::{AgentConfig, EvalConfig, EvalSchedule};

use super::worlds::{self, DEFAULT_MEMORY};
use crate::Error;
use crate::reproduce::figure::{self, Colour, Legend, LinePlot, Series, Style};
use crate::reproduce::format::sig;
use crate::reproduce::report::Claim;
use crate::reproduce::table::Table;
use crate::reproduce::target::{cell_error, from_json, to_json};
use crate::reproduce::{CellOutput, CellSpec, FigureRef, MdTable, Mode, ReportSection, Target};

/// The exploration rates compared. The thesis shows "different values" of
/// epsilon without listing them; these are T3.2's.
pub const EPSILONS: [f64; 3] = [0.1, 0.5, 0.9];

/// Share of the evaluated episodes that counts as "early".
const EARLY: f64 = 0.1;
/// Share of the evaluated episodes that counts as "late".
const LATE: f64 = 0.25;

/// The F4.5 target.
#[derive(Debug, Clone, Copy)]
pub struct PrimaryReplay;

/// One cell: one run at one epsilon.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Cell {
    /// Run index.
    pub run: u32,
    /// The agents: every hyperparameter of the run.
    pub config: AgentConfig,
}

fn config(mode: Mode, epsilon: f64) -> (u32, AgentConfig) {
    let (runs, episodes, trials) = match mode {
        Mode::Quick => (2, 100, 20),
        Mode::Full => (30, 1000, 100),
    };
    let mut cfg = AgentConfig::new(worlds::learner(), epsilon, episodes, 1000);
    cfg.eval = EvalConfig {
        trials,
        steps: 100,
        schedule: EvalSchedule::Every(1),
    };
    cfg.replay = worlds::compared_strategies(100_000);
    (runs, cfg)
}

/// Mean curves and window means of one epsilon's runs.
struct Summary {
    epsilon: f64,
    runs: usize,
    curve: Vec<Vec<f64>>,
    early: Vec<f64>,
    overall: Vec<f64>,
    late: Vec<f64>,
    updates: Vec<f64>,
}

impl Target for PrimaryReplay {
    fn id(&self) -> &'static str {
        "F4.5"
    }

    fn title(&self) -> &'static str {
        "navigation primary task with transition-sequence, uniform, prioritized and no replay for several epsilon (Fig. 4.5)"
    }

    fn cells(&self, mode: Mode) -> Result<Vec<CellSpec>, Error> {
        let mut cells = Vec::new();
        for eps in EPSILONS {
            let (runs, cfg) = config(mode, eps);
            for r in 0..runs {
                cells.push(CellSpec::new(
                    format!("eps={eps}_run={r}"),
                    &Cell {
                        run: r,
                        config: cfg.clone(),
                    },
                )?);
            }
        }
        Ok(cells)
    }

    fn run_cell(&self, cell: &CellSpec, seed: Seed) -> Result<CellOutput, Error> {
        let c: Cell = cell.config_as()?;
        let out = worlds::run_primary(&c.config, seed).map_err(cell_error(self.id(), cell))?;
        to_json("F4.5 output", &out)
    }

    fn report(
        &self,
        mode: Mode,
        cells: &[(CellSpec, CellOutput)],
        out_dir: &Path,
    ) -> Result<ReportSection, Error> {
        let report_err = |message: String| Error::Report {
            target: self.id().into(),
            message,
        };
        let (_, cfg) = config(mode, EPSILONS[0]);
        let names: Vec<String> = cfg.replay.iter().map(|l| l.name.clone()).collect();
        let n = names.len();
        let mut summaries = Vec::new();
        for eps in EPSILONS {
            let mut outs: Vec<PrimaryOutput> = Vec::new();
            for (spec, output) in cells {
                let c: Cell = spec.config_as()?;
                if c.config.epsilon == eps {
                    outs.push(from_json(&format!("output of {}", spec.id), output)?);
                }
            }
            if outs.is_empty() {
                return Err(report_err(format!("no cells for eps {eps}")));
            }
            if outs
                .iter()
                .any(|o| o.returns.len() != n || o.updates.len() != n)
            {
                return Err(report_err(format!(
                    "a cell at eps {eps} has the wrong strategies"
                )));
            }
            let curve: Vec<Vec<f64>> = (0..n)
                .map(|i| {
                    let runs: Vec<Vec<f64>> = outs.iter().map(|o| o.returns[i].clone()).collect();
                    mean_curve(&runs)
                })
                .collect();
            summaries.push(Summary {
                epsilon: eps,
                runs: outs.len(),
                early: curve.iter().map(|c| head_mean(c, EARLY)).collect(),
                overall: curve.iter().map(|c| mean(c.iter().copied())).collect(),
                late: curve.iter().map(|c| tail_mean(c, LATE)).collect(),
                updates: (0..n)
                    .map(|i| mean(outs.iter().map(|o| o.updates[i] as f64)))
                    .collect(),
                curve,
            });
        }

        let mut comparison = MdTable::new(
            format!(
                "Primary task's g_k (eq. 3.6, {} trials x {} greedy steps, after every episode), mean over the runs: over the first {:.0} % of the episodes (early), all of them (G_e), and the last {:.0} % (late); replay updates per run. The thesis gives Fig. 4.5 only, no numbers.",
                cfg.eval.trials,
                cfg.eval.steps,
                EARLY * 100.0,
                LATE * 100.0
            ),
            &[
                "eps",
                "strategy",
                "runs",
                "early",
                "G_e",
                "late",
                "replay updates per run",
            ],
        );
        for s in &summaries {
            for (i, name) in names.iter().enumerate() {
                comparison.push(vec![
                    s.epsilon.to_string(),
                    name.clone(),
                    s.runs.to_string(),
                    sig(s.early[i], 4),
                    sig(s.overall[i], 4),
                    sig(s.late[i], 4),
                    sig(s.updates[i], 3),
                ]);
            }
        }

        // Advantage of transition sequences over the best of the others.
        let advantage =
            |v: &[f64]| -> f64 { v[0] - v[1..].iter().copied().fold(f64::NEG_INFINITY, f64::max) };
        let hi = summaries.last().expect("EPSILONS is not empty");
        let lo = &summaries[0];
        let adv_hi = advantage(&hi.early);
        let adv_lo = advantage(&lo.early);
        let claims = vec![
            Claim::new(
                "at the most exploratory behaviour, replaying transition sequences helps most in the early episodes",
                format!(
                    "at eps {}, the early mean of TS exceeds those of uniform, prioritized and no replay",
                    hi.epsilon
                ),
                adv_hi > 0.0,
                format!(
                    "early at eps {}: TS {} / uniform {} / prioritized {} / none {}",
                    hi.epsilon,
                    sig(hi.early[0], 4),
                    sig(hi.early[1], 4),
                    sig(hi.early[2], 4),
                    sig(hi.early[3], 4)
                ),
            ),
            Claim::new(
                "the benefit of transition sequences grows with exploration (rarer high rewards)",
                format!(
                    "TS's early advantage over the best other strategy is larger at eps {} than at eps {}",
                    hi.epsilon, lo.epsilon
                ),
                adv_hi > adv_lo,
                format!(
                    "early advantage: {} at eps {}, {} at eps {}",
                    sig(adv_hi, 3),
                    hi.epsilon,
                    sig(adv_lo, 3),
                    lo.epsilon
                ),
            ),
            Claim::new(
                "after the initial episodes, uniform or prioritized replay become more useful than transition sequences",
                format!(
                    "at eps {}, the late mean of uniform or prioritized is at least TS's",
                    hi.epsilon
                ),
                hi.late[1].max(hi.late[2]) >= hi.late[0],
                format!(
                    "late at eps {}: TS {} / uniform {} / prioritized {}",
                    hi.epsilon,
                    sig(hi.late[0], 4),
                    sig(hi.late[1], 4),
                    sig(hi.late[2], 4)
                ),
            ),
        ];

        let mut columns: Vec<(String, Vec<f64>)> = Vec::new();
        let evals = summaries
            .iter()
            .map(|s| s.curve[0].len())
            .min()
            .unwrap_or(0);
        columns.push(("episode".into(), (1..=evals).map(|e| e as f64).collect()));
        for s in &summaries {
            for (i, name) in names.iter().enumerate() {
                columns.push((
                    format!("eps{}_{}", s.epsilon, name.replace(' ', "_")),
                    s.curve[i][..evals].to_vec(),
                ));
            }
        }
        let cols: Vec<(&str, &[f64])> = columns
            .iter()
            .map(|(a, b)| (a.as_str(), b.as_slice()))
            .collect();
        let files = Table::from_columns(&cols)
            .map_err(report_err)?
            .write(out_dir, "primary_returns")
            .map(|f| f.to_vec())?;
        let plots: Vec<LinePlot> = summaries
            .iter()
            .map(|s| LinePlot {
                title: format!("F4.5: primary task, eps {}", s.epsilon),
                x_label: "episode".into(),
                y_label: "average primary return g_k".into(),
                log_x: false,
                y_from_zero: false,
                legend: Legend::LowerRight,
                series: (0..n)
                    .map(|i| Series {
                        label: names[i].clone(),
                        points: s.curve[i]
                            .iter()
                            .enumerate()
                            .map(|(e, &g)| ((e + 1) as f64, g))
                            .collect(),
                        style: Style::Line,
                        colour: Colour::Palette(i),
                    })
                    .collect(),
            })
            .collect();
        let figures = vec![FigureRef {
            file: "fig4_5.svg".into(),
            caption: "primary task's g_k per episode for each epsilon, mean over the runs, at equal replay budgets".into(),
        }];
        figure::write_svg(&out_dir.join(&figures[0].file), &plots, (720, 400))?;
        let computed = format!(
            "The ch. 4 navigation world; replay applied to the primary task B. Each strategy drives its own \
             agent, eps-greedy on its own values (Q-learning, alpha {}, gamma {}), so the agents' experience \
             differs; their worlds, policies and replay draw from streams with the same seeds. The agents run \
             in lockstep: in every episode the transition-sequence agent (mb = mt = {}, nv = {}, tau 1) replays \
             its libraries in full (Alg. 5), and the uniform and prioritized agents (exponent 1, buffers of {}) \
             get exactly as many updates in that episode. Episodes end at B or after {} steps. The thesis does \
             not list its epsilons; ours are {:?}.",
            cfg.learner.alpha,
            cfg.learner.gamma,
            DEFAULT_MEMORY.m_b,
            DEFAULT_MEMORY.n_v,
            worlds::buffer_capacity(&cfg),
            cfg.max_steps,
            EPSILONS
        );
        Ok(ReportSection {
            id: self.id().into(),
            title: self.title().into(),
            computed,
            runs: format!(
                "{} runs x {} episodes per epsilon (thesis: 30 runs, episodes not stated)",
                summaries[0].runs, cfg.episodes
            ),
            comparison,
            tables: vec![],
            claims,
            figures,
            files,
        })
    }
}
