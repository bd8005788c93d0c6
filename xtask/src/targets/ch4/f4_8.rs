//! F4.8: computation time per episode against the sequence length
//! m_b = m_t = m of transition-sequence replay, in the navigation world
//! (thesis Fig. 4.8: linear growth, up to ~750 s per episode at length 2000
//! on an i7 at 2.7 GHz).
//!
//! Unlike every other target this one *measures wall time*: its numbers
//! depend on the machine and on what else runs on it, so its cells should be
//! run alone (`--only F4.8 --jobs 1`). A cell's times are cached like any
//! other output, so a resumed run reports the times measured first.

use std::path::Path;
use std::time::Instant;

use agents::stats::mean_sd;
use agents::{AgentConfig, AgentError, EvalSchedule};
use replay::ReplayOrder;
use rl_core::seed::Seed;
use serde::{Deserialize, Serialize};

use super::worlds::{self, DEFAULT_MEMORY, Memory};
use crate::Error;
use crate::reproduce::figure::{self, Colour, Legend, LinePlot, Series, Style};
use crate::reproduce::format::sig;
use crate::reproduce::report::Claim;
use crate::reproduce::table::Table;
use crate::reproduce::target::{cell_error, from_json, to_json};
use crate::reproduce::{CellOutput, CellSpec, FigureRef, MdTable, Mode, ReportSection, Target};

/// Sequence lengths m (= m_b = m_t) timed.
pub const LENGTHS: [usize; 5] = [10, 100, 500, 1000, 2000];

/// The thesis's time per episode at length 2000, seconds (read off Fig. 4.8).
const THESIS_S_AT_2000: f64 = 750.0;

/// The F4.8 target.
#[derive(Debug, Clone, Copy)]
pub struct ReplayTiming;

/// One cell: one run at one length.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Cell {
    /// Run index.
    pub run: u32,
    /// m_b = m_t.
    pub length: usize,
    /// The agent: every hyperparameter of the run.
    pub agent: AgentConfig,
}

impl Cell {
    /// Run `run` at length `length`: the ch. 4 learning rule, eps 0.1 on
    /// the primary task, one transition-sequence learner of the secondary
    /// task with m_b = m_t = `length` and the default n_v, no evaluation.
    fn new(run: u32, length: usize, episodes: u32, max_steps: u32) -> Self {
        let mut agent = AgentConfig::new(worlds::learner(), 0.1, episodes, max_steps);
        agent.eval.schedule = EvalSchedule::At(vec![]);
        agent.replay = vec![worlds::sequences(
            "transition sequences",
            Memory {
                m_b: length,
                m_t: length,
                n_v: DEFAULT_MEMORY.n_v,
            },
            ReplayOrder::Forward,
        )];
        Cell { run, length, agent }
    }
}

/// What a cell measured.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Timing {
    /// Mean wall time per episode, seconds: behaviour, both tasks' online
    /// updates, the sequence bookkeeping (Alg. 3, 4) and the replay (Alg. 5).
    pub mean_s: f64,
    /// Mean replay updates per episode.
    pub updates: f64,
    /// Mean behaviour steps per episode.
    pub steps: f64,
}

fn run(c: &Cell, seed: Seed) -> Result<Timing, AgentError> {
    worlds::with_navigation_run(&c.agent, seed, |mut run| {
        let (mut total_s, mut updates, mut steps) = (0.0, 0u64, 0u64);
        for _ in 0..c.agent.episodes {
            let start = Instant::now();
            let report = run.episode()?;
            total_s += start.elapsed().as_secs_f64();
            updates += report.replay_updates.iter().sum::<usize>() as u64;
            steps += report.steps;
        }
        let n = f64::from(c.agent.episodes.max(1));
        Ok(Timing {
            mean_s: total_s / n,
            updates: updates as f64 / n,
            steps: steps as f64 / n,
        })
    })
}

fn config(mode: Mode) -> (u32, u32) {
    match mode {
        Mode::Quick => (3, 100),
        Mode::Full => (30, 300),
    }
}

impl Target for ReplayTiming {
    fn id(&self) -> &'static str {
        "F4.8"
    }

    fn title(&self) -> &'static str {
        "computation time per episode against the transition-sequence length (Fig. 4.8)"
    }

    fn cells(&self, mode: Mode) -> Result<Vec<CellSpec>, Error> {
        let (runs, episodes) = config(mode);
        let mut cells = Vec::new();
        for length in LENGTHS {
            for run in 0..runs {
                cells.push(CellSpec::new(
                    format!("m={length}_run={run}"),
                    &Cell::new(run, length, episodes, 1000),
                )?);
            }
        }
        Ok(cells)
    }

    fn run_cell(&self, cell: &CellSpec, seed: Seed) -> Result<CellOutput, Error> {
        let c: Cell = cell.config_as()?;
        let out = run(&c, seed).map_err(cell_error(self.id(), cell))?;
        to_json("F4.8 timing", &out)
    }

    fn report(
        &self,
        mode: Mode,
        cells: &[(CellSpec, CellOutput)],
        out_dir: &Path,
    ) -> Result<ReportSection, Error> {
        let (runs, episodes) = config(mode);
        let report_err = |message: String| Error::Report {
            target: self.id().into(),
            message,
        };
        let mut rows = Vec::new();
        for length in LENGTHS {
            let mut times = Vec::new();
            let mut updates = Vec::new();
            let mut steps = Vec::new();
            for (spec, output) in cells {
                let c: Cell = spec.config_as()?;
                if c.length == length {
                    let t: Timing = from_json(&format!("output of {}", spec.id), output)?;
                    times.push(t.mean_s);
                    updates.push(t.updates);
                    steps.push(t.steps);
                }
            }
            if times.is_empty() {
                return Err(report_err(format!("no cells for m = {length}")));
            }
            let (m, sd) = mean_sd(&times);
            rows.push((
                length as f64,
                m,
                sd,
                mean_sd(&updates).0,
                times.len(),
                mean_sd(&steps).0,
            ));
        }
        // Least-squares line through the means, and its R^2.
        let n = rows.len() as f64;
        let (sx, sy) = rows.iter().fold((0.0, 0.0), |(a, b), r| (a + r.0, b + r.1));
        let (mx, my) = (sx / n, sy / n);
        let sxx: f64 = rows.iter().map(|r| (r.0 - mx).powi(2)).sum();
        let sxy: f64 = rows.iter().map(|r| (r.0 - mx) * (r.1 - my)).sum();
        let slope = sxy / sxx;
        let intercept = my - slope * mx;
        let ss_res: f64 = rows
            .iter()
            .map(|r| (r.1 - (intercept + slope * r.0)).powi(2))
            .sum();
        let ss_tot: f64 = rows.iter().map(|r| (r.1 - my).powi(2)).sum();
        let r2 = if ss_tot > 0.0 {
            1.0 - ss_res / ss_tot
        } else {
            0.0
        };
        let at_2000 = rows.last().map_or(f64::NAN, |r| r.1);

        let mut comparison = MdTable::new(
            format!(
                "Wall time per episode (mean +- sd over {runs} runs of {episodes} episodes each; one thread), replay updates per episode. Thesis: Fig. 4.8 only, up to about {THESIS_S_AT_2000} s per episode at length 2000 on an Intel i7 at 2.7 GHz."
            ),
            &[
                "sequence length m",
                "time per episode",
                "replay updates per episode",
                "behaviour steps per episode",
                "runs",
            ],
        );
        for r in &rows {
            comparison.push(vec![
                format!("{}", r.0),
                format!("{} ms +- {} ms", sig(r.1 * 1e3, 3), sig(r.2 * 1e3, 2)),
                sig(r.3, 3),
                sig(r.5, 3),
                r.4.to_string(),
            ]);
        }
        comparison.push(vec![
            "linear fit".into(),
            format!(
                "{} ms + {} us x m, R^2 = {}",
                sig(intercept * 1e3, 3),
                sig(slope * 1e6, 3),
                sig(r2, 4)
            ),
            String::new(),
            String::new(),
            String::new(),
        ]);
        let claims = vec![
            Claim::new(
                "the computation time per episode grows linearly with the sequence length",
                "a straight line through the mean times has R^2 >= 0.95",
                r2 >= 0.95,
                format!("R^2 = {}", sig(r2, 4)),
            ),
            Claim::new(
                "replaying sequences of length 2000 costs up to about 750 s per episode (i7, 2.7 GHz)",
                "ours is at most the thesis's time (a different machine and implementation: the ratio is what is reported)",
                at_2000 <= THESIS_S_AT_2000,
                format!(
                    "{} ms per episode at m = 2000, {} times less than 750 s",
                    sig(at_2000 * 1e3, 3),
                    sig(THESIS_S_AT_2000 / at_2000, 3)
                ),
            ),
        ];
        let xs: Vec<f64> = rows.iter().map(|r| r.0).collect();
        let ms: Vec<f64> = rows.iter().map(|r| r.1 * 1e3).collect();
        let sds: Vec<f64> = rows.iter().map(|r| r.2 * 1e3).collect();
        let ups: Vec<f64> = rows.iter().map(|r| r.3).collect();
        let files = Table::from_columns(&[
            ("sequence_length", xs.as_slice()),
            ("ms_per_episode", ms.as_slice()),
            ("sd_ms", sds.as_slice()),
            ("replay_updates_per_episode", ups.as_slice()),
        ])
        .map_err(report_err)?
        .write(out_dir, "time_per_episode")
        .map(|f| f.to_vec())?;
        let figures = vec![FigureRef {
            file: "fig4_8.svg".into(),
            caption: format!(
                "wall time per episode against sequence length, mean over {runs} runs, and the least-squares line"
            ),
        }];
        figure::write_svg(
            &out_dir.join(&figures[0].file),
            &[LinePlot {
                title: "F4.8: time per episode".into(),
                x_label: "sequence length m = m_b = m_t".into(),
                y_label: "ms per episode".into(),
                log_x: false,
                y_from_zero: true,
                legend: Legend::LowerRight,
                series: vec![
                    Series {
                        label: "measured".into(),
                        points: xs.iter().copied().zip(ms.iter().copied()).collect(),
                        style: Style::Markers,
                        colour: Colour::Palette(0),
                    },
                    Series {
                        label: "linear fit".into(),
                        points: xs
                            .iter()
                            .map(|&x| (x, (intercept + slope * x) * 1e3))
                            .collect(),
                        style: Style::Line,
                        colour: Colour::Palette(1),
                    },
                ],
            }],
            (720, 460),
        )?;
        Ok(ReportSection {
            id: self.id().into(),
            title: self.title().into(),
            computed: "The ch. 4 navigation world: eps-greedy behaviour (eps 0.1) on the primary task, the secondary task learned by Q-learning plus transition-sequence replay with m_b = m_t = m and n_v = 50, the libraries replayed in full at every episode end (Alg. 5). The wall time of each whole episode (behaviour, both online updates, Alg. 3 and 4 bookkeeping, Alg. 5 replay) is measured with a monotonic clock in one thread and averaged over the run's episodes. **These are timings, not seeded results**: they depend on the machine and its load, and were measured on the 2-core machine that runs CI. `cargo xtask bench` (benches/sequences.rs in crate replay) measures the same cost with criterion. Theta_b and Theta_t hold the transitions of the current episode only (the window is cleared at each episode end), so a sequence is never longer than the episode that made it: once m exceeds the behaviour steps per episode, a longer m adds nothing, and the time levels off. The cost per replay update is what grows linearly (the criterion benchmark, with episodes as long as m, shows it).".into(),
            runs: format!("{runs} runs x {episodes} episodes per length (thesis: 30 runs)"),
            comparison,
            tables: vec![],
            claims,
            figures,
            files,
        })
    }
}
