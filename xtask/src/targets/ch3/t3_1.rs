//! T3.1: mean number of clusters vs seed variance and tolerance n
//! (thesis Table 3.1; eps 0.3, alpha 0.3, gamma 0.9, lambda 0.9).

use std::path::Path;

use rl_core::seed::Seed;
use serde::{Deserialize, Serialize};

use agents::stats::{mean, std_error};

use super::run::{self, RunConfig, RunOutput};
use crate::Error;
use crate::reproduce::figure::{self, Colour, Legend, LinePlot, Series, Style};
use crate::reproduce::format::sig;
use crate::reproduce::report::Claim;
use crate::reproduce::table::Table;
use crate::reproduce::target::{cell_error, from_json, to_json};
use crate::reproduce::{CellOutput, CellSpec, FigureRef, MdTable, Mode, ReportSection, Target};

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
    match mode {
        Mode::Quick => (4, 200),
        Mode::Full => (50, 1000),
    }
}

/// The T3.1 target.
#[derive(Debug, Clone, Copy, Default)]
pub struct ClusterCounts;

/// One cell: a configuration and a run index.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Cell {
    /// Seed variance.
    pub seed_variance: f64,
    /// Tolerance n.
    pub tolerance: f64,
    /// Run index.
    pub run: u32,
    /// The run.
    pub config: RunConfig,
}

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

impl Target for ClusterCounts {
    fn id(&self) -> &'static str {
        "T3.1"
    }

    fn title(&self) -> &'static str {
        "mean number of clusters vs seed variance and tolerance n"
    }

    fn cells(&self, mode: Mode) -> Result<Vec<CellSpec>, Error> {
        let (runs, episodes) = scale(mode);
        let mut cells = Vec::new();
        for &v0 in &SEED_VARIANCES {
            for &n in &TOLERANCES {
                for r in 0..runs {
                    let config = RunConfig::new(n, v0, 0.3, episodes, false);
                    let cell = Cell {
                        seed_variance: v0,
                        tolerance: n,
                        run: r,
                        config,
                    };
                    cells.push(CellSpec::new(format!("v0={v0}_n={n}_run={r}"), &cell)?);
                }
            }
        }
        Ok(cells)
    }

    fn run_cell(&self, cell: &CellSpec, seed: Seed) -> Result<CellOutput, Error> {
        let c: Cell = cell.config_as()?;
        let out: RunOutput = run::run(&c.config, seed).map_err(cell_error(self.id(), cell))?;
        to_json(
            "T3.1 output",
            &Output {
                clusters: out.run.clusters.last().copied().unwrap_or(0),
                patterns: out.run.patterns,
                members: out.run.members,
                fe_frequency: out.run.fe_frequency,
                diverged_at: out.run.diverged.map(|d| d.episode),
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
        let mut by_config: Vec<Vec<Vec<f64>>> =
            vec![vec![Vec::new(); TOLERANCES.len()]; SEED_VARIANCES.len()];
        let mut patterns_seen: Vec<String> = Vec::new();
        let mut freq: Vec<Vec<f64>> = vec![Vec::new(); 4];
        let mut diverged = 0usize;
        for (spec, output) in cells {
            let c: Cell = spec.config_as()?;
            let o: Output = from_json(&format!("output of {}", spec.id), output)?;
            let i = SEED_VARIANCES.iter().position(|&v| v == c.seed_variance);
            let j = TOLERANCES.iter().position(|&n| n == c.tolerance);
            if let (Some(i), Some(j)) = (i, j) {
                by_config[i][j].push(f64::from(o.clusters));
            }
            diverged += usize::from(o.diverged_at.is_some());
            for (f, &v) in freq.iter_mut().zip(&o.fe_frequency) {
                f.push(v);
            }
            for p in o.patterns {
                if !patterns_seen.contains(&p) {
                    patterns_seen.push(p);
                }
            }
        }
        patterns_seen.sort();
        let ours: Vec<Vec<f64>> = by_config
            .iter()
            .map(|row| row.iter().map(|v| mean(v.iter().copied())).collect())
            .collect();

        let mut header = vec!["seed variance".to_string()];
        header.extend(TOLERANCES.iter().map(|n| format!("n = {n}: thesis / ours")));
        let header_refs: Vec<&str> = header.iter().map(String::as_str).collect();
        let mut comparison = MdTable::new(
            format!(
                "Mean number of clusters at the end of each run (ours: mean +- standard error over {runs} runs x {episodes} episodes; thesis: 50 x 1000)."
            ),
            &header_refs,
        );
        for (i, &v0) in SEED_VARIANCES.iter().enumerate() {
            let mut row = vec![v0.to_string()];
            for j in 0..TOLERANCES.len() {
                row.push(format!(
                    "{} / {} +- {}",
                    THESIS[i][j],
                    sig(ours[i][j], 3),
                    sig(std_error(&by_config[i][j]), 2)
                ));
            }
            comparison.push(row);
        }

        // Claims.
        let low: Vec<f64> = (0..3)
            .flat_map(|i| (0..3).map(move |j| (i, j)))
            .map(|(i, j)| ours[i][j])
            .collect();
        let high: Vec<f64> = (0..3)
            .flat_map(|i| (4..6).map(move |j| (i, j)))
            .map(|(i, j)| ours[i][j])
            .collect();
        let low_min = low.iter().copied().fold(f64::INFINITY, f64::min);
        let high_max = high.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let n11: Vec<f64> = (0..3).map(|i| ours[i][3]).collect();
        let collapse = high_max <= 2.0 && n11.iter().all(|&v| v < 0.5 * low_min);
        let spread_v0 = (0..TOLERANCES.len())
            .map(|j| {
                let col: Vec<f64> = (0..3).map(|i| ours[i][j]).collect();
                let (lo, hi) = col
                    .iter()
                    .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
                        (a.min(v), b.max(v))
                    });
                hi - lo
            })
            .fold(0.0f64, f64::max);
        let claims = vec![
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
                    n11.iter()
                        .map(|v| sig(*v, 3))
                        .collect::<Vec<_>>()
                        .join(", ")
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
        ];

        // Series and figure.
        let mut columns: Vec<(String, Vec<f64>)> = vec![("n".into(), TOLERANCES.to_vec())];
        for (i, &v0) in SEED_VARIANCES.iter().enumerate() {
            columns.push((format!("ours_v0={v0}"), ours[i].clone()));
            columns.push((format!("thesis_v0={v0}"), THESIS[i].to_vec()));
        }
        let cols: Vec<(&str, &[f64])> = columns
            .iter()
            .map(|(n, v)| (n.as_str(), v.as_slice()))
            .collect();
        let table = Table::from_columns(&cols).map_err(|message| Error::Report {
            target: self.id().into(),
            message,
        })?;
        let files = table.write(out_dir, "clusters").map(|f| f.to_vec())?;
        let mut series = Vec::new();
        for (i, &v0) in SEED_VARIANCES.iter().enumerate() {
            series.push(Series {
                label: format!("ours, seed variance {v0}"),
                points: TOLERANCES
                    .iter()
                    .copied()
                    .zip(ours[i].iter().copied())
                    .collect(),
                style: Style::Line,
                colour: Colour::Palette(i),
            });
            series.push(Series {
                label: format!("thesis, seed variance {v0}"),
                points: TOLERANCES
                    .iter()
                    .copied()
                    .zip(THESIS[i].iter().copied())
                    .collect(),
                style: Style::Markers,
                colour: Colour::Palette(i),
            });
        }
        let figures = vec![FigureRef {
            file: "table3_1.svg".into(),
            caption: "mean number of clusters vs tolerance n (lines: ours; markers: thesis)".into(),
        }];
        figure::write_svg(
            &out_dir.join(&figures[0].file),
            &[LinePlot {
                title: "Table 3.1: clusters vs tolerance n".into(),
                x_label: "tolerance n".into(),
                y_label: "mean number of clusters".into(),
                log_x: false,
                y_from_zero: true,
                legend: Legend::UpperRight,
                series,
            }],
            (720, 460),
        )?;

        let computed = format!(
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
             {diverged} of {} runs diverged (the primary task's Q(lambda) without the Watkins cut; \
             see T3.2) and were stopped early; their count is the count when they stopped, which \
             here is after the clusters had formed.",
            patterns_seen.join(", "),
            ["obstacle", "light", "rough", "target"]
                .iter()
                .zip(&freq)
                .map(|(name, f)| format!("{name} {}", sig(mean(f.iter().copied()), 2)))
                .collect::<Vec<_>>()
                .join(", "),
            cells.len()
        );
        Ok(ReportSection {
            id: self.id().into(),
            title: self.title().into(),
            computed,
            runs: format!(
                "{runs} runs x {episodes} episodes per configuration, 18 configurations (thesis: 50 x 1000)"
            ),
            comparison,
            tables: vec![],
            claims,
            figures,
            files,
        })
    }
}
