//! F4.5: transition-sequence, uniform, prioritized and no replay applied to
//! the primary task of the navigation world, for several exploration rates
//! (thesis Fig. 4.5, section 4.4 "Application to the Primary Task"), under
//! the thesis's reading or the author's (the published primary-task
//! scripts `main_beh.m`, `Q_learn_beh.m`, `Q_learn_ER_beh.m`,
//! `Q_learn_PER_beh.m` and the figure script `beh_fig.m`).

use std::path::Path;

use rl_core::seed::Seed;

use agents::primary::PrimaryOutput;
use agents::stats::{head_mean, mean, tail_mean};
use agents::{AgentConfig, AgentError, EvalConfig, EvalSchedule, ReplayLearnerConfig};
use evobot_sim::nav_grid::NavWorldConfig;
use serde::{Deserialize, Serialize};

use super::learners::{LearnerRuns, column_name, learner_lines};
use super::worlds::{self, DEFAULT_MEMORY};
use crate::Error;
use crate::reproduce::figure::{LinePlot, write_figure};
use crate::reproduce::format::sig;
use crate::reproduce::report::report_error;
use crate::reproduce::table::Table;
use crate::reproduce::{Claim, FigureRef, MdTable, Mode, Reading, ReportSection};
use crate::targets::common::{Done, Experiment, RunCell, by_mode, runs_at, write_series};

/// The exploration rates compared. The thesis shows "different values" of
/// epsilon without listing them; these are T3.2's.
pub const EPSILONS: [f64; 3] = [0.1, 0.5, 0.9];

/// The exploration rates of the published figure: its data files end in
/// `_01`, `_05`, `_07` and (the 0.9 panel) no suffix (`beh_fig.m`, lines
/// 6-19, 36-51, 65-82, 94-108).
pub const AUTHOR_EPSILONS: [f64; 4] = [0.1, 0.5, 0.7, 0.9];

/// The per-episode count uniform and prioritized replay are topped up to
/// on the primary task (`Q_learn_ER_beh.m`, lines 109-110;
/// `Q_learn_PER_beh.m`, lines 82-85: 30000; the secondary task's scripts
/// use 19000).
pub const PRIMARY_TOP_UP: usize = 30_000;

/// Share of the evaluated episodes that counts as "early".
const EARLY: f64 = 0.1;
/// Share of the evaluated episodes that counts as "late".
const LATE: f64 = 0.25;

/// The F4.5 target under one reading.
#[derive(Debug, Clone, Copy)]
pub struct PrimaryReplay(pub Reading);

/// The world of a cell: ours (`None`, and no key in the cell's JSON, so
/// the thesis cells keep their cache keys) or the published one.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Place {
    /// The navigation world of the author's reading.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub world: Option<NavWorldConfig>,
}

/// One cell: one run at one epsilon.
pub type Cell = RunCell<AgentConfig, Place>;

fn config(mode: Mode, epsilon: f64) -> (u32, AgentConfig) {
    let (runs, episodes, trials) = by_mode(mode, (2, 100, 20), (30, 1000, 100));
    let mut cfg = AgentConfig::new(worlds::learner(), epsilon, episodes, 1000);
    cfg.eval = EvalConfig {
        trials,
        steps: 100,
        schedule: EvalSchedule::Every(1),
    };
    cfg.replay = worlds::compared_strategies(100_000);
    (runs, cfg)
}

/// The author's reading at `epsilon`: F4.4-author's agent (alpha 0.3,
/// gamma 0.9, zero initial values, every update bootstrapping,
/// `calcret.m`'s evaluation after every episode, 1000-step episodes), the
/// published strategies with the primary task's top-up, 30 runs
/// (`parameters.m`, line 7) x 1000 episodes (line 26).
fn author_config(mode: Mode, epsilon: f64) -> (u32, AgentConfig) {
    let (_, mut cfg) = super::author::author_config(mode);
    cfg.epsilon = epsilon;
    cfg.replay = ReplayLearnerConfig::published_strategies(PRIMARY_TOP_UP);
    (by_mode(mode, 2, 30), cfg)
}

impl PrimaryReplay {
    fn epsilons(&self) -> &'static [f64] {
        match self.0 {
            Reading::Thesis => &EPSILONS,
            Reading::Author => &AUTHOR_EPSILONS,
        }
    }

    fn config(&self, mode: Mode, epsilon: f64) -> (u32, AgentConfig) {
        match self.0 {
            Reading::Thesis => config(mode, epsilon),
            Reading::Author => author_config(mode, epsilon),
        }
    }

    fn place(&self) -> Place {
        Place {
            world: match self.0 {
                Reading::Thesis => None,
                Reading::Author => Some(NavWorldConfig::author()),
            },
        }
    }
}

impl Experiment for PrimaryReplay {
    type Cell = Cell;
    type Output = PrimaryOutput;
    type RunError = AgentError;

    fn id(&self) -> &'static str {
        match self.0 {
            Reading::Thesis => "F4.5",
            Reading::Author => "F4.5-author",
        }
    }

    fn title(&self) -> &'static str {
        match self.0 {
            Reading::Thesis => {
                "navigation primary task with transition-sequence, uniform, prioritized and no replay for several epsilon (Fig. 4.5)"
            }
            Reading::Author => {
                "F4.5 under the author's reading: the primary task with transition-sequence, uniform, prioritized and no replay as the published code runs them, for the published epsilons"
            }
        }
    }

    fn reading(&self) -> Option<Reading> {
        Some(self.0)
    }

    fn grid(&self, mode: Mode) -> Vec<(String, Cell)> {
        let place = self.place();
        self.epsilons()
            .iter()
            .flat_map(|&eps| {
                let (runs, cfg) = self.config(mode, eps);
                runs_at(format!("eps={eps}"), runs, place.clone(), move |_| {
                    cfg.clone()
                })
            })
            .collect()
    }

    fn run(&self, cell: &Cell, seed: Seed) -> Result<PrimaryOutput, AgentError> {
        match &cell.point.world {
            None => worlds::run_primary(&cell.config, seed),
            Some(w) => worlds::run_primary_in(w, &cell.config, seed),
        }
    }

    fn section(&self, mode: Mode, done: &[Done<Self>], dir: &Path) -> Result<ReportSection, Error> {
        let epsilons = self.epsilons();
        let (_, cfg) = self.config(mode, epsilons[0]);
        let names: Vec<String> = cfg.replay.iter().map(|l| l.name.clone()).collect();
        let summaries = epsilons
            .iter()
            .map(|&eps| Summary::of(eps, done, names.len()))
            .collect::<Result<Vec<_>, String>>()
            .map_err(report_error(self.id()))?;
        Ok(ReportSection {
            id: self.id().into(),
            title: self.title().into(),
            computed: match self.0 {
                Reading::Thesis => computed(&cfg),
                Reading::Author => author_computed(&cfg),
            },
            runs: format!(
                "{} runs x {} episodes per epsilon (thesis: 30 runs, episodes not stated)",
                summaries[0].runs, cfg.episodes
            ),
            comparison: comparison(&summaries, &names, &cfg),
            tables: vec![],
            claims: claims(&summaries, self.0),
            figures: vec![write_returns_figure(
                self.id(),
                self.0,
                &summaries,
                &names,
                dir,
            )?],
            files: write_returns_series(self.id(), &summaries, &names, dir)?,
        })
    }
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

impl Summary {
    /// The runs of `done` at `epsilon`, each with `n` agents.
    fn of(epsilon: f64, done: &[Done<PrimaryReplay>], n: usize) -> Result<Self, String> {
        let outs: Vec<&PrimaryOutput> = done
            .iter()
            .filter(|(c, _)| c.config.epsilon == epsilon)
            .map(|(_, o)| o)
            .collect();
        if outs.is_empty() {
            return Err(format!("no cells for eps {epsilon}"));
        }
        let runs = LearnerRuns {
            returns: outs.iter().map(|o| o.returns.as_slice()).collect(),
            updates: outs.iter().map(|o| o.updates.as_slice()).collect(),
        };
        if !runs.all_have(n) {
            return Err(format!("a cell at eps {epsilon} has the wrong strategies"));
        }
        let curve = runs.mean_curves(n);
        Ok(Summary {
            epsilon,
            runs: outs.len(),
            early: curve.iter().map(|c| head_mean(c, EARLY)).collect(),
            overall: curve.iter().map(|c| mean(c.iter().copied())).collect(),
            late: curve.iter().map(|c| tail_mean(c, LATE)).collect(),
            updates: runs.mean_updates(n),
            curve,
        })
    }
}

/// Early, overall and late means and replay updates per eps and strategy
/// (the thesis has no numbers).
fn comparison(summaries: &[Summary], names: &[String], cfg: &AgentConfig) -> MdTable {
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
    for s in summaries {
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
    comparison
}

/// TS helps most early at high exploration, more so the more the agent
/// explores, and is overtaken later.
fn claims(summaries: &[Summary], reading: Reading) -> Vec<Claim> {
    let said = |s: &str| match reading {
        Reading::Thesis => s.to_string(),
        Reading::Author => format!("{s} (author's reading)"),
    };
    // Advantage of transition sequences over the best of the others.
    let advantage =
        |v: &[f64]| -> f64 { v[0] - v[1..].iter().copied().fold(f64::NEG_INFINITY, f64::max) };
    let hi = summaries.last().expect("EPSILONS is not empty");
    let lo = &summaries[0];
    let adv_hi = advantage(&hi.early);
    let adv_lo = advantage(&lo.early);
    vec![
        Claim::new(
            said(
                "at the most exploratory behaviour, replaying transition sequences helps most in the early episodes",
            ),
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
            said("the benefit of transition sequences grows with exploration (rarer high rewards)"),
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
            said(
                "after the initial episodes, uniform or prioritized replay become more useful than transition sequences",
            ),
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
    ]
}

/// `primary_returns.csv` and `.json`: every eps's and strategy's mean
/// curve, over the episodes all of them reached.
fn write_returns_series(
    target: &str,
    summaries: &[Summary],
    names: &[String],
    dir: &Path,
) -> Result<Vec<String>, Error> {
    let evals = summaries
        .iter()
        .map(|s| s.curve[0].len())
        .min()
        .unwrap_or(0);
    let mut columns: Vec<(String, Vec<f64>)> =
        vec![("episode".into(), (1..=evals).map(|e| e as f64).collect())];
    for s in summaries {
        for (i, name) in names.iter().enumerate() {
            columns.push((
                format!("eps{}_{}", s.epsilon, column_name(name)),
                s.curve[i][..evals].to_vec(),
            ));
        }
    }
    write_series(
        target,
        dir,
        "primary_returns",
        Table::from_named_columns(&columns),
    )
}

/// Fig. 4.5: one panel per eps with every strategy's mean curve, as
/// `target` (F4.5 or F4.5-author) of `reading`.
fn write_returns_figure(
    target: &str,
    reading: Reading,
    summaries: &[Summary],
    names: &[String],
    dir: &Path,
) -> Result<FigureRef, Error> {
    let plots: Vec<LinePlot> = summaries
        .iter()
        .map(|s| {
            let len = s.curve.iter().map(Vec::len).max().unwrap_or(0);
            let episodes: Vec<f64> = (1..=len).map(|e| e as f64).collect();
            LinePlot::new(
                format!("{target}: primary task, eps {}", s.epsilon),
                "episode",
                "average primary return g_k",
                learner_lines(names, &s.curve, &episodes),
            )
        })
        .collect();
    let (file, caption) = match reading {
        Reading::Thesis => (
            "fig4_5.svg",
            "primary task's g_k per episode for each epsilon, mean over the runs, at equal replay budgets",
        ),
        Reading::Author => (
            "fig4_5_author.svg",
            "primary task's g_k per episode for each epsilon, mean over the runs, with the published replay budgets (per step, top-up per episode; not equal)",
        ),
    };
    write_figure(dir, file, caption, &plots, (720, 400))
}

/// The world, the agents and how they share the replay budget.
fn computed(cfg: &AgentConfig) -> String {
    format!(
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
        worlds::buffer_capacity(cfg),
        cfg.max_steps,
        EPSILONS
    )
}

/// The author's reading's world, agents and replay, for the report.
fn author_computed(cfg: &AgentConfig) -> String {
    format!(
        "Fig. 4.5 as the author's published primary-task scripts run it (docs/thesis-map.md, \"Readings\"): \
         the published navigation world of F4.4-author (30 x 30, B (28,2) within distance 1, per-coordinate \
         noise), replay applied to the primary task B, each strategy driving its own agent (eps-greedy on its \
         own values, alpha {}, gamma {}, zero initial values, every update bootstrapping from s'), the agents' \
         worlds, policies and replay drawing from identically seeded streams. Transition sequences as \
         published (Q_learn_beh.m's replay block, lines 40-74, the same as Q_learn.m's: episode prefixes that \
         reach B, replayed after every step, last transition first, from the oldest stored sequence only); \
         uniform and prioritized replay (|delta| at insertion, never updated) from buffers of 2001 with random \
         eviction, 35 tries at 0.5 per step and a top-up to {} updates per episode (Q_learn_ER_beh.m, \
         Q_learn_PER_beh.m); evaluation (eq. 3.6 as calcret.m: passable walls, rounded random starts, +100 \
         within distance 1 of B, -10 otherwise) after every episode. Episodes end at B or after {} steps. \
         The published figure's epsilons {:?} (beh_fig.m). Where the scripts are broken or silent: the \
         uniform script's importance weight reads an undefined `opt_act` (Q_learn_ER_beh.m:33) and would \
         stop MATLAB, so its updates are taken unweighted (its own commented line 42, `imp_wts=1`); the \
         replay block of Q_learn_beh.m is commented out as published (the script as published runs no \
         replay: the `none` agent); the uniform and prioritized scripts never count their steps (no \
         `cnt=cnt+1`, so no step limit) and Q_learn_beh.m counts once per step (1999): we end every agent's \
         episodes after {} steps, Q_learn.m's limit.",
        cfg.learner.alpha,
        cfg.learner.gamma,
        PRIMARY_TOP_UP,
        cfg.max_steps,
        AUTHOR_EPSILONS,
        cfg.max_steps,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn thesis_cells_have_no_world_key_and_author_cells_the_published_world() {
        let thesis = PrimaryReplay(Reading::Thesis).grid(Mode::Full);
        assert_eq!(thesis.len(), 3 * 30);
        assert_eq!(thesis[0].0, "eps=0.1_run=0");
        let json = serde_json::to_value(&thesis[0].1).expect("json");
        let keys: Vec<&String> = json.as_object().expect("object").keys().collect();
        assert_eq!(keys.len(), 2, "{keys:?}");
        assert!(json.get("world").is_none());

        let author = PrimaryReplay(Reading::Author).grid(Mode::Full);
        assert_eq!(author.len(), AUTHOR_EPSILONS.len() * 30);
        let (id, cell) = &author[author.len() - 1];
        assert_eq!(id, "eps=0.9_run=29");
        assert_eq!(cell.point.world, Some(NavWorldConfig::author()));
        assert!(cell.config.bootstrap_at_goal);
        assert_eq!(cell.config.epsilon, 0.9);
        assert_eq!(
            cell.config.replay[1].budget,
            agents::BudgetRule::TopUp(PRIMARY_TOP_UP)
        );
        let json = serde_json::to_value(cell).expect("json");
        let back: Cell = serde_json::from_value(json).expect("parse");
        assert_eq!(&back, cell);
    }
}
