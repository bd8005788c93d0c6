//! F4.4 with T4.1 (navigation) and F4.7 with T4.2 (mountain car): the
//! secondary task learned off policy with transition sequences, uniform,
//! prioritized and no replay at equal replay budgets, and G_e for each
//! memory setting (thesis Fig. 4.4 and 4.7, Tables 4.1 and 4.2). One target
//! type serves both worlds.

use std::path::Path;

use rl_core::seed::Seed;
use serde::{Deserialize, Serialize};

use agents::secondary::SecondaryOutput;
use agents::stats::{mean, mean_curve};
use agents::{AgentConfig, EvalConfig, EvalSchedule};

use super::worlds::{self, DEFAULT_MEMORY, Memory, World};
use crate::Error;
use crate::reproduce::figure::{self, Colour, Legend, LinePlot, Series, Style};
use crate::reproduce::format::sig;
use crate::reproduce::report::Claim;
use crate::reproduce::table::Table;
use crate::reproduce::target::{cell_error, from_json, to_json};
use crate::reproduce::{CellOutput, CellSpec, FigureRef, MdTable, Mode, ReportSection, Target};

/// Table 4.1's and 4.2's settings beyond the default (mb = mt = 1000, nv = 50).
pub const SETTINGS: [Memory; 6] = [
    Memory {
        m_b: 10,
        m_t: 1000,
        n_v: 50,
    },
    Memory {
        m_b: 100,
        m_t: 1000,
        n_v: 50,
    },
    Memory {
        m_b: 1000,
        m_t: 10,
        n_v: 50,
    },
    Memory {
        m_b: 1000,
        m_t: 100,
        n_v: 50,
    },
    Memory {
        m_b: 1000,
        m_t: 1000,
        n_v: 10,
    },
    Memory {
        m_b: 1000,
        m_t: 1000,
        n_v: 100,
    },
];

/// The thesis's numbers for one world.
#[derive(Debug, Clone, Copy)]
pub struct Thesis {
    /// G_e with the default memory.
    pub ts: f64,
    /// G_e without replay.
    pub none: f64,
    /// G_e for each of [`SETTINGS`].
    pub settings: [f64; 6],
    /// The difficulty ratio rho.
    pub rho: f64,
    /// Runs x episodes of the thesis.
    pub scale: (u32, u32),
}

/// The F4.4 / T4.1 and F4.7 / T4.2 targets.
#[derive(Debug, Clone, Copy)]
pub struct ReplayTarget {
    id: &'static str,
    title: &'static str,
    figure: &'static str,
    world: World,
    thesis: Thesis,
}

/// F4.4 with T4.1: the navigation world.
pub const NAVIGATION: ReplayTarget = ReplayTarget {
    id: "F4.4",
    title: "navigation secondary task with transition-sequence, uniform, prioritized and no replay (Fig. 4.4) and G_e per memory setting (Table 4.1)",
    figure: "fig4_4.svg",
    world: World::Navigation,
    thesis: Thesis {
        ts: 2610.4,
        none: 122.9,
        settings: [1559.7, 2509.7, 1072.5, 1159.2, 2236.6, 2679.5],
        rho: 0.0065,
        scale: (50, 1000),
    },
};

/// F4.7 with T4.2: the mountain car variant.
pub const MOUNTAIN_CAR: ReplayTarget = ReplayTarget {
    id: "F4.7",
    title: "mountain car secondary task with transition-sequence, uniform, prioritized and no replay (Fig. 4.7) and G_e per memory setting (Table 4.2)",
    figure: "fig4_7.svg",
    world: World::MountainCar,
    thesis: Thesis {
        ts: 229.9,
        none: 132.9,
        settings: [221.0, 225.1, 129.9, 190.5, 225.6, 228.4],
        rho: 0.0354,
        scale: (50, 5000),
    },
};

impl ReplayTarget {
    fn config(&self, mode: Mode) -> (u32, AgentConfig) {
        // The mountain car runs 5000 episodes in the thesis; evaluating all
        // eleven learners after every one of them would cost 5.5e8 greedy
        // steps per run, so its full mode evaluates every 25th episode.
        let (runs, episodes, trials, every, max_steps) = match (mode, self.world) {
            (Mode::Quick, World::Navigation) => (3, 150, 20, 1, 1000),
            (Mode::Full, World::Navigation) => (50, 1000, 100, 1, 1000),
            (Mode::Quick, World::MountainCar) => (2, 100, 20, 5, 2000),
            (Mode::Full, World::MountainCar) => (50, 5000, 100, 25, 2000),
        };
        let mut cfg = AgentConfig::new(worlds::learner(), 0.1, episodes, max_steps);
        cfg.eval = EvalConfig {
            trials,
            steps: 100,
            schedule: EvalSchedule::Every(every),
        };
        cfg.replay = worlds::secondary_learners(100_000, &SETTINGS, true);
        (runs, cfg)
    }
}

/// One cell: a run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Cell {
    /// Run index.
    pub run: u32,
    /// The agent: every hyperparameter of the run.
    pub config: AgentConfig,
}

/// G_e: the mean of the evaluated returns.
fn ge(v: &[f64]) -> f64 {
    mean(v.iter().copied())
}

impl Target for ReplayTarget {
    fn id(&self) -> &'static str {
        self.id
    }

    fn title(&self) -> &'static str {
        self.title
    }

    fn cells(&self, mode: Mode) -> Result<Vec<CellSpec>, Error> {
        let (runs, cfg) = self.config(mode);
        (0..runs)
            .map(|r| {
                CellSpec::new(
                    format!("run={r}"),
                    &Cell {
                        run: r,
                        config: cfg.clone(),
                    },
                )
            })
            .collect()
    }

    fn run_cell(&self, cell: &CellSpec, seed: Seed) -> Result<CellOutput, Error> {
        let c: Cell = cell.config_as()?;
        let out = worlds::run_secondary(self.world, &c.config, seed)
            .map_err(cell_error(self.id(), cell))?;
        to_json("replay target output", &out)
    }

    fn report(
        &self,
        mode: Mode,
        cells: &[(CellSpec, CellOutput)],
        out_dir: &Path,
    ) -> Result<ReportSection, Error> {
        let (runs, cfg) = self.config(mode);
        let th = self.thesis;
        let names: Vec<String> = cfg.replay.iter().map(|l| l.name.clone()).collect();
        let report_err = |message: String| Error::Report {
            target: self.id.into(),
            message,
        };
        let mut outs: Vec<SecondaryOutput> = Vec::new();
        for (spec, output) in cells {
            outs.push(from_json(&format!("output of {}", spec.id), output)?);
        }
        if outs.is_empty() {
            return Err(report_err("no cells".into()));
        }
        let n = names.len();
        if let Some(bad) = outs
            .iter()
            .find(|o| o.returns.len() != n || o.updates.len() != n)
        {
            return Err(report_err(format!(
                "a cell has {} learners, expected {n}",
                bad.returns.len()
            )));
        }
        // G_e per learner per run, and the mean curve per learner.
        let ge_runs: Vec<Vec<f64>> = (0..n)
            .map(|i| outs.iter().map(|o| ge(&o.returns[i])).collect())
            .collect();
        let ge_mean: Vec<f64> = ge_runs.iter().map(|v| ge(v)).collect();
        let episodes = cfg.episodes as usize;
        let evals = outs.iter().map(|o| o.returns[0].len()).min().unwrap_or(0);
        let curve: Vec<Vec<f64>> = (0..n)
            .map(|i| {
                let runs: Vec<Vec<f64>> = outs.iter().map(|o| o.returns[i].clone()).collect();
                mean_curve(&runs)
            })
            .collect();
        let steps: u64 = outs.iter().map(|o| o.steps).sum();
        let hits: u64 = outs.iter().map(|o| o.secondary_hits).sum();
        let rho = hits as f64 / steps.max(1) as f64;
        let hit_episodes: u64 = outs.iter().map(|o| o.secondary_episodes).sum();
        let episodes_run = outs.len() as u64 * u64::from(cfg.episodes);
        let updates: Vec<f64> = (0..n)
            .map(|i| outs.iter().map(|o| o.updates[i] as f64).sum::<f64>() / outs.len() as f64)
            .collect();

        let mut comparison = MdTable::new(
            format!(
                "G_e (mean over the evaluated episodes, every {}, of the secondary task's g_k, eq. 3.6 with {} trials x {} greedy steps), mean over {runs} runs x {episodes} episodes (thesis: {} x {}, every episode), and replay updates per run.",
                worlds::eval_every(&cfg),
                cfg.eval.trials,
                cfg.eval.steps,
                th.scale.0,
                th.scale.1
            ),
            &["learner", "thesis G_e", "our G_e", "replay updates per run"],
        );
        let thesis: Vec<Option<f64>> = [Some(th.ts), None, None, Some(th.none)]
            .into_iter()
            .chain(th.settings.iter().map(|g| Some(*g)))
            .chain([None])
            .collect();
        for i in 0..n {
            comparison.push(vec![
                names[i].clone(),
                match (thesis[i], i) {
                    (Some(g), _) => g.to_string(),
                    (None, 1 | 2) => "figure only".into(),
                    (None, _) => "not in the thesis".into(),
                },
                sig(ge_mean[i], 4),
                sig(updates[i], 3),
            ]);
        }
        comparison.push(vec![
            "difficulty ratio rho, per episode (share of behaviour episodes that reach T; the thesis's reading)".into(),
            th.rho.to_string(),
            if hit_episodes == 0 && hits > 0 {
                "not recorded in these cells".into()
            } else {
                sig(hit_episodes as f64 / episodes_run.max(1) as f64, 3)
            },
            format!("{episodes_run} episodes"),
        ]);
        comparison.push(vec![
            "share of behaviour steps that reach T".into(),
            "not in the thesis".into(),
            sig(rho, 3),
            format!("{steps} steps"),
        ]);

        let (ts, uni, per, none) = (ge_mean[0], ge_mean[1], ge_mean[2], ge_mean[3]);
        // If no learner ever did better than a learner that never saw the
        // goal, "equivalent" and "no influence" would hold vacuously: such
        // runs support no claim, and the verdicts say NOT HELD.
        let learned = ge_mean.iter().any(|&g| g > none);
        let close = learned && (uni - per).abs() <= 0.2 * uni.abs().max(per.abs()).max(1.0);
        let claims = vec![
            Claim::new(
                "transition sequences accumulate higher secondary returns than the other replay approaches at the same number of replay updates",
                "G_e(TS) exceeds G_e(uniform) and G_e(prioritized)",
                ts > uni && ts > per,
                format!(
                    "TS {} / uniform {} / prioritized {}",
                    sig(ts, 4),
                    sig(uni, 4),
                    sig(per, 4)
                ),
            ),
            Claim::new(
                "uniform and prioritized replay are nearly equivalent",
                "some learner beats no replay, and their G_e differ by at most 20 % of the larger",
                close,
                format!("uniform {} / prioritized {}", sig(uni, 4), sig(per, 4)),
            ),
            Claim::new(
                "every replay approach beats Q-learning without replay",
                "G_e of TS, uniform and prioritized each exceed G_e without replay",
                ts > none && uni > none && per > none,
                format!("none {}", sig(none, 4)),
            ),
            Claim::new(
                "performance is most sensitive to m_t: larger m_t, higher returns",
                "G_e(mt = 10) < G_e(mt = 100) < G_e(mt = 1000)",
                ge_mean[6] < ge_mean[7] && ge_mean[7] < ts,
                format!(
                    "mt 10 / 100 / 1000: {} / {} / {}",
                    sig(ge_mean[6], 4),
                    sig(ge_mean[7], 4),
                    sig(ts, 4)
                ),
            ),
            Claim::new(
                "n_v has no noticeable influence",
                "some learner beats no replay, and G_e for nv = 10, 50, 100 lie within 15 % of each other",
                learned && {
                    let v = [ge_mean[8], ts, ge_mean[9]];
                    let (lo, hi) = v
                        .iter()
                        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
                            (a.min(x), b.max(x))
                        });
                    hi - lo <= 0.15 * hi.abs().max(1.0)
                },
                format!(
                    "nv 10 / 50 / 100: {} / {} / {}",
                    sig(ge_mean[8], 4),
                    sig(ts, 4),
                    sig(ge_mean[9], 4)
                ),
            ),
        ];

        let episodes_axis: Vec<f64> = (1..=evals)
            .map(|e| (e * worlds::eval_every(&cfg) as usize) as f64)
            .collect();
        let mut columns: Vec<(String, Vec<f64>)> = vec![("episode".into(), episodes_axis.clone())];
        for i in 0..n {
            columns.push((names[i].replace(' ', "_"), curve[i].clone()));
        }
        let cols: Vec<(&str, &[f64])> = columns
            .iter()
            .map(|(a, b)| (a.as_str(), b.as_slice()))
            .collect();
        let files = Table::from_columns(&cols)
            .map_err(report_err)?
            .write(out_dir, "secondary_returns")
            .map(|f| f.to_vec())?;
        let series: Vec<Series> = (0..4)
            .map(|i| Series {
                label: names[i].clone(),
                points: episodes_axis
                    .iter()
                    .copied()
                    .zip(curve[i].iter().copied())
                    .collect(),
                style: Style::Line,
                colour: Colour::Palette(i),
            })
            .collect();
        let figures = vec![FigureRef {
            file: self.figure.into(),
            caption: format!(
                "secondary task's g_k per episode, mean over {runs} runs, at equal replay budgets"
            ),
        }];
        figure::write_svg(
            &out_dir.join(&figures[0].file),
            &[LinePlot {
                title: format!("{}: secondary returns", self.id),
                x_label: "episode".into(),
                y_label: "average secondary return g_k".into(),
                log_x: false,
                y_from_zero: false,
                legend: Legend::LowerRight,
                series,
            }],
            (720, 460),
        )?;
        let computed = format!(
            "The ch. 4 {} (docs/thesis-map.md), primary task B learned by Q-learning with an \
             eps-greedy behaviour (eps {}), alpha {}, gamma {}; the secondary task T learned off policy from \
             the same transitions by Q-learning plus replay. All learners of a run see one behaviour stream; at \
             each episode end the default transition-sequence learner (mb = mt = {}, nv = {}, tau 1) replays its \
             libraries in full (Alg. 5) and uniform and prioritized replay (exponent 1, buffers of {}) get exactly \
             as many updates; the other memory settings replay in full, and one more learner replays the \
             default libraries last transition first (not the thesis's order). Episodes end at B or after {} steps. \
             rho is the share of behaviour episodes that reach T (the thesis's \"executed behavior policies\"); \
             the share of steps is shown too. Where ours differs from the thesis's, secondary rewards are \
             correspondingly rarer or more frequent than in the thesis.",
            match self.world {
                World::Navigation => "navigation world",
                World::MountainCar => "mountain car variant",
            },
            cfg.epsilon,
            cfg.learner.alpha,
            cfg.learner.gamma,
            DEFAULT_MEMORY.m_b,
            DEFAULT_MEMORY.n_v,
            worlds::buffer_capacity(&cfg),
            cfg.max_steps
        );
        Ok(ReportSection {
            id: self.id().into(),
            title: self.title().into(),
            computed,
            runs: format!(
                "{runs} runs x {episodes} episodes (thesis: {} x {})",
                th.scale.0, th.scale.1
            ),
            comparison,
            tables: vec![],
            claims,
            figures,
            files,
        })
    }
}
