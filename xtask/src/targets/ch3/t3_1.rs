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
use crate::reproduce::{Claim, FigureRef, MdTable, Mode, Reading, ReportSection};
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

/// The T3.1 target under one reading: the thesis's (id `T3.1`), or the
/// author's with its ablation (id `T3.1-author`: every cell runs the
/// author's reading and each single switch back to the thesis's reading
/// from the one seed of the cell, common random numbers).
#[derive(Debug, Clone, Copy)]
pub struct ClusterCounts(pub Reading);

/// A point of Table 3.1's grid.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Point {
    /// Seed variance.
    pub seed_variance: f64,
    /// Tolerance n.
    pub tolerance: f64,
}

/// What a cell runs: one run (the thesis's reading), or the author's
/// reading and its ablation variants. Untagged, so a thesis cell's key is
/// its [`RunConfig`]'s, as it always was.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Runs {
    /// The author's reading and its variants, in [`DIFFERENCES`] order.
    Variants(Vec<Variant>),
    /// One run (boxed: a [`RunConfig`] is large).
    One(Box<RunConfig>),
}

/// One cell: the runs at one point of the grid.
pub type Cell = RunCell<Runs, Point>;

/// What a cell's runs keep, in the shape of its [`Runs`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Outputs {
    /// One per variant.
    Variants(Vec<Output>),
    /// The one run's.
    One(Output),
}

impl Outputs {
    /// The `k`-th variant's output (the one run's for `k = 0`).
    pub fn get(&self, k: usize) -> Option<&Output> {
        match self {
            Outputs::Variants(v) => v.get(k),
            Outputs::One(o) => (k == 0).then_some(o),
        }
    }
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

/// One run of Algorithm 2 and what T3.1 keeps of it.
fn run_one(config: &RunConfig, seed: Seed) -> Result<Output, AgentError> {
    let out = run::run(config, seed)?;
    Ok(Output {
        clusters: out.run.clusters.last().copied().unwrap_or(0),
        patterns: out.run.patterns,
        members: out.run.members,
        fe_frequency: out.run.fe_frequency,
        diverged_at: out.run.diverged.map(|d| d.episode),
    })
}

impl Experiment for ClusterCounts {
    type Cell = Cell;
    type Output = Outputs;
    type RunError = AgentError;

    fn id(&self) -> &'static str {
        match self.0 {
            Reading::Thesis => "T3.1",
            Reading::Author => "T3.1-author",
        }
    }

    fn title(&self) -> &'static str {
        match self.0 {
            Reading::Thesis => "mean number of clusters vs seed variance and tolerance n",
            Reading::Author => {
                "Table 3.1 under the author's reading (the published world, variance update, starts, trace rule, step size and initial weights) and its ablation"
            }
        }
    }

    fn reading(&self) -> Option<Reading> {
        Some(self.0)
    }

    fn grid(&self, mode: Mode) -> Vec<(String, Cell)> {
        let reading = self.0;
        let (runs, episodes) = scale_of(reading, mode);
        let points = SEED_VARIANCES.iter().flat_map(|&seed_variance| {
            TOLERANCES.iter().map(move |&tolerance| Point {
                seed_variance,
                tolerance,
            })
        });
        points
            .flat_map(|p| {
                let (v0, n) = (p.seed_variance, p.tolerance);
                runs_at(format!("v0={v0}_n={n}"), runs, p, move |_| match reading {
                    Reading::Thesis => {
                        Runs::One(Box::new(RunConfig::new(n, v0, 0.3, episodes, false)))
                    }
                    Reading::Author => Runs::Variants(author_variants(n, v0, episodes)),
                })
            })
            .collect()
    }

    fn run(&self, cell: &Cell, seed: Seed) -> Result<Outputs, AgentError> {
        Ok(match &cell.config {
            Runs::One(config) => Outputs::One(run_one(config, seed)?),
            Runs::Variants(variants) => Outputs::Variants(
                variants
                    .iter()
                    .map(|v| run_one(&v.run, seed))
                    .collect::<Result<_, _>>()?,
            ),
        })
    }

    fn section(&self, mode: Mode, done: &[Done<Self>], dir: &Path) -> Result<ReportSection, Error> {
        match self.0 {
            Reading::Thesis => self.thesis_section(mode, done, dir),
            Reading::Author => self.author_section(mode, done, dir),
        }
    }
}

/// (runs, episodes) of `reading`.
fn scale_of(reading: Reading, mode: Mode) -> (u32, u32) {
    match reading {
        Reading::Thesis => scale(mode),
        Reading::Author => author_scale(mode),
    }
}

impl ClusterCounts {
    /// The thesis's reading: Table 3.1 beside ours.
    fn thesis_section(
        &self,
        mode: Mode,
        done: &[Done<Self>],
        dir: &Path,
    ) -> Result<ReportSection, Error> {
        let (runs, episodes) = scale(mode);
        let counts = Counts::collect(done, 0);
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
    /// The `k`-th variant's counts (the one run's for `k = 0`).
    fn collect(done: &[Done<ClusterCounts>], k: usize) -> Self {
        Self::collect_from(done.iter().filter_map(|(c, o)| Some((c.point, o.get(k)?))))
    }

    fn collect_from<'a>(done: impl Iterator<Item = (Point, &'a Output)>) -> Self {
        let mut by_point: Vec<Vec<Vec<f64>>> =
            vec![vec![Vec::new(); TOLERANCES.len()]; SEED_VARIANCES.len()];
        let mut patterns: Vec<String> = Vec::new();
        let mut frequency: Vec<Vec<f64>> = vec![Vec::new(); 4];
        let (mut diverged, mut cells) = (0usize, 0usize);
        for (point, o) in done {
            cells += 1;
            let i = SEED_VARIANCES
                .iter()
                .position(|&v| v == point.seed_variance);
            let j = TOLERANCES.iter().position(|&n| n == point.tolerance);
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
            cells,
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
        self.write_figure_named(dir, "table3_1.svg")
    }

    /// The figure of [`write_figure`](Self::write_figure) as `name`.
    fn write_figure_named(&self, dir: &Path, name: &str) -> Result<FigureRef, Error> {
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
            name,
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

/// One difference of Table 3.1's experiment between the readings.
pub struct Difference {
    /// Short name.
    pub id: &'static str,
    /// What the thesis's reading does instead.
    pub thesis: &'static str,
    /// The published code's source.
    pub source: &'static str,
    /// Switches it to the thesis's reading.
    pub apply: fn(&mut RunConfig),
}

/// The differences T3.1's ablation switches, one at a time.
pub const DIFFERENCES: [Difference; 6] = [
    Difference {
        id: "variance",
        thesis: "eq. 3.2 as written: a true variance",
        source: "update_stats.m:4,9,11-12 (stored as its square root), within_range.m:4 (read as a standard deviation)",
        apply: |c| {
            if let Some(d) = &mut c.agent.discovery {
                d.variance_rule = cluster::adaptive::VarianceRule::Eq32;
            }
        },
    },
    Difference {
        id: "starts",
        thesis: "a random start every episode, its observation clustered",
        source: "main_final.m:10-19, Q_lambda.m:2-9,119 (one start per run, clustered once)",
        apply: |c| {
            if let Some(d) = &mut c.agent.discovery {
                d.starts = agents::DiscoveryStarts::EveryEpisode;
            }
        },
    },
    Difference {
        id: "watkins",
        thesis: "no Watkins cut",
        source: "Q_lambda.m:52-54 (traces cleared after an exploratory action)",
        apply: |c| {
            if let agents::TraceRule::Replacing { watkins, .. } = &mut c.agent.learner.traces {
                *watkins = false;
            }
        },
    },
    Difference {
        id: "alpha-scaling",
        thesis: "alpha divided by the number of active features",
        source: "Q_lambda.m:61,65 (alpha err on every active feature)",
        apply: |c| c.agent.learner.step_scaling = rl_core::learner::StepScaling::ByActiveCount,
    },
    Difference {
        id: "world",
        thesis: "our world of section 3.3 (our layout, range rays with Gaussian noise, exact 1.6-unit moves that bump, 0.3-unit bins, uniform starts) and episodes of at most 5000 steps",
        source: "parameters.m:3-4,12,20-24,32,38-51; transition.m:3-102; sense_world.m:3-24; range_sensor.m:2-38; LDR_sense.m:3-9; IMU.m:3-9; check_pos.m:12-15",
        apply: |c| {
            c.world = evobot_sim::sensor_world::SensorWorldConfig::thesis();
            c.agent.max_steps = 5000;
        },
    },
    Difference {
        id: "initial-weights",
        thesis: "zero initial weights",
        source: "main_final.m:13,15,35 (rand(length(S), A))",
        apply: |c| {
            if let Some(d) = &mut c.agent.discovery {
                d.initial_weights = agents::InitialWeights::Zero;
            }
        },
    },
];

/// A variant of a `T3.1-author` cell.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Variant {
    /// `author` or the id of the difference switched.
    pub variant: String,
    /// The run.
    pub run: RunConfig,
}

/// (runs, episodes) of the author's reading.
fn author_scale(mode: Mode) -> (u32, u32) {
    by_mode(mode, (1, 100), (50, 1000))
}

/// The author's reading at `(n, v0)` and each single switch of
/// [`DIFFERENCES`] back to the thesis's reading.
fn author_variants(n: f64, v0: f64, episodes: u32) -> Vec<Variant> {
    let base = RunConfig::author(n, v0, 0.3, episodes);
    let mut v = vec![Variant {
        variant: "author".into(),
        run: base.clone(),
    }];
    for d in &DIFFERENCES {
        let mut c = base.clone();
        (d.apply)(&mut c);
        v.push(Variant {
            variant: d.id.into(),
            run: c,
        });
    }
    v
}

impl ClusterCounts {
    /// The author's reading and its ablation.
    fn author_section(
        &self,
        mode: Mode,
        done: &[Done<Self>],
        dir: &Path,
    ) -> Result<ReportSection, Error> {
        let (runs, episodes) = author_scale(mode);
        let names: Vec<String> = match done.first().map(|(c, _)| &c.config) {
            Some(Runs::Variants(v)) => v.iter().map(|v| v.variant.clone()).collect(),
            Some(Runs::One(_)) => vec!["author".into()],
            None => Vec::new(),
        };
        let per_variant: Vec<Counts> = (0..names.len()).map(|k| Counts::collect(done, k)).collect();
        let base = per_variant.first().ok_or_else(|| {
            crate::reproduce::report::report_error(self.id())("no cells".to_string())
        })?;
        let mut ablation = MdTable::new(
            format!(
                "Ablation: mean final cluster counts per variant ({runs} runs x {episodes} episodes per point, every variant from the same seeds) at seed variance 1, and the verdict of the collapse claim (over all seed variances)."
            ),
            &[
                "switched to the thesis's reading",
                "published code",
                "n = 0.5",
                "n = 1",
                "n = 1.1",
                "n = 1.5",
                "n = 2",
                "collapse for n > 1",
            ],
        );
        let mut flips = Vec::new();
        let base_collapse = base.claims()[1].verdict;
        for (name, counts) in names.iter().zip(&per_variant) {
            let d = DIFFERENCES.iter().find(|d| d.id == name);
            let verdict = counts.claims()[1].verdict;
            if d.is_some() && verdict != base_collapse {
                flips.push(name.clone());
            }
            let mut row = vec![
                d.map_or("nothing (the author's reading)".into(), |d| {
                    format!("{}: {}", d.id, d.thesis)
                }),
                d.map_or("-".into(), |d| d.source.into()),
            ];
            for j in [1, 2, 3, 4, 5] {
                row.push(sig(counts.ours[1][j], 3));
            }
            row.push(format!("{verdict:?}"));
            ablation.push(row);
        }
        let mut claims: Vec<Claim> = base
            .claims()
            .into_iter()
            .map(|mut c| {
                c.statement = format!("{} (author's reading)", c.statement);
                c
            })
            .collect();
        claims.push(Claim::new(
            "the collapse for n > 1 rests on the published variance update",
            "switching the variance update alone to eq. 3.2 changes the collapse verdict, and no other single switch does",
            flips == ["variance"],
            if flips.is_empty() {
                "no single switch changes the collapse verdict".to_string()
            } else {
                format!("the collapse verdict changes when switching: {}", flips.join(", "))
            },
        ));
        Ok(ReportSection {
            id: self.id().into(),
            title: self.title().into(),
            computed: format!(
                "Algorithm 2 under the author's reading (RunConfig::author; docs/thesis-map.md lists every field and its source): \
                 the published world (30 x 30 grid with border walls and an L, light, rough floor and target as discs of radius 3, \
                 1.6-unit moves per axis with transition probability 0.8 and short slips, blocked moves that stay without a bump, \
                 three point probes at distance 1 with dropout noise, light and rough read with probability 0.95 inside their disc, \
                 a noiseless target test, 1-unit position bins, episodes of at most 15000 steps), the variance update of update_stats.m \
                 stored as its square root and read as a standard deviation by within_range.m (VarianceRule::PublishedSqrt, a defect \
                 of the published code kept behind an explicit option because it produced the thesis's numbers), one start per run \
                 clustered once (main_final.m), Watkins's cut and alpha unscaled per active feature (Q_lambda.m), U(0, 1) initial \
                 weights (main_final.m); eps 0.3, alpha 0.3, gamma 0.9, lambda 0.9. The auxiliary tasks' update (frozen as published, \
                 AuxiliaryLearning::Frozen) does not touch the behaviour or the clustering, so no count here rests on it. The ablation \
                 switches one difference back to the thesis's reading at a time. Kinds of place found over all runs of the author's \
                 reading (rounded centroids, obstacle/light/rough/target): {}. {} of {} runs of the author's reading diverged.",
                base.patterns.join(", "),
                base.diverged,
                base.cells
            ),
            runs: format!(
                "{runs} runs x {episodes} episodes per configuration, 18 configurations, {} variants each (thesis: 50 x 1000)",
                names.len()
            ),
            comparison: base.comparison(runs, episodes),
            tables: vec![ablation],
            claims,
            figures: vec![base.write_figure_named(dir, "table3_1_author.svg")?],
            files: base.write_series(self.id(), dir)?,
        })
    }
}
