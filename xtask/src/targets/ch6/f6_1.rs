//! F6.1: complexity, diversity and population of Algorithm 8 without
//! extinction, and complexity with periodic selective extinction, on the
//! primes and OneMax problems (thesis Fig. 6.1 (a)-(d), 30 runs), plus what
//! the counts representation reaches without extinction where the thesis's
//! per-agent loop had to stop.

use std::path::Path;

use agents::stats::{linear_fit, mean};
use evolve::{Evolution, EvolveConfig, Extinction, StopReason};
use rl_core::seed::Seed;
use serde::{Deserialize, Serialize};

use super::series::{Problem, RunSeries, mean_curve};
use crate::Error;
use crate::reproduce::figure::{Colour, Legend, LinePlot, Series, write_figure};
use crate::reproduce::format::{sci, sig};
use crate::reproduce::table::Table;
use crate::reproduce::{Claim, FigureRef, MdTable, Mode, ReportSection};
use crate::targets::common::{Done, Experiment, RunCell, by_mode, runs_at, write_series};

/// The largest population a per-agent loop holds on a desktop (our reading
/// of where the thesis's runs without extinction had to stop): 10^8 agents.
pub const PER_AGENT_BOUND: f64 = 1e8;

/// The thesis's reading of Fig. 6.1 (a), (b): "only a complexity of up to 5
/// could be achieved" without extinction.
pub const THESIS_MAX_WITHOUT_EXTINCTION: f64 = 5.0;

fn runs(mode: Mode) -> u32 {
    by_mode(mode, 4, 30)
}

/// The F6.1 target.
#[derive(Debug, Clone, Copy, Default)]
pub struct SelfReplication;

/// A grid point: the problem, with or without extinction.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Point {
    /// The problem.
    pub problem: Problem,
    /// Periodic selective extinction above 10^6 agents.
    pub extinction: bool,
}

/// One cell: one run at one point.
pub type Cell = RunCell<EvolveConfig, Point>;

impl Experiment for SelfReplication {
    type Cell = Cell;
    type Output = RunSeries;
    type RunError = evolve::EvolveError;

    fn id(&self) -> &'static str {
        "F6.1"
    }

    fn title(&self) -> &'static str {
        "self-replication (Alg. 8): complexity, diversity and population, without and with extinction"
    }

    fn grid(&self, mode: Mode) -> Vec<(String, Cell)> {
        let n = runs(mode);
        let mut cells = Vec::new();
        for problem in Problem::ALL {
            for extinction in [false, true] {
                let point = Point {
                    problem,
                    extinction,
                };
                let prefix = format!(
                    "{}_{}",
                    problem.key(),
                    if extinction { "ext" } else { "noext" }
                );
                cells.extend(runs_at(prefix, n, point, move |_| {
                    let c = EvolveConfig::thesis();
                    if extinction {
                        c.with_extinction(Extinction::THESIS)
                    } else {
                        c
                    }
                }));
            }
        }
        cells
    }

    fn run(&self, cell: &Cell, seed: Seed) -> Result<RunSeries, evolve::EvolveError> {
        let rule = cell.point.problem.rule()?;
        let out = Evolution::new(&*rule, &cell.config, seed)?.run()?;
        Ok(RunSeries::of(&out))
    }

    fn section(&self, mode: Mode, done: &[Done<Self>], dir: &Path) -> Result<ReportSection, Error> {
        let n = runs(mode);
        let f = Findings::collect(done);
        Ok(ReportSection {
            id: self.id().into(),
            title: self.title().into(),
            computed: COMPUTED.into(),
            runs: format!(
                "{n} runs per problem and setting, Gmax = 500 (thesis: 30 runs); runs whose population died out are left out of the means ({} of {n} for the primes without extinction, {} of {n} with)",
                f.died[0][0], f.died[0][1]
            ),
            comparison: f.comparison(),
            tables: vec![],
            claims: f.claims(),
            figures: vec![f.figure(dir)?, f.beyond_figure(dir)?],
            files: f.series(self.id(), dir)?,
        })
    }
}

const COMPUTED: &str = "Algorithm 8 with the thesis's hyperparameters (N = 100, Gmax = 500, Pm = 0.2, Na = 100, L = 4; agents initialised as single random elements of E, E = {1..100} for the primes, {0, 1} for OneMax) on the counts representation of `crates/evolve` (classes of identical (genotype, lifetime), binomial draws of mutated offspring; exact up to 2^63 - 1 agents). Complexity is genotype length; the 'max complexity' is that of the longest genotype that satisfies the rule; diversity is the number of distinct genotypes (the Shannon entropy is in the series files). Without extinction a run goes on until the next generation could not be counted exactly in u64 (about 9 x 10^18 agents), far beyond what the thesis's loop over all agents could hold; we read the thesis's 'only up to 5' at the first generation whose population exceeds 10^8 agents (our assumption for a per-agent loop on a desktop). With extinction, whenever the population exceeds 10^6 only the 10^5 most complex agents are kept (ties at the boundary length drawn uniformly at random; the thesis does not say how many are kept). A primes run whose initial 100 agents hold no [2] (probability 0.99^100 = 0.37) dies out in generation 1: no agent replicates.";

/// A series of a run.
type Pick = fn(&RunSeries) -> &[f64];

/// Index of a problem, of a setting.
fn pi(p: Problem) -> usize {
    match p {
        Problem::Primes => 0,
        Problem::OneMax => 1,
    }
}

/// What the runs found: `[problem][extinction]` -> surviving runs.
struct Findings {
    runs: [[Vec<RunSeries>; 2]; 2],
    died: [[usize; 2]; 2],
}

impl Findings {
    fn collect(done: &[Done<SelfReplication>]) -> Self {
        let mut runs: [[Vec<RunSeries>; 2]; 2] = Default::default();
        let mut died = [[0usize; 2]; 2];
        for (c, o) in done {
            let (i, j) = (pi(c.point.problem), usize::from(c.point.extinction));
            if o.died_out() {
                died[i][j] += 1;
            } else {
                runs[i][j].push(o.clone());
            }
        }
        Findings { runs, died }
    }

    fn curve(&self, i: usize, j: usize, pick: fn(&RunSeries) -> &[f64]) -> Vec<(f64, f64)> {
        let r: Vec<&[f64]> = self.runs[i][j].iter().map(pick).collect();
        mean_curve(&r)
    }

    /// Mean over surviving runs without extinction of `pick` at the first
    /// generation above `bound` agents.
    fn at_bound(&self, i: usize, bound: f64, pick: fn(&RunSeries) -> &[f64]) -> f64 {
        mean(
            self.runs[i][0]
                .iter()
                .filter_map(|r| r.first_above(bound).map(|g| pick(r)[g])),
        )
    }

    /// Mean of the last value of `pick` over surviving runs without
    /// extinction (where the exact counts stopped).
    fn at_end(&self, i: usize, pick: fn(&RunSeries) -> &[f64]) -> f64 {
        mean(
            self.runs[i][0]
                .iter()
                .filter_map(|r| pick(r).last().copied()),
        )
    }

    /// Growth factor per generation of the population without extinction
    /// (log-linear fit from generation 10 to the end) and its R^2.
    fn growth(&self, i: usize) -> (f64, f64) {
        let pts: Vec<(f64, f64)> = self
            .curve(i, 0, |r| &r.population)
            .into_iter()
            .filter(|&(g, p)| g >= 10.0 && p > 0.0)
            .map(|(g, p)| (g, p.log10()))
            .collect();
        let fit = linear_fit(&pts);
        (10f64.powf(fit.slope), fit.r_squared)
    }

    /// Linear fit of the mean max complexity with extinction over all
    /// generations up to the first mean at the problem's ceiling.
    fn steady(&self, i: usize) -> (f64, f64, f64) {
        let c = self.curve(i, 1, |r| &r.max_complexity);
        let ceiling = if i == 0 { 25.0 } else { f64::INFINITY };
        let pts: Vec<(f64, f64)> = c
            .iter()
            .copied()
            .take_while(|&(_, y)| y < ceiling - 0.5)
            .collect();
        let fit = linear_fit(&pts);
        (fit.slope, fit.r_squared, c.last().map_or(0.0, |p| p.1))
    }

    fn stops(&self, i: usize) -> String {
        let count = |s: StopReason| self.runs[i][0].iter().filter(|r| r.stop == s).count();
        format!(
            "{} at the count limit, {} at Gmax",
            count(StopReason::CountLimit),
            count(StopReason::Generations)
        )
    }

    fn comparison(&self) -> MdTable {
        let mut t = MdTable::new(
            "Fig. 6.1, the thesis's reading beside ours (means over the surviving runs).",
            &["quantity", "thesis", "ours: primes", "ours: OneMax"],
        );
        let both = |f: &dyn Fn(usize) -> String| vec![f(0), f(1)];
        let mut row = |q: &str, thesis: &str, v: Vec<String>| {
            let mut r = vec![q.to_string(), thesis.to_string()];
            r.extend(v);
            t.push(r);
        };
        row(
            "(a, b) max complexity without extinction, at the first generation above 10^8 agents",
            "up to about 5",
            both(&|i| sig(self.at_bound(i, PER_AGENT_BOUND, |r| &r.max_complexity), 3)),
        );
        row(
            "(a) mean complexity there",
            "rises slowly (axis up to about 3)",
            both(&|i| sig(self.at_bound(i, PER_AGENT_BOUND, |r| &r.mean_complexity), 3)),
        );
        row(
            "(b) diversity there (distinct genotypes)",
            "rises",
            both(&|i| sig(self.at_bound(i, PER_AGENT_BOUND, |r| &r.distinct), 3)),
        );
        row(
            "(c) population growth per generation without extinction (log-linear fit, R^2)",
            "exponential",
            both(&|i| {
                let (g, r2) = self.growth(i);
                format!("x {} (R^2 {})", sig(g, 3), sig(r2, 3))
            }),
        );
        row(
            "(d) max complexity with extinction: slope per generation (R^2), value at the end",
            "grows at a steady rate (about 20 in the plotted range)",
            both(&|i| {
                let (s, r2, end) = self.steady(i);
                format!("{} ({}), {}", sig(s, 3), sig(r2, 3), sig(end, 3))
            }),
        );
        row(
            "beyond the thesis: max complexity without extinction at the exact limit of the counts",
            "not reachable",
            both(&|i| {
                format!(
                    "{} at {} agents, generation {} ({})",
                    sig(self.at_end(i, |r| &r.max_complexity), 3),
                    sci(self.at_end(i, |r| &r.population), 2),
                    sig(
                        mean(
                            self.runs[i][0]
                                .iter()
                                .map(|r| (r.population.len() - 1) as f64)
                        ),
                        3
                    ),
                    self.stops(i)
                )
            }),
        );
        row(
            "extinction events per run (Gmax = 500)",
            "periodic",
            both(&|i| {
                sig(
                    mean(self.runs[i][1].iter().map(|r| f64::from(r.extinctions))),
                    3,
                )
            }),
        );
        t
    }

    fn claims(&self) -> Vec<Claim> {
        let primes_max = self.at_bound(0, PER_AGENT_BOUND, |r| &r.max_complexity);
        let onemax_max = self.at_bound(1, PER_AGENT_BOUND, |r| &r.max_complexity);
        let rises = |i: usize, pick: fn(&RunSeries) -> &[f64]| {
            let c = self.curve(i, 0, pick);
            match (c.first(), c.last()) {
                (Some(a), Some(b)) => (a.1, b.1),
                _ => (0.0, 0.0),
            }
        };
        let grows: Vec<(f64, f64)> = (0..2).map(|i| rises(i, |r| &r.max_complexity)).collect();
        let diverse: Vec<(f64, f64)> = (0..2).map(|i| rises(i, |r| &r.distinct)).collect();
        let growth: Vec<(f64, f64)> = (0..2).map(|i| self.growth(i)).collect();
        let (slope, r2, end) = self.steady(1);
        let beyond: Vec<f64> = (0..2)
            .map(|i| self.at_end(i, |r| &r.max_complexity))
            .collect();
        let no_ext_best = grows[1].1;
        vec![
            Claim::new(
                "Fig. 6.1 (a), (b): complexity and diversity increase as the generations progress",
                "without extinction, for both problems, the mean max complexity and the mean number of distinct genotypes are higher at the last generation than at generation 0 (the last generation: the last one that at least half the runs reached)",
                grows.iter().all(|(a, b)| b > a) && diverse.iter().all(|(a, b)| b > a),
                format!(
                    "max complexity {} -> {} (primes), {} -> {} (OneMax); distinct {} -> {}, {} -> {}",
                    sig(grows[0].0, 3),
                    sig(grows[0].1, 3),
                    sig(grows[1].0, 3),
                    sig(grows[1].1, 3),
                    sig(diverse[0].0, 3),
                    sig(diverse[0].1, 3),
                    sig(diverse[1].0, 3),
                    sig(diverse[1].1, 3)
                ),
            ),
            Claim::new(
                "without extinction only a complexity of up to 5 could be achieved (primes)",
                "primes: the mean max complexity at the first generation above 10^8 agents lies in [3, 7]",
                (3.0..=7.0).contains(&primes_max),
                format!("{} (primes)", sig(primes_max, 3)),
            ),
            Claim::new(
                "without extinction only a complexity of up to 5 could be achieved (OneMax)",
                "OneMax: the mean max complexity at the first generation above 10^8 agents lies in [3, 7]",
                (3.0..=7.0).contains(&onemax_max),
                format!(
                    "{} (OneMax: an additive mutation extends a OneMax solution with probability 1/2, a primes solution with 1/100)",
                    sig(onemax_max, 3)
                ),
            ),
            Claim::new(
                "Fig. 6.1 (c): without extinction the population grows exponentially",
                "for both problems a log-linear fit of the mean population from generation 10 on has R^2 >= 0.99 and a growth factor > 1.2 per generation",
                growth.iter().all(|&(g, r2)| g > 1.2 && r2 >= 0.99),
                format!(
                    "x {} per generation (R^2 {}) for the primes, x {} (R^2 {}) for OneMax",
                    sig(growth[0].0, 3),
                    sig(growth[0].1, 4),
                    sig(growth[1].0, 3),
                    sig(growth[1].1, 4)
                ),
            ),
            Claim::new(
                "Fig. 6.1 (d): with periodic extinction more complex solutions are discovered at a steady rate",
                "OneMax with extinction: a linear fit of the mean max complexity against the generation has R^2 >= 0.95 and a positive slope, and ends above the best complexity reached without extinction",
                r2 >= 0.95 && slope > 0.0 && end > no_ext_best,
                format!(
                    "slope {} per generation, R^2 {}, {} at generation 500 (without extinction: {})",
                    sig(slope, 3),
                    sig(r2, 4),
                    sig(end, 3),
                    sig(no_ext_best, 3)
                ),
            ),
            Claim::new(
                "beyond the thesis: exact counts carry the run without extinction past complexity 5",
                "for both problems the mean max complexity where the exact counts stop exceeds 5",
                beyond.iter().all(|&b| b > THESIS_MAX_WITHOUT_EXTINCTION),
                format!(
                    "{} (primes), {} (OneMax)",
                    sig(beyond[0], 3),
                    sig(beyond[1], 3)
                ),
            ),
        ]
    }

    fn figure(&self, dir: &Path) -> Result<FigureRef, Error> {
        let lines = |pick: fn(&RunSeries) -> &[f64], j: usize, log: bool| {
            Problem::ALL
                .iter()
                .map(|&p| {
                    let c = self.curve(pi(p), j, pick);
                    let pts = c
                        .into_iter()
                        .map(|(g, y)| (g, if log { y.max(1.0).log10() } else { y }));
                    Series::line(p.label(), pts, Colour::Palette(pi(p)))
                })
                .collect::<Vec<_>>()
        };
        let panels = [
            LinePlot::new(
                "(a) no extinction",
                "generation",
                "average population complexity",
                lines(|r| &r.mean_complexity, 0, false),
            )
            .starting_at_zero()
            .legend_at(Legend::UpperLeft),
            LinePlot::new(
                "(b) no extinction",
                "generation",
                "diversity (distinct genotypes)",
                lines(|r| &r.distinct, 0, false),
            )
            .starting_at_zero()
            .legend_at(Legend::UpperLeft),
            LinePlot::new(
                "(c) no extinction",
                "generation",
                "log10 population",
                lines(|r| &r.population, 0, true),
            )
            .starting_at_zero()
            .legend_at(Legend::UpperLeft),
            LinePlot::new(
                "(d) extinction above 10^6",
                "generation",
                "most complex agent",
                lines(|r| &r.max_complexity, 1, false),
            )
            .starting_at_zero()
            .legend_at(Legend::UpperLeft),
        ];
        write_figure(
            dir,
            "fig6_1.svg",
            "Fig. 6.1 (means over the surviving runs). Thesis: (a), (b) complexity and diversity increase, only complexity up to about 5 without extinction; (c) the population grows exponentially; (d) with extinction complexity grows at a steady rate. Ours: runs without extinction go on to ~10^19 agents (panel c), far past the thesis's tractable range",
            &panels,
            (460, 360),
        )
    }

    fn beyond_figure(&self, dir: &Path) -> Result<FigureRef, Error> {
        let series: Vec<Series> = Problem::ALL
            .iter()
            .map(|&p| {
                let i = pi(p);
                let pop = self.curve(i, 0, |r| &r.population);
                let max = self.curve(i, 0, |r| &r.max_complexity);
                let pts = pop
                    .iter()
                    .zip(&max)
                    .map(|(a, b)| (a.1.max(1.0).log10(), b.1));
                Series::line(p.label(), pts, Colour::Palette(i))
            })
            .chain(std::iter::once(Series::markers(
                "thesis: up to about 5 (per-agent loop)",
                [(8.0, THESIS_MAX_WITHOUT_EXTINCTION)],
                Colour::Black,
            )))
            .collect();
        let plot = LinePlot::new(
            "no extinction, exact counts",
            "log10 population",
            "most complex agent",
            series,
        )
        .starting_at_zero()
        .legend_at(Legend::UpperLeft);
        write_figure(
            dir,
            "fig6_1_beyond.svg",
            "beyond the thesis: the most complex agent against the population size without extinction (means over the surviving runs), up to the exact limit of u64 counts",
            &[plot],
            (640, 420),
        )
    }

    fn series(&self, target: &str, dir: &Path) -> Result<Vec<String>, Error> {
        let mut files = Vec::new();
        for p in Problem::ALL {
            for j in 0..2 {
                let i = pi(p);
                let picks: [(&str, Pick); 5] = [
                    ("mean_complexity", |r| &r.mean_complexity),
                    ("max_complexity", |r| &r.max_complexity),
                    ("population", |r| &r.population),
                    ("distinct", |r| &r.distinct),
                    ("entropy_bits", |r| &r.entropy),
                ];
                let curves: Vec<Vec<(f64, f64)>> =
                    picks.iter().map(|(_, f)| self.curve(i, j, *f)).collect();
                let len = curves.iter().map(Vec::len).min().unwrap_or(0);
                let mut columns = vec![(
                    "generation".to_string(),
                    (0..len).map(|g| g as f64).collect::<Vec<f64>>(),
                )];
                for ((name, _), c) in picks.iter().zip(&curves) {
                    columns.push((name.to_string(), c[..len].iter().map(|p| p.1).collect()));
                }
                let name = format!("{}_{}", p.key(), if j == 1 { "ext" } else { "noext" });
                files.extend(write_series(
                    target,
                    dir,
                    &name,
                    Table::from_named_columns(&columns),
                )?);
            }
        }
        Ok(files)
    }
}
