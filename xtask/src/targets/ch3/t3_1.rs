//! T3.1: mean number of clusters vs seed variance and tolerance n
//! (thesis Table 3.1; eps 0.3, alpha 0.3, gamma 0.9, lambda 0.9).

use std::path::Path;

use agents::AgentError;
use agents::stats::{mean, range, std_error};
use rl_core::seed::Seed;
use serde::{Deserialize, Serialize};

use super::run::{self, RunConfig};
use crate::Error;
use crate::reproduce::figure::{Colour, Legend, LinePlot, Series, write_figure, xy};
use crate::reproduce::format::{sig, sig_list};
use crate::reproduce::table::Table;
use crate::reproduce::{Claim, FigureRef, MdTable, Mode, ReportSection};
use crate::targets::common::{Done, Experiment, RunCell, by_mode, runs_at, write_series};

/// Seed variances of Table 3.1.
pub const SEED_VARIANCES: [f64; 3] = [0.1, 1.0, 100.0];
/// Tolerances n of Table 3.1.
pub const TOLERANCES: [f64; 6] = [0.1, 0.5, 1.0, 1.1, 1.5, 2.0];
/// Table 3.1 as printed: rows are seed variances, columns tolerances.
pub const THESIS: [[f64; 6]; 3] = [
    [6.82, 6.59, 6.65, 1.93, 1.36, 1.39],
    [6.77, 6.43, 6.33, 1.47, 1.19, 1.0],
    [6.49, 6.36, 6.51, 1.63, 1.06, 1.0],
];

/// (runs, episodes) per configuration.
fn scale(mode: Mode) -> (u32, u32) {
    by_mode(mode, (4, 200), (50, 1000))
}

/// The T3.1 target.
#[derive(Debug, Clone, Copy, Default)]
pub struct ClusterCounts;

/// A point of Table 3.1's grid.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Point {
    /// Seed variance.
    pub seed_variance: f64,
    /// Tolerance n.
    pub tolerance: f64,
}

/// One cell: a run at one point of the grid.
pub type Cell = RunCell<RunConfig, Point>;

/// What a cell keeps.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Output {
    /// Clusters at the end of the run.
    pub clusters: u32,
    /// Rounded centroid of each cluster.
    pub patterns: Vec<String>,
    /// Members of each cluster.
    pub members: Vec<u64>,
    /// How often each environment feature was on.
    pub fe_frequency: Vec<f64>,
    /// Episode at which learning diverged, if it did (the count is then
    /// the count at that point).
    pub diverged_at: Option<u32>,
}

impl Experiment for ClusterCounts {
    type Cell = Cell;
    type Output = Output;
    type RunError = AgentError;

    fn id(&self) -> &'static str {
        "T3.1"
    }

    fn title(&self) -> &'static str {
        "mean number of clusters vs seed variance and tolerance n"
    }

    fn grid(&self, mode: Mode) -> Vec<(String, Cell)> {
        let (runs, episodes) = scale(mode);
        let points = SEED_VARIANCES.iter().flat_map(|&seed_variance| {
            TOLERANCES.iter().map(move |&tolerance| Point {
                seed_variance,
                tolerance,
            })
        });
        points
            .flat_map(|p| {
                let (v0, n) = (p.seed_variance, p.tolerance);
                runs_at(format!("v0={v0}_n={n}"), runs, p, move |_| {
                    RunConfig::new(n, v0, 0.3, episodes, false)
                })
            })
            .collect()
    }

    fn run(&self, cell: &Cell, seed: Seed) -> Result<Output, AgentError> {
        let out = run::run(&cell.config, seed)?;
        Ok(Output {
            clusters: out.run.clusters.last().copied().unwrap_or(0),
            patterns: out.run.patterns,
            members: out.run.members,
            fe_frequency: out.run.fe_frequency,
            diverged_at: out.run.diverged.map(|d| d.episode),
        })
    }

    fn section(&self, mode: Mode, done: &[Done<Self>], dir: &Path) -> Result<ReportSection, Error> {
        let (runs, episodes) = scale(mode);
        let counts = Counts::collect(done);
        Ok(ReportSection {
            id: self.id().into(),
            title: self.title().into(),
            computed: counts.computed(),
            runs: format!(
                "{runs} runs x {episodes} episodes per configuration, 18 configurations (thesis: 50 x 1000)"
            ),
            comparison: counts.comparison(runs, episodes),
            tables: vec![],
            claims: counts.claims(),
            figures: vec![counts.write_figure(dir)?],
            files: counts.write_series(self.id(), dir)?,
        })
    }
}

/// What the runs found, grouped by the points of Table 3.1.
struct Counts {
    /// `[seed variance][tolerance]` -> the final counts of its runs.
    by_point: Vec<Vec<Vec<f64>>>,
    /// `[seed variance][tolerance]` -> their mean.
    ours: Vec<Vec<f64>>,
    /// The kinds of place found over all runs (rounded centroids), sorted.
    patterns: Vec<String>,
    /// Per environment feature, how often it was on in each run.
    frequency: Vec<Vec<f64>>,
    /// Runs that diverged.
    diverged: usize,
    /// Runs in all.
    cells: usize,
}

impl Counts {
    fn collect(done: &[Done<ClusterCounts>]) -> Self {
        let mut by_point: Vec<Vec<Vec<f64>>> =
            vec![vec![Vec::new(); TOLERANCES.len()]; SEED_VARIANCES.len()];
        let mut patterns: Vec<String> = Vec::new();
        let mut frequency: Vec<Vec<f64>> = vec![Vec::new(); 4];
        let mut diverged = 0usize;
        for (c, o) in done {
            let i = SEED_VARIANCES
                .iter()
                .position(|&v| v == c.point.seed_variance);
            let j = TOLERANCES.iter().position(|&n| n == c.point.tolerance);
            if let (Some(i), Some(j)) = (i, j) {
                by_point[i][j].push(f64::from(o.clusters));
            }
            diverged += usize::from(o.diverged_at.is_some());
            for (f, &v) in frequency.iter_mut().zip(&o.fe_frequency) {
                f.push(v);
            }
            for p in &o.patterns {
                if !patterns.contains(p) {
                    patterns.push(p.clone());
                }
            }
        }
        patterns.sort();
        let ours = by_point
            .iter()
            .map(|row| row.iter().map(|v| mean(v.iter().copied())).collect())
            .collect();
        Counts {
            by_point,
            ours,
            patterns,
            frequency,
            diverged,
            cells: done.len(),
        }
    }

    /// Table 3.1, the thesis's counts beside ours.
    fn comparison(&self, runs: u32, episodes: u32) -> MdTable {
        let mut header = vec!["seed variance".to_string()];
        header.extend(TOLERANCES.iter().map(|n| format!("n = {n}: thesis / ours")));
        let mut comparison = MdTable::new(
            format!(
                "Mean number of clusters at the end of each run (ours: mean +- standard error over {runs} runs x {episodes} episodes; thesis: 50 x 1000)."
            ),
            &header,
        );
        for (i, &v0) in SEED_VARIANCES.iter().enumerate() {
            let mut row = vec![v0.to_string()];
            let cells = THESIS[i].iter().zip(&self.ours[i]).zip(&self.by_point[i]);
            for ((thesis, ours), counts) in cells {
                row.push(format!(
                    "{thesis} / {} +- {}",
                    sig(*ours, 3),
                    sig(std_error(counts), 2)
                ));
            }
            comparison.push(row);
        }
        comparison
    }

    /// The clusters form for n <= 1, stop forming for n > 1, and do not
    /// depend on the seed variance.
    fn claims(&self) -> Vec<Claim> {
        let ours = &self.ours;
        let low_min = ours
            .iter()
            .flat_map(|row| row[..3].iter().copied())
            .fold(f64::INFINITY, f64::min);
        let high_max = ours
            .iter()
            .flat_map(|row| row[4..6].iter().copied())
            .fold(f64::NEG_INFINITY, f64::max);
        let n11: Vec<f64> = (0..3).map(|i| ours[i][3]).collect();
        let collapse = high_max <= 2.0 && n11.iter().all(|&v| v < 0.5 * low_min);
        let spread_v0 = (0..TOLERANCES.len())
            .map(|j| range((0..3).map(|i| ours[i][j])))
            .fold(0.0f64, f64::max);
        vec![
            Claim::new(
                "with n <= 1 the clusters are found (Table 3.1: 6.33-6.82)",
                "for every seed variance and n <= 1 the mean count is at least 6",
                low_min >= 6.0,
                format!("smallest mean for n <= 1: {}", sig(low_min, 3)),
            ),
            Claim::new(
                "eq. 3.5 (Chebyshev): once n > 1 clusters stop forming (n = 1.1: 1.47-1.93; n >= 1.5: 1-1.39)",
                "for every seed variance the mean count at n >= 1.5 is at most 2 and at n = 1.1 below half the smallest count at n <= 1",
                collapse,
                format!(
                    "largest mean for n >= 1.5: {}; means at n = 1.1: {}",
                    sig(high_max, 3),
                    sig_list(&n11, 3, ", ")
                ),
            ),
            Claim::new(
                "the clustering is more or less independent of the seed variance",
                "for every n, the means over the three seed variances differ by at most 1 cluster",
                spread_v0 <= 1.0,
                format!(
                    "largest difference across seed variances: {}",
                    sig(spread_v0, 3)
                ),
            ),
        ]
    }

    /// `clusters.csv` and `.json`: ours and the thesis's counts vs n.
    fn write_series(&self, target: &str, dir: &Path) -> Result<Vec<String>, Error> {
        let mut columns: Vec<(String, Vec<f64>)> = vec![("n".into(), TOLERANCES.to_vec())];
        for (i, &v0) in SEED_VARIANCES.iter().enumerate() {
            columns.push((format!("ours_v0={v0}"), self.ours[i].clone()));
            columns.push((format!("thesis_v0={v0}"), THESIS[i].to_vec()));
        }
        write_series(target, dir, "clusters", Table::from_named_columns(&columns))
    }

    /// `table3_1.svg`: ours (lines) and the thesis's (markers) counts vs n.
    fn write_figure(&self, dir: &Path) -> Result<FigureRef, Error> {
        let mut series = Vec::new();
        for (i, &v0) in SEED_VARIANCES.iter().enumerate() {
            series.push(Series::line(
                format!("ours, seed variance {v0}"),
                xy(&TOLERANCES, &self.ours[i]),
                Colour::Palette(i),
            ));
            series.push(Series::markers(
                format!("thesis, seed variance {v0}"),
                xy(&TOLERANCES, &THESIS[i]),
                Colour::Palette(i),
            ));
        }
        let plot = LinePlot::new(
            "Table 3.1: clusters vs tolerance n",
            "tolerance n",
            "mean number of clusters",
            series,
        )
        .starting_at_zero()
        .legend_at(Legend::UpperRight);
        write_figure(
            dir,
            "table3_1.svg",
            "mean number of clusters vs tolerance n (lines: ours; markers: thesis)",
            &[plot],
            (720, 460),
        )
    }

    /// The setup, the kinds of place found, why the collapse for n > 1 does
    /// not appear, and the runs that diverged.
    fn computed(&self) -> String {
        format!(
            "Algorithm 2 in our ch. 3 world (see docs/thesis-map.md for the layout): epsilon-greedy \
             behaviour on the primary task (eps 0.3), Q(lambda) with alpha 0.3 (divided by the number \
             of active features), gamma 0.9, lambda 0.9, no Watkins cut; Algorithm 1 on the 4 binary \
             environment features. Kinds of place found \
             over all runs (rounded centroids, obstacle/light/rough/target): {}.\n\n\
             Why the collapse for n > 1 does not appear here: with binary features a cluster that \
             holds one pattern has per-element variance v0 / N, so once N > v0 n^2 any other \
             pattern lies beyond n standard deviations and seeds its own cluster, whatever n is. \
             A cluster that mixes patterns admits an element that is on with frequency p only if \
             p > 1 / (1 + n^2) (0.5 at n = 1, 0.45 at n = 1.1, 0.31 at n = 1.5, 0.2 at n = 2); \
             in our runs the features were on with mean frequency {}. Chebyshev's bound (eq. 3.5) \
             limits how often a member can fall outside n sigma; it does not make clusters merge.\n\n\
             {} of {} runs diverged (the primary task's Q(lambda) without the Watkins cut; \
             see T3.2) and were stopped early; their count is the count when they stopped, which \
             here is after the clusters had formed.",
            self.patterns.join(", "),
            ["obstacle", "light", "rough", "target"]
                .iter()
                .zip(&self.frequency)
                .map(|(name, f)| format!("{name} {}", sig(mean(f.iter().copied()), 2)))
                .collect::<Vec<_>>()
                .join(", "),
            self.diverged,
            self.cells
        )
    }
}
