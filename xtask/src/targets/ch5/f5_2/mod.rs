//! F5.2: the SOM growth bound e_amax and its derivative versus the map
//! size N (thesis section 5.3.1, eqs. 5.4 and 5.5, Fig. 5.2).
//!
//! Analytic: one cell per growth threshold GT, no randomness (the cell seed
//! is derived like any other and unused), identical in quick and full mode.
//! Each cell evaluates eq. 5.4 for square growth at every integer N in
//! `1..=n_max` (N treated as continuous), the thesis's closed-form
//! derivative and central differences of eq. 5.4, and the rule `N' = K N`
//! for every integer K in `2..=k_max` over the same N.

pub mod claims;
pub mod growth;

use std::path::Path;

use rl_core::seed::Seed;
use serde::{Deserialize, Serialize};

use crate::Error;
use crate::reproduce::figure::{Colour, Legend, LinePlot, Series, Style, write_figure};
use crate::reproduce::format::{sci, sig};
use crate::reproduce::report::report_error;
use crate::reproduce::table::Table;
use crate::reproduce::{FigureRef, MdTable, Mode, ReportSection};
use crate::targets::common::{Done, Experiment, write_series};
use growth::{GrowthRule, de_amax_square, e_amax_multiply, e_amax_square};

/// The growth thresholds plotted (the thesis uses GT = 0.3 in its
/// experiments).
pub const GROWTH_THRESHOLDS: [f64; 4] = [0.1, 0.3, 0.5, 1.0];

/// Largest map size N evaluated.
pub const N_MAX: u32 = 400;

/// Largest growth factor K evaluated for `N' = K N`.
pub const K_MAX: u32 = 1000;

/// Central-difference step, relative to N.
pub const FD_REL_STEP: f64 = 1e-5;

/// The GT of the values table.
pub const TABLE_GT: f64 = 0.3;

/// The map sizes of the values table (square maps).
pub const TABLE_N: [u64; 6] = [1, 4, 9, 16, 100, 400];

/// The F5.2 target.
#[derive(Debug, Clone, Copy, Default)]
pub struct SomGrowthBound;

/// Configuration of one cell.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CellConfig {
    /// Growth threshold GT.
    pub gt: f64,
    /// N runs over `1..=n_max`.
    pub n_max: u32,
    /// K runs over `2..=k_max`.
    pub k_max: u32,
    /// Central-difference step relative to N.
    pub fd_rel_step: f64,
}

/// What one cell computes. Series over N are indexed like `n`; series over
/// K like `k`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CellData {
    /// N = 1, 2, ..., n_max.
    pub n: Vec<f64>,
    /// Eq. 5.4 with square growth.
    pub e_amax: Vec<f64>,
    /// The closed-form derivative `GT (1 + sqrt N) / (1 + 2 sqrt N)^2`.
    pub de_closed: Vec<f64>,
    /// Central differences of eq. 5.4 with square growth.
    pub de_fd: Vec<f64>,
    /// K = 2, 3, ..., k_max.
    pub k: Vec<u32>,
    /// Eq. 5.4 with `N' = K N` at N = 1.
    pub k_e_amax: Vec<f64>,
    /// `(max - min) / min` of eq. 5.4 with `N' = K N` over all N.
    pub k_spread: Vec<f64>,
    /// Largest relative deviation of eq. 5.4 with `N' = K N` from
    /// `K GT / (K - 1)` over all N.
    pub k_formula_err: Vec<f64>,
    /// Largest `|d e_amax / dN| N / e_amax` (central differences) over all N.
    pub k_de_fd: Vec<f64>,
}

/// The configuration used for growth threshold `gt`.
pub fn config_for(gt: f64) -> CellConfig {
    CellConfig {
        gt,
        n_max: N_MAX,
        k_max: K_MAX,
        fd_rel_step: FD_REL_STEP,
    }
}

/// Computes one cell.
pub fn compute(c: &CellConfig) -> Result<CellData, String> {
    if c.n_max < 4 || c.k_max < 3 {
        return Err(format!(
            "need n_max >= 4 and k_max >= 3, got {} and {}",
            c.n_max, c.k_max
        ));
    }
    let err = |e: growth::GrowthError| e.to_string();
    let n: Vec<f64> = (1..=c.n_max).map(f64::from).collect();
    let square = GrowthRule::SQUARE;
    let e_amax = n
        .iter()
        .map(|&n| square.e_amax(n, c.gt))
        .collect::<Result<Vec<_>, _>>()
        .map_err(err)?;
    let de_closed = n.iter().map(|&n| de_amax_square(n, c.gt)).collect();
    let de_fd = n
        .iter()
        .map(|&n| square.de_amax_fd(n, c.gt, c.fd_rel_step))
        .collect::<Result<Vec<_>, _>>()
        .map_err(err)?;

    let k: Vec<u32> = (2..=c.k_max).collect();
    let (mut k_e_amax, mut k_spread, mut k_formula_err, mut k_de_fd) =
        (vec![], vec![], vec![], vec![]);
    for &k in &k {
        let rule = GrowthRule::multiply(k).map_err(err)?;
        let expected = e_amax_multiply(k, c.gt);
        let (mut lo, mut hi, mut formula, mut slope) =
            (f64::INFINITY, f64::NEG_INFINITY, 0.0f64, 0.0f64);
        for &n in &n {
            let e = rule.e_amax(n, c.gt).map_err(err)?;
            let d = rule.de_amax_fd(n, c.gt, c.fd_rel_step).map_err(err)?;
            lo = lo.min(e);
            hi = hi.max(e);
            formula = formula.max((e - expected).abs() / expected);
            slope = slope.max(d.abs() * n / e);
        }
        k_e_amax.push(rule.e_amax(1.0, c.gt).map_err(err)?);
        k_spread.push((hi - lo) / lo);
        k_formula_err.push(formula);
        k_de_fd.push(slope);
    }
    Ok(CellData {
        n,
        e_amax,
        de_closed,
        de_fd,
        k,
        k_e_amax,
        k_spread,
        k_formula_err,
        k_de_fd,
    })
}

/// Checks that the series of a cell have consistent lengths.
fn check_lengths(d: &CellData) -> Result<(), String> {
    let n = d.n.len();
    let k = d.k.len();
    let ok = n > 0
        && k > 0
        && [d.e_amax.len(), d.de_closed.len(), d.de_fd.len()]
            .iter()
            .all(|&l| l == n)
        && [
            d.k_e_amax.len(),
            d.k_spread.len(),
            d.k_formula_err.len(),
            d.k_de_fd.len(),
        ]
        .iter()
        .all(|&l| l == k);
    if ok {
        Ok(())
    } else {
        Err("series of unequal length".into())
    }
}

/// The id of the cell of growth threshold `gt`.
fn cell_id(gt: f64) -> String {
    format!("gt={gt}")
}

impl Experiment for SomGrowthBound {
    type Cell = CellConfig;
    type Output = CellData;
    type RunError = String;

    fn id(&self) -> &'static str {
        "F5.2"
    }

    fn title(&self) -> &'static str {
        "SOM growth bound e_amax and its derivative vs map size"
    }

    fn grid(&self, _mode: Mode) -> Vec<(String, CellConfig)> {
        GROWTH_THRESHOLDS
            .iter()
            .map(|&gt| (cell_id(gt), config_for(gt)))
            .collect()
    }

    fn run(&self, cell: &CellConfig, _seed: Seed) -> Result<CellData, String> {
        compute(cell)
    }

    fn section(
        &self,
        _mode: Mode,
        done: &[Done<Self>],
        dir: &Path,
    ) -> Result<ReportSection, Error> {
        let report_err = report_error(self.id());
        for (c, d) in done {
            check_lengths(d).map_err(|m| report_err(format!("cell {}: {m}", cell_id(c.gt))))?;
        }
        if done.is_empty() {
            return Err(report_err("no cells".into()));
        }
        let runs: &[claims::Run] = done;
        let mut files = write_series(self.id(), dir, "square_growth", square_table(runs))?;
        files.extend(write_series(
            self.id(),
            dir,
            "multiply_growth",
            multiply_table(runs),
        )?);
        Ok(ReportSection {
            id: self.id().to_string(),
            title: self.title().to_string(),
            computed: computed(runs),
            runs: runs_text(runs),
            comparison: comparison(runs),
            tables: vec![values_table(runs)],
            claims: claims::evaluate(runs),
            figures: write_figures(runs, dir)?,
            files,
        })
    }
}

/// What was evaluated: eq. 5.4, its derivative two ways, and the rule
/// N' = K N.
fn computed(runs: &[claims::Run]) -> String {
    let gts: Vec<String> = runs.iter().map(|(c, _)| c.gt.to_string()).collect();
    let (n_max, k_max) = (runs[0].0.n_max, runs[0].0.k_max);
    format!(
        "Eq. 5.4, e_amax = N' GT / (N' - N), with square growth N' = (sqrt N + 1)^2 at every \
         integer N in 1..={n_max} (N treated as continuous), for GT in {{{}}}. Its derivative \
         both from the thesis's closed form GT (1 + sqrt N) / (1 + 2 sqrt N)^2 and by central \
         differences of eq. 5.4 (step h = {} N). The rule N' = K N for every integer K in \
         2..={k_max} over the same N.",
        gts.join(", "),
        sci(runs[0].0.fd_rel_step, 1)
    )
}

/// What the numbers rest on: analytic cells, one per GT.
fn runs_text(runs: &[claims::Run]) -> String {
    let (n_max, k_max) = (runs[0].0.n_max, runs[0].0.k_max);
    format!(
        "analytic, no randomness: {} cells (one per GT), each {n_max} values of N and {} \
         values of K; quick and full mode are identical",
        runs.len(),
        k_max - 1
    )
}

/// `fig5_2.svg` (e_amax and its derivative vs N) and `multiply_rule.svg`
/// (e_amax vs K).
fn write_figures(runs: &[claims::Run], dir: &Path) -> Result<Vec<FigureRef>, Error> {
    Ok(vec![
        write_figure(
            dir,
            "fig5_2.svg",
            "e_amax (left) and d e_amax/dN (right) vs N for square growth; \
             markers: central differences of eq. 5.4",
            &fig5_2_panels(runs),
            (560, 420),
        )?,
        write_figure(
            dir,
            "multiply_rule.svg",
            "e_amax vs K for N' = K N (the same for every N); it tends to GT",
            &[multiply_panel(runs)],
            (640, 420),
        )?,
    ])
}

/// The run whose values the table shows: GT = [`TABLE_GT`] if present.
fn table_run(runs: &[claims::Run]) -> &claims::Run {
    runs.iter()
        .find(|(c, _)| c.gt == TABLE_GT)
        .unwrap_or(&runs[0])
}

fn comparison(runs: &[claims::Run]) -> MdTable {
    let mut t = MdTable::new("", &["quantity", "thesis", "ours", "runs"]);
    let (worst, _, _) = claims::worst_derivative_discrepancy(runs);
    let (c, d) = table_run(runs);
    let last = d.n.len() - 1;
    let k_last = d.k.len() - 1;
    let over_n = format!("analytic: {} values of N", d.n.len());
    let over_k = format!("analytic: {} values of K x {} of N", d.k.len(), d.n.len());
    // A series over N at GT = TABLE_GT: where it starts and ends.
    let over_n_row = |quantity: &str, ys: &[f64], trend: &str, note: &str| {
        vec![
            format!("{quantity} vs N, square growth, GT = {}", c.gt),
            "figure only (Fig. 5.2)".into(),
            format!(
                "{} at N = 1 {trend} to {} at N = {}{note}",
                sig(ys[0], 4),
                sig(ys[last], 4),
                d.n[last]
            ),
            over_n.clone(),
        ]
    };
    t.push(over_n_row("e_amax", &d.e_amax, "rising", " (values below)"));
    t.push(over_n_row("d e_amax/dN", &d.de_fd, "falling", ""));
    t.push(vec![
        "closed-form derivative vs central differences of eq. 5.4".into(),
        "closed form only".into(),
        format!(
            "max relative discrepancy {} over all GT and N",
            sci(worst, 2)
        ),
        format!("analytic: {} GT x {} values of N", runs.len(), d.n.len()),
    ]);
    t.push(vec![
        format!("e_amax for N' = K N, GT = {}", c.gt),
        "K GT / (K - 1), independent of N; tends to GT".into(),
        format!(
            "{} at K = 2, {} at K = {} (K GT/(K-1) = {})",
            sig(d.k_e_amax[0], 6),
            sig(d.k_e_amax[k_last], 6),
            d.k[k_last],
            sig(e_amax_multiply(d.k[k_last], c.gt), 6)
        ),
        over_k,
    ]);
    t
}

fn values_table(runs: &[claims::Run]) -> MdTable {
    let (c, d) = table_run(runs);
    let mut t = MdTable::new(
        format!(
            "Our values for GT = {} (thesis: figure only (Fig. 5.2)). N' is the next square map size.",
            c.gt
        ),
        &[
            "N",
            "N'",
            "e_amax (eq. 5.4)",
            "d e_amax/dN (closed form)",
            "d e_amax/dN (central diff.)",
            "rel. discrepancy",
        ],
    );
    for n in TABLE_N {
        let Some(i) = d.n.iter().position(|&x| x == n as f64) else {
            continue;
        };
        let next = GrowthRule::SQUARE
            .next_nodes(n)
            .map_or("-".to_string(), |m| m.to_string());
        t.push(vec![
            n.to_string(),
            next,
            sig(d.e_amax[i], 6),
            sig(d.de_closed[i], 6),
            sig(d.de_fd[i], 6),
            sci((d.de_closed[i] - d.de_fd[i]).abs() / d.de_closed[i], 2),
        ]);
    }
    t
}

/// Per GT and N: eq. 5.4 with square growth, its closed form, and both
/// derivatives.
fn square_table(runs: &[claims::Run]) -> Result<Table, String> {
    let rows = runs.iter().flat_map(|(c, d)| {
        (0..d.n.len()).map(move |i| {
            let n = d.n[i];
            vec![
                c.gt,
                n,
                GrowthRule::SQUARE.next(n),
                d.e_amax[i],
                e_amax_square(n, c.gt),
                d.de_closed[i],
                d.de_fd[i],
                (d.de_closed[i] - d.de_fd[i]).abs() / d.de_closed[i],
            ]
        })
    });
    let names = [
        "gt",
        "n",
        "n_next",
        "e_amax_eq_5_4",
        "e_amax_closed",
        "de_closed",
        "de_fd",
        "rel_discrepancy",
    ];
    Table::from_rows(&names, rows)
}

/// Per GT and K: eq. 5.4 with `N' = K N` and how constant it is over N.
fn multiply_table(runs: &[claims::Run]) -> Result<Table, String> {
    let rows = runs.iter().flat_map(|(c, d)| {
        (0..d.k.len()).map(move |i| {
            vec![
                c.gt,
                f64::from(d.k[i]),
                d.k_e_amax[i],
                (d.k_e_amax[i] - c.gt) / c.gt,
                d.k_spread[i],
                d.k_formula_err[i],
                d.k_de_fd[i],
            ]
        })
    });
    let names = [
        "gt",
        "k",
        "e_amax",
        "rel_gap_to_gt",
        "spread_over_n",
        "formula_err",
        "scaled_de_fd",
    ];
    Table::from_rows(&names, rows)
}

/// Every 25th N (and N = 1): where the finite-difference markers go.
fn marker_indices(d: &CellData) -> impl Iterator<Item = usize> + '_ {
    d.n.iter()
        .enumerate()
        .filter(|(_, n)| **n == 1.0 || (**n as u64) % 25 == 0)
        .map(|(i, _)| i)
}

fn fig5_2_panels(runs: &[claims::Run]) -> [LinePlot; 2] {
    let line = |i: usize, c: &CellConfig, d: &CellData, ys: &[f64]| {
        Series::line(
            format!("GT = {}", c.gt),
            d.n.iter().copied().zip(ys.iter().copied()),
            Colour::Palette(i),
        )
    };
    let mut left = Vec::new();
    let mut right = Vec::new();
    for (i, (c, d)) in runs.iter().enumerate() {
        left.push(line(i, c, d, &d.e_amax));
        right.push(line(i, c, d, &d.de_closed));
    }
    for (i, (_, d)) in runs.iter().enumerate() {
        right.push(Series {
            label: if i == 0 {
                "central differences of eq. 5.4".into()
            } else {
                String::new()
            },
            points: marker_indices(d).map(|j| (d.n[j], d.de_fd[j])).collect(),
            style: Style::Markers,
            colour: Colour::Black,
        });
    }
    [
        LinePlot::new(
            "e_amax = N' GT / (N' - N), N' = (sqrt N + 1)^2",
            "N (number of SOM nodes)",
            "e_amax",
            left,
        )
        .starting_at_zero()
        .legend_at(Legend::UpperLeft),
        LinePlot::new(
            "d e_amax / dN = GT (1 + sqrt N) / (1 + 2 sqrt N)^2",
            "N (number of SOM nodes)",
            "d e_amax / dN",
            right,
        )
        .starting_at_zero()
        .legend_at(Legend::UpperRight),
    ]
}

fn multiply_panel(runs: &[claims::Run]) -> LinePlot {
    let series = runs
        .iter()
        .enumerate()
        .map(|(i, (c, d))| {
            Series::line(
                format!("GT = {}", c.gt),
                d.k.iter()
                    .map(|&k| f64::from(k))
                    .zip(d.k_e_amax.iter().copied()),
                Colour::Palette(i),
            )
        })
        .collect();
    LinePlot::new(
        "N' = K N: e_amax = K GT / (K - 1)",
        "K (growth factor, log scale)",
        "e_amax",
        series,
    )
    .logarithmic_x()
    .starting_at_zero()
    .legend_at(Legend::UpperRight)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::reproduce::{CellSpec, Target};

    #[test]
    fn cells_are_one_per_gt_and_mode_independent() {
        let quick = SomGrowthBound.cells(Mode::Quick).expect("cells");
        let full = SomGrowthBound.cells(Mode::Full).expect("cells");
        assert_eq!(quick, full);
        let ids: Vec<&str> = quick.iter().map(|c| c.id.as_str()).collect();
        assert_eq!(ids, ["gt=0.1", "gt=0.3", "gt=0.5", "gt=1"]);
    }

    #[test]
    fn cell_data_matches_the_formulas() {
        let d = compute(&config_for(0.3)).expect("compute");
        assert_eq!(check_lengths(&d), Ok(()));
        assert_eq!(d.n.len(), N_MAX as usize);
        assert_eq!(d.k.first(), Some(&2));
        assert_eq!(d.k.last(), Some(&K_MAX));
        // N = 1 -> N' = 4: 4 GT / 3; N = 400 -> 441: 441 GT / 41.
        assert!((d.e_amax[0] - 0.4).abs() < 1e-15);
        assert!((d.e_amax[399] - 441.0 * 0.3 / 41.0).abs() < 1e-14);
        // K = 2: 2 GT.
        assert!((d.k_e_amax[0] - 0.6).abs() < 1e-15);
        assert!(d.k_spread.iter().all(|x| *x < 1e-12));
    }

    #[test]
    fn bad_configurations_are_errors() {
        let mut c = config_for(0.3);
        c.gt = -1.0;
        assert!(compute(&c).is_err());
        let mut c = config_for(0.3);
        c.n_max = 2;
        assert!(compute(&c).is_err());
        let mut c = config_for(0.3);
        c.fd_rel_step = 0.0;
        assert!(compute(&c).is_err());
        let spec = CellSpec {
            id: "x".into(),
            config: serde_json::json!({"gt": "high"}),
        };
        assert!(SomGrowthBound.run_cell(&spec, Seed::root(0)).is_err());
    }
}
