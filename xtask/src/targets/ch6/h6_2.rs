//! H6.2: the primes headline of section 6.2: generations and wall time
//! until the complete sequence of the 25 primes <= 100 first appears, with
//! periodic selective extinction (thesis: "in the order of a minute" on an
//! ordinary desktop computer).
//!
//! Like F4.8 this target *measures wall time*: run it alone
//! (`--only H6.2 --jobs 1`) for clean times; a cell's time is cached like
//! any other output.

use std::path::Path;
use std::time::Instant;

use agents::stats::{mean, quantile};
use evolve::{Evolution, EvolveConfig, Extinction, Primes, StopReason};
use rl_core::seed::Seed;
use serde::{Deserialize, Serialize};

use crate::Error;
use crate::reproduce::figure::{Colour, Legend, LinePlot, Series, write_figure};
use crate::reproduce::format::sig;
use crate::reproduce::table::Table;
use crate::reproduce::{Claim, MdTable, Mode, ReportSection};
use crate::targets::common::{Done, Experiment, RunCell, by_mode, runs_at, write_series};

/// The thesis's time to the complete sequence, seconds ("in the order of a
/// minute").
pub const THESIS_SECONDS: f64 = 60.0;

fn runs(mode: Mode) -> u32 {
    by_mode(mode, 10, 30)
}

/// The H6.2 target.
#[derive(Debug, Clone, Copy, Default)]
pub struct PrimesHeadline;

/// One cell: one run.
pub type Cell = RunCell<EvolveConfig>;

/// What a run measured.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Output {
    /// Why it ended.
    pub stop: StopReason,
    /// The generation at which all 25 primes first appeared.
    pub completed_at: Option<u32>,
    /// Generations run.
    pub generations: u32,
    /// Extinction events.
    pub extinctions: u32,
    /// The longest viable genotype reached.
    pub best: u32,
    /// Wall time of the whole run, milliseconds (machine-dependent).
    pub wall_ms: f64,
}

impl Experiment for PrimesHeadline {
    type Cell = Cell;
    type Output = Output;
    type RunError = evolve::EvolveError;

    fn id(&self) -> &'static str {
        "H6.2"
    }

    fn title(&self) -> &'static str {
        "primes headline: generations and wall time to the 25 primes <= 100, with extinction"
    }

    /// Wall times: not a function of the seed (the generations are).
    fn seeded(&self) -> bool {
        false
    }

    fn grid(&self, mode: Mode) -> Vec<(String, Cell)> {
        runs_at("", runs(mode), (), |_| {
            EvolveConfig {
                stop_when_complete: true,
                ..EvolveConfig::thesis()
            }
            .with_extinction(Extinction::THESIS)
        })
        .collect()
    }

    fn run(&self, cell: &Cell, seed: Seed) -> Result<Output, evolve::EvolveError> {
        let rule = Primes::new(100)?;
        let start = Instant::now();
        let out = Evolution::new(&rule, &cell.config, seed)?.run()?;
        let wall_ms = start.elapsed().as_secs_f64() * 1e3;
        Ok(Output {
            stop: out.stop,
            completed_at: out.completed_at,
            generations: out.history.len() as u32,
            extinctions: out.extinctions,
            best: out.best_viable_complexity() as u32,
            wall_ms,
        })
    }

    fn section(&self, mode: Mode, done: &[Done<Self>], dir: &Path) -> Result<ReportSection, Error> {
        let n = runs(mode);
        let outs: Vec<&Output> = done.iter().map(|(_, o)| o).collect();
        let died: Vec<&&Output> = outs
            .iter()
            .filter(|o| o.stop == StopReason::DiedOut)
            .collect();
        let live: Vec<&&Output> = outs
            .iter()
            .filter(|o| o.stop != StopReason::DiedOut)
            .collect();
        let completed: Vec<&&&Output> = live.iter().filter(|o| o.completed_at.is_some()).collect();
        let gens: Vec<f64> = completed
            .iter()
            .filter_map(|o| o.completed_at.map(f64::from))
            .collect();
        let ms: Vec<f64> = completed.iter().map(|o| o.wall_ms).collect();
        let ext: Vec<f64> = completed.iter().map(|o| f64::from(o.extinctions)).collect();
        let q = |v: &[f64], p: f64| quantile(v, p).unwrap_or(f64::NAN);
        let dist = |v: &[f64], d: usize| {
            format!(
                "median {}, quartiles {} / {}, range {} - {}",
                sig(q(v, 0.5), d),
                sig(q(v, 0.25), d),
                sig(q(v, 0.75), d),
                sig(q(v, 0.0), d),
                sig(q(v, 1.0), d)
            )
        };
        let mut comparison = MdTable::new(
            format!(
                "The primes headline (ours: {} runs whose population did not die out, of {n}).",
                live.len()
            ),
            &["quantity", "thesis", "ours"],
        );
        comparison.push(vec![
            "runs reaching all 25 primes <= 100".into(),
            "yes (one run reported)".into(),
            format!("{} of {}", completed.len(), live.len()),
        ]);
        comparison.push(vec![
            "generations to the complete sequence".into(),
            "not reported (Gmax = 500)".into(),
            dist(&gens, 3),
        ]);
        comparison.push(vec![
            "wall time to the complete sequence, ms".into(),
            "in the order of a minute (~60000) on a desktop".into(),
            dist(&ms, 3),
        ]);
        comparison.push(vec![
            "extinction events until then".into(),
            "not reported".into(),
            dist(&ext, 3),
        ]);
        comparison.push(vec![
            "runs that died out (no initial [2], or every [2] lost early)".into(),
            "not reported".into(),
            format!(
                "{} of {n}, {} of them in generation 1 (no initial [2]: expected 0.99^100 = 37 %)",
                died.len(),
                died.iter().filter(|o| o.generations <= 1).count()
            ),
        ]);
        let median_s = q(&ms, 0.5) / 1e3;
        let all_done = !live.is_empty() && completed.len() == live.len();
        let claims = vec![
            Claim::new(
                "with periodic selective extinction the complete sequence of primes is obtained",
                "every run whose population did not die out reaches all 25 primes <= 100 within Gmax = 500 generations",
                all_done,
                format!(
                    "{} of {} runs; best complexity in the others: {}",
                    completed.len(),
                    live.len(),
                    {
                        let others: Vec<String> = live
                            .iter()
                            .filter(|o| o.completed_at.is_none())
                            .map(|o| o.best.to_string())
                            .collect();
                        if others.is_empty() {
                            "none".to_string()
                        } else {
                            others.join(", ")
                        }
                    }
                ),
            ),
            Claim::new(
                "... in the order of a minute's time on an ordinary desktop computer",
                "the median wall time to the complete sequence is at most 60 s",
                median_s.is_finite() && median_s <= THESIS_SECONDS,
                format!(
                    "median {} s ({}x faster than 60 s); mean {} ms",
                    sig(median_s, 3),
                    sig(THESIS_SECONDS / median_s, 3),
                    sig(mean(ms.iter().copied()), 3)
                ),
            ),
        ];
        let mut sorted = gens.clone();
        sorted.sort_by(f64::total_cmp);
        let cdf: Vec<(f64, f64)> = sorted
            .iter()
            .enumerate()
            .map(|(k, &g)| (g, (k + 1) as f64 / live.len().max(1) as f64))
            .collect();
        let figure = write_figure(
            dir,
            "primes_headline.svg",
            "fraction of the runs that did not die out with all 25 primes by each generation, with extinction above 10^6 agents",
            &[LinePlot::new(
                "primes <= 100 with extinction",
                "generation",
                "fraction of runs complete",
                vec![Series::line("ours", cdf, Colour::Palette(0))],
            )
            .starting_at_zero()
            .legend_at(Legend::LowerRight)],
            (640, 400),
        )?;
        let rows: Vec<Vec<f64>> = done
            .iter()
            .map(|(c, o)| {
                vec![
                    f64::from(c.run),
                    o.completed_at.map_or(-1.0, f64::from),
                    f64::from(o.generations),
                    f64::from(o.extinctions),
                    f64::from(o.best),
                    o.wall_ms,
                ]
            })
            .collect();
        let files = write_series(
            self.id(),
            dir,
            "runs",
            Table::from_rows(
                &[
                    "run",
                    "completed_at",
                    "generations",
                    "extinctions",
                    "best",
                    "wall_ms",
                ],
                rows,
            ),
        )?;
        Ok(ReportSection {
            id: self.id().into(),
            title: self.title().into(),
            computed: COMPUTED.into(),
            runs: format!("{n} runs (thesis: one reported); {} died out", died.len()),
            comparison,
            tables: vec![],
            claims,
            figures: vec![figure],
            files,
        })
    }
}

const COMPUTED: &str = "Algorithm 8 on the primes problem with the thesis's hyperparameters (N = 100, Pm = 0.2, Na = 100, L = 4, Gmax = 500) and periodic selective extinction: whenever the population exceeds 10^6 agents, the 10^5 most complex are kept (ties drawn uniformly at random). Each run stops at the first generation in which the genotype of all 25 primes <= 100 is present. A run whose 100 initial agents hold no [2] dies out in generation 1 (no agent replicates); rarely a small [2] lineage is lost to mutations in the first generations; such runs are counted apart. **The wall times are timings, not seeded results**: one thread per run on the 2-core machine that runs CI, measured with a monotonic clock around the whole run (seeding, generations, extinction events and metrics); `cargo bench -p evolve` measures the same with criterion.";
