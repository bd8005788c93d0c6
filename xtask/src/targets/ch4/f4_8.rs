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

use agents::stats::{LinearFit, linear_fit, mean, mean_sd};
use agents::{AgentConfig, AgentError, EvalSchedule};
use evobot_sim::nav_grid::NavWorldConfig;
use replay::ReplayOrder;
use rl_core::seed::Seed;
use serde::{Deserialize, Serialize};

use super::worlds::{self, DEFAULT_MEMORY, Memory};
use crate::Error;
use crate::reproduce::figure::{Colour, LinePlot, Series, write_figure, xy};
use crate::reproduce::format::sig;
use crate::reproduce::report::report_error;
use crate::reproduce::table::Table;
use crate::reproduce::{Claim, FigureRef, MdTable, Mode, Reading, ReportSection};
use crate::targets::common::{Done, Experiment, by_mode, run_id, write_series};

/// Sequence lengths m (= m_b = m_t) timed.
pub const LENGTHS: [usize; 5] = [10, 100, 500, 1000, 2000];

/// The thesis's time per episode at length 2000, seconds (read off Fig. 4.8).
const THESIS_S_AT_2000: f64 = 750.0;

/// The F4.8 target under one reading: the thesis's (episode-end replay
/// of Alg. 5 in our navigation world, against m = m_b = m_t) or the
/// author's (the published per-step replay of `Q_learn.m` in the published
/// world, against m_b + m_t as `comput_time.m` plots it).
#[derive(Debug, Clone, Copy)]
pub struct ReplayTiming(pub Reading);

/// One cell: one run at one length.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Cell {
    /// Run index.
    pub run: u32,
    /// m_b = m_t.
    pub length: usize,
    /// The world of the author's reading (`None`: the thesis's
    /// [`NavGrid::thesis`](evobot_sim::nav_grid::NavGrid::thesis), and no
    /// key in the cell's JSON, so the thesis cells keep their cache keys).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub world: Option<NavWorldConfig>,
    /// The agent: every hyperparameter of the run.
    pub agent: AgentConfig,
}

impl Cell {
    /// Run `run` at length `length` under the thesis's reading: the ch. 4
    /// learning rule, eps 0.1 on the primary task, one transition-sequence
    /// learner of the secondary task with m_b = m_t = `length` and the
    /// default n_v, no evaluation.
    fn thesis(run: u32, length: usize, episodes: u32, max_steps: u32) -> Self {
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
        Cell {
            run,
            length,
            world: None,
            agent,
        }
    }

    /// Run `run` at length `length` under the author's reading: the agent
    /// of F4.4-author with one published transition-sequence learner
    /// (`act_mem` = `targ_pol_mem` = `length`), in the published world.
    fn author(run: u32, length: usize, episodes: u32) -> Self {
        let (_, mut agent) = super::author::author_config(Mode::Full);
        agent.episodes = episodes;
        agent.eval.schedule = EvalSchedule::At(vec![]);
        agent.replay = vec![agents::ReplayLearnerConfig::at_episode_end(
            "transition sequences",
            agents::ReplayConfig::StepSequences(replay::StepSequenceParams {
                m_b: length,
                m_t: length,
                ..replay::StepSequenceParams::published()
            }),
            agents::BudgetRule::Updates(0),
        )];
        Cell {
            run,
            length,
            world: Some(NavWorldConfig::author()),
            agent,
        }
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
    let episodes = c.agent.episodes;
    match &c.world {
        None => worlds::with_navigation_run(&c.agent, seed, |run| time_episodes(run, episodes)),
        Some(w) => {
            worlds::with_navigation_world_run(w, &c.agent, seed, |run| time_episodes(run, episodes))
        }
    }
}

/// Runs `episodes` episodes of `run`, timing each whole episode.
fn time_episodes<E, F, P, T, I, K>(
    mut run: agents::secondary::SecondaryRun<'_, E, F, P, T, I, K>,
    episodes: u32,
) -> Result<Timing, AgentError>
where
    E: rl_core::env::Environment + Clone,
    F: rl_core::features::FeatureMap<E::State>,
    P: rl_core::task::Task<E::State>,
    T: rl_core::task::Task<E::State>,
    I: Fn(&E::State) -> K,
    K: Clone + Eq + std::hash::Hash + 'static,
{
    let (mut total_s, mut updates, mut steps) = (0.0, 0u64, 0u64);
    for _ in 0..episodes {
        let start = Instant::now();
        let report = run.episode()?;
        total_s += start.elapsed().as_secs_f64();
        updates += report.replay_updates.iter().sum::<usize>() as u64;
        steps += report.steps;
    }
    let n = f64::from(episodes.max(1));
    Ok(Timing {
        mean_s: total_s / n,
        updates: updates as f64 / n,
        steps: steps as f64 / n,
    })
}

/// The published timing's lengths: `(act_mem, targ_pol_mem)` = (m, m) for
/// these m, plotted against m_b + m_t (`comput_time.m`, lines 5-20).
pub const AUTHOR_LENGTHS: [usize; 4] = [10, 100, 500, 1000];

/// What the report of one reading says: its lengths, its x axis and its
/// wording.
struct Spec {
    id: &'static str,
    title: &'static str,
    lengths: &'static [usize],
    /// x = `per_m` m: 1 (m), or 2 (m_b + m_t).
    per_m: f64,
    /// The comparison's first column.
    x_header: &'static str,
    /// x in the fit's formula.
    x_in_fit: &'static str,
    /// The caption after "(... one thread)".
    caption_tail: &'static str,
    linear_claim: &'static str,
    cost_claim: &'static str,
    cost_criterion: &'static str,
    /// x at 2000 in the cost claim's evidence.
    at_2000: &'static str,
    /// Appended to the runs line.
    runs_tail: &'static str,
    /// Whether the section writes the figure and the series.
    files: bool,
}

const THESIS_SPEC: Spec = Spec {
    id: "F4.8",
    title: "computation time per episode against the transition-sequence length (Fig. 4.8)",
    lengths: &LENGTHS,
    per_m: 1.0,
    x_header: "sequence length m",
    x_in_fit: "m",
    caption_tail: ", replay updates per episode. Thesis: Fig. 4.8 only, up to about 750 s per episode at length 2000 on an Intel i7 at 2.7 GHz.",
    linear_claim: "the computation time per episode grows linearly with the sequence length",
    cost_claim: "replaying sequences of length 2000 costs up to about 750 s per episode (i7, 2.7 GHz)",
    cost_criterion: "ours is at most the thesis's time (a different machine and implementation: the ratio is what is reported)",
    at_2000: "m = 2000",
    runs_tail: " (thesis: 30 runs)",
    files: true,
};

const AUTHOR_SPEC: Spec = Spec {
    id: "F4.8-author",
    title: "F4.8 under the author's reading: time per episode of the published per-step replay against m_b + m_t",
    lengths: &AUTHOR_LENGTHS,
    per_m: 2.0,
    x_header: "m_b + m_t",
    x_in_fit: "(m_b + m_t)",
    caption_tail: " of the published per-step replay, against m_b + m_t as comput_time.m plots it. Thesis: Fig. 4.8, up to about 750 s per episode at 2000.",
    linear_claim: "the computation time per episode grows linearly with the sequence length (author's reading: m_b + m_t, replay at every step)",
    cost_claim: "replaying sequences of length 2000 costs up to about 750 s per episode (i7, 2.7 GHz; author's reading)",
    cost_criterion: "ours is at most the thesis's time",
    at_2000: "m_b + m_t = 2000",
    runs_tail: "",
    files: false,
};

impl ReplayTiming {
    fn spec(&self) -> &'static Spec {
        match self.0 {
            Reading::Thesis => &THESIS_SPEC,
            Reading::Author => &AUTHOR_SPEC,
        }
    }
}

/// (runs, episodes) per length.
fn config(mode: Mode) -> (u32, u32) {
    by_mode(mode, (3, 100), (30, 300))
}

impl Experiment for ReplayTiming {
    type Cell = Cell;
    type Output = Timing;
    type RunError = AgentError;

    fn id(&self) -> &'static str {
        self.spec().id
    }

    fn title(&self) -> &'static str {
        self.spec().title
    }

    fn reading(&self) -> Option<Reading> {
        Some(self.0)
    }

    /// Wall times: not a function of the seed.
    fn seeded(&self) -> bool {
        false
    }

    fn grid(&self, mode: Mode) -> Vec<(String, Cell)> {
        let (runs, episodes) = config(mode);
        let reading = self.0;
        self.spec()
            .lengths
            .iter()
            .flat_map(|&length| {
                (0..runs).map(move |r| {
                    let id = run_id(&format!("m={length}"), r);
                    let cell = match reading {
                        Reading::Thesis => Cell::thesis(r, length, episodes, 1000),
                        Reading::Author => Cell::author(r, length, episodes),
                    };
                    (id, cell)
                })
            })
            .collect()
    }

    fn run(&self, cell: &Cell, seed: Seed) -> Result<Timing, AgentError> {
        run(cell, seed)
    }

    fn section(&self, mode: Mode, done: &[Done<Self>], dir: &Path) -> Result<ReportSection, Error> {
        let spec = self.spec();
        let (runs, episodes) = config(mode);
        let rows = spec
            .lengths
            .iter()
            .map(|&length| Row::of(length, spec.per_m, done))
            .collect::<Result<Vec<_>, String>>()
            .map_err(report_error(self.id()))?;
        let points: Vec<(f64, f64)> = rows.iter().map(|r| (r.x, r.mean_s)).collect();
        let fit = linear_fit(&points);
        let (figures, files) = if spec.files {
            (
                vec![write_timing_figure(&rows, &fit, runs, dir)?],
                write_timing_series(self.id(), &rows, dir)?,
            )
        } else {
            (vec![], vec![])
        };
        Ok(ReportSection {
            id: self.id().into(),
            title: self.title().into(),
            computed: match self.0 {
                Reading::Thesis => COMPUTED.into(),
                Reading::Author => AUTHOR_COMPUTED.into(),
            },
            runs: format!(
                "{runs} runs x {episodes} episodes per length{}",
                spec.runs_tail
            ),
            comparison: comparison(spec, &rows, &fit, runs, episodes),
            tables: vec![],
            claims: claims(spec, &rows, &fit),
            figures,
            files,
        })
    }
}

/// The timings of one sequence length, over its runs.
struct Row {
    /// The x coordinate of the length m: m, or m_b + m_t.
    x: f64,
    /// Mean and standard deviation of the time per episode, seconds.
    mean_s: f64,
    sd_s: f64,
    /// Mean replay updates per episode.
    updates: f64,
    /// Runs.
    runs: usize,
    /// Mean behaviour steps per episode.
    steps: f64,
}

impl Row {
    /// The cells of `done` at `length`, at x = `per_m` `length`.
    fn of(length: usize, per_m: f64, done: &[Done<ReplayTiming>]) -> Result<Self, String> {
        let timings: Vec<&Timing> = done
            .iter()
            .filter(|(c, _)| c.length == length)
            .map(|(_, t)| t)
            .collect();
        if timings.is_empty() {
            return Err(format!("no cells for m = {length}"));
        }
        let times: Vec<f64> = timings.iter().map(|t| t.mean_s).collect();
        let (mean_s, sd_s) = mean_sd(&times);
        Ok(Row {
            x: per_m * length as f64,
            mean_s,
            sd_s,
            updates: mean(timings.iter().map(|t| t.updates)),
            runs: timings.len(),
            steps: mean(timings.iter().map(|t| t.steps)),
        })
    }
}

/// Time, replay updates and steps per episode for each length, and the
/// least-squares line through the times.
fn comparison(spec: &Spec, rows: &[Row], fit: &LinearFit, runs: u32, episodes: u32) -> MdTable {
    let mut comparison = MdTable::new(
        format!(
            "Wall time per episode (mean +- sd over {runs} runs of {episodes} episodes each; one thread){}",
            spec.caption_tail
        ),
        &[
            spec.x_header,
            "time per episode",
            "replay updates per episode",
            "behaviour steps per episode",
            "runs",
        ],
    );
    for r in rows {
        comparison.push(vec![
            format!("{}", r.x),
            format!(
                "{} ms +- {} ms",
                sig(r.mean_s * 1e3, 3),
                sig(r.sd_s * 1e3, 2)
            ),
            sig(r.updates, 3),
            sig(r.steps, 3),
            r.runs.to_string(),
        ]);
    }
    comparison.push(vec![
        "linear fit".into(),
        format!(
            "{} ms + {} us x {}, R^2 = {}",
            sig(fit.intercept * 1e3, 3),
            sig(fit.slope * 1e6, 3),
            spec.x_in_fit,
            sig(fit.r_squared, 4)
        ),
        String::new(),
        String::new(),
        String::new(),
    ]);
    comparison
}

/// Linear growth, and at most the thesis's time at length 2000.
fn claims(spec: &Spec, rows: &[Row], fit: &LinearFit) -> Vec<Claim> {
    let at_2000 = rows.last().map_or(f64::NAN, |r| r.mean_s);
    vec![
        Claim::new(
            spec.linear_claim,
            "a straight line through the mean times has R^2 >= 0.95",
            fit.r_squared >= 0.95,
            format!("R^2 = {}", sig(fit.r_squared, 4)),
        ),
        Claim::new(
            spec.cost_claim,
            spec.cost_criterion,
            at_2000 <= THESIS_S_AT_2000,
            format!(
                "{} ms per episode at {}, {} times less than {THESIS_S_AT_2000} s",
                sig(at_2000 * 1e3, 3),
                spec.at_2000,
                sig(THESIS_S_AT_2000 / at_2000, 3)
            ),
        ),
    ]
}

/// The lengths and the mean times in ms.
fn lengths_and_ms(rows: &[Row]) -> (Vec<f64>, Vec<f64>) {
    rows.iter().map(|r| (r.x, r.mean_s * 1e3)).unzip()
}

/// `time_per_episode.csv` and `.json`.
fn write_timing_series(target: &str, rows: &[Row], dir: &Path) -> Result<Vec<String>, Error> {
    let (xs, ms) = lengths_and_ms(rows);
    let sds: Vec<f64> = rows.iter().map(|r| r.sd_s * 1e3).collect();
    let ups: Vec<f64> = rows.iter().map(|r| r.updates).collect();
    let table = Table::from_columns(&[
        ("sequence_length", xs.as_slice()),
        ("ms_per_episode", ms.as_slice()),
        ("sd_ms", sds.as_slice()),
        ("replay_updates_per_episode", ups.as_slice()),
    ]);
    write_series(target, dir, "time_per_episode", table)
}

/// `fig4_8.svg`: the mean times and the least-squares line.
fn write_timing_figure(
    rows: &[Row],
    fit: &LinearFit,
    runs: u32,
    dir: &Path,
) -> Result<FigureRef, Error> {
    let (xs, ms) = lengths_and_ms(rows);
    let plot = LinePlot::new(
        "F4.8: time per episode",
        "sequence length m = m_b = m_t",
        "ms per episode",
        vec![
            Series::markers("measured", xy(&xs, &ms), Colour::Palette(0)),
            Series::line(
                "linear fit",
                xs.iter().map(|&x| (x, fit.at(x) * 1e3)),
                Colour::Palette(1),
            ),
        ],
    )
    .starting_at_zero();
    write_figure(
        dir,
        "fig4_8.svg",
        format!(
            "wall time per episode against sequence length, mean over {runs} runs, and the least-squares line"
        ),
        &[plot],
        (720, 460),
    )
}

/// What was timed, and why these are not seeded results.
const COMPUTED: &str = "The ch. 4 navigation world: eps-greedy behaviour (eps 0.1) on the primary task, the secondary task learned by Q-learning plus transition-sequence replay with m_b = m_t = m and n_v = 50, the libraries replayed in full at every episode end (Alg. 5). The wall time of each whole episode (behaviour, both online updates, Alg. 3 and 4 bookkeeping, Alg. 5 replay) is measured with a monotonic clock in one thread and averaged over the run's episodes. **These are timings, not seeded results**: they depend on the machine and its load, and were measured on the 2-core machine that runs CI. `cargo xtask bench` (benches/sequences.rs in crate replay) measures the same cost with criterion. Theta_b and Theta_t hold the transitions of the current episode only (the window is cleared at each episode end), so a sequence is never longer than the episode that made it: once m exceeds the behaviour steps per episode, a longer m adds nothing, and the time levels off. The cost per replay update is what grows linearly (the criterion benchmark, with episodes as long as m, shows it).";

/// What the author's reading timed.
const AUTHOR_COMPUTED: &str = "The published timing (comput_time.m): the navigation world and learners of F4.4-author, one published transition-sequence learner with m_b = m_t = m for m in 10, 100, 500, 1000, replayed after every step (Q_learn.m), plotted against m_b + m_t; the whole episode is timed with a monotonic clock in one thread. **Timings, not seeded results**: run alone (`--only F4.8-author --jobs 1`).";

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_readings_time_their_own_lengths_in_their_own_worlds() {
        let thesis = ReplayTiming(Reading::Thesis).grid(Mode::Quick);
        assert_eq!(thesis.len(), LENGTHS.len() * 3);
        assert_eq!(thesis[0].0, "m=10_run=0");
        let json = serde_json::to_value(&thesis[0].1).expect("json");
        assert!(json.get("world").is_none(), "thesis cells keep their keys");
        assert_eq!(thesis[0].1.agent.max_steps, 1000);

        let author = ReplayTiming(Reading::Author).grid(Mode::Quick);
        assert_eq!(author.len(), AUTHOR_LENGTHS.len() * 3);
        let last = &author[author.len() - 1].1;
        assert_eq!(last.length, 1000);
        assert_eq!(last.world, Some(NavWorldConfig::author()));
        assert!(matches!(
            last.agent.replay[0].strategy,
            agents::ReplayConfig::StepSequences(p) if p.m_b == 1000 && p.m_t == 1000
        ));
        let back: Cell =
            serde_json::from_value(serde_json::to_value(last).expect("json")).expect("parse");
        assert_eq!(&back, last);
    }

    #[test]
    fn rows_put_the_author_lengths_at_m_b_plus_m_t() {
        let t = Timing {
            mean_s: 1.0,
            updates: 2.0,
            steps: 3.0,
        };
        let done: Vec<Done<ReplayTiming>> = ReplayTiming(Reading::Author)
            .grid(Mode::Quick)
            .into_iter()
            .map(|(_, c)| (c, t.clone()))
            .collect();
        let row = Row::of(500, AUTHOR_SPEC.per_m, &done).expect("row");
        assert_eq!((row.x, row.runs), (1000.0, 3));
        assert!(Row::of(2000, AUTHOR_SPEC.per_m, &done).is_err());
    }
}
