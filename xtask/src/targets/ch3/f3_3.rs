//! F3.3 and F3.4: the cluster map and the progression of cluster formation
//! with episodes (thesis Fig. 3.3 and 3.4).

use std::path::Path;

use agents::AgentError;
use agents::stats::mean;
use evobot_sim::sensor_world::Layout;
use rl_core::seed::Seed;
use serde::{Deserialize, Serialize};

use super::run::{self, AUTHOR_SEED_VARIANCE, MAP_CELLS, RunConfig};
use crate::Error;
use crate::reproduce::figure::{Colour, LinePlot, Series, write_figure, xy};
use crate::reproduce::format::sig;
use crate::reproduce::map::{CategoryMap, write_map_svg};
use crate::reproduce::report::report_error;
use crate::reproduce::table::Table;
use crate::reproduce::{Claim, FigureRef, MdTable, Mode, Reading, ReportSection};
use crate::targets::common::{Done, Experiment, RunCell, by_mode, runs_at, write_series};

/// The overlap kinds of place of Fig. 3.3 (clusters 6 and 7): rough floor
/// near a wall, and the target region near an obstacle.
pub const OVERLAPS: [&str; 2] = ["1010", "1001"];

/// The episode up to which clusters count as found "early".
const EARLY: u32 = 10;

/// (runs, episodes).
fn scale(mode: Mode) -> (u32, u32) {
    by_mode(mode, (8, 100), (50, 1000))
}

/// The F3.3/F3.4 target under one reading (ids `F3.3`, `F3.3-author`).
#[derive(Debug, Clone, Copy)]
pub struct ClusterMap(pub Reading);

/// One cell: a run (run 0 records the map).
pub type Cell = RunCell<RunConfig>;

/// What a cell keeps.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Output {
    /// Clusters after each episode.
    pub clusters: Vec<u32>,
    /// Rounded centroid of each cluster.
    pub patterns: Vec<String>,
    /// Episode in which each cluster was seeded.
    pub created_episode: Vec<u32>,
    /// The map (run 0 only).
    pub map: Option<Vec<i32>>,
    /// Episode of divergence, if any.
    pub diverged_at: Option<u32>,
}

/// The name of a kind of place: its pattern and the features that are on.
fn pattern_label(p: &str) -> String {
    let names = ["obstacle", "light", "rough", "target"];
    let on: Vec<&str> = p
        .chars()
        .zip(names)
        .filter(|(c, _)| *c == '1')
        .map(|(_, n)| n)
        .collect();
    if on.is_empty() {
        format!("{p} free floor")
    } else {
        format!("{p} {}", on.join(" + "))
    }
}

impl Experiment for ClusterMap {
    type Cell = Cell;
    type Output = Output;
    type RunError = AgentError;

    fn id(&self) -> &'static str {
        match self.0 {
            Reading::Thesis => "F3.3",
            Reading::Author => "F3.3-author",
        }
    }

    fn title(&self) -> &'static str {
        match self.0 {
            Reading::Thesis => "cluster map (Fig. 3.3) and clusters per episode (Fig. 3.4)",
            Reading::Author => {
                "cluster map (Fig. 3.3) and clusters per episode (Fig. 3.4) under the author's reading"
            }
        }
    }

    fn reading(&self) -> Option<Reading> {
        Some(self.0)
    }

    fn grid(&self, mode: Mode) -> Vec<(String, Cell)> {
        let (runs, episodes) = scale(mode);
        let author = self.0 == Reading::Author;
        runs_at("", runs, (), |r| {
            // The cut keeps Q(lambda) stable (see T3.2), so the map is drawn
            // from a run that does not diverge (the published rule cuts).
            // The author's reading takes parameters.m's seed variance
            // (init_var = 1, line 26); n = 1 in both (std_dev_tol, line 25).
            let v0 = if author { AUTHOR_SEED_VARIANCE } else { 0.1 };
            let mut c = RunConfig::for_reading(author, 1.0, v0, 0.3, episodes, true);
            c.map_cells = if r == 0 { MAP_CELLS } else { 0 };
            c
        })
        .collect()
    }

    fn run(&self, cell: &Cell, seed: Seed) -> Result<Output, AgentError> {
        let out = run::run(&cell.config, seed)?;
        Ok(Output {
            clusters: out.run.clusters,
            patterns: out.run.patterns,
            created_episode: out.run.created_episode,
            map: out.map,
            diverged_at: out.run.diverged.map(|d| d.episode),
        })
    }

    fn section(&self, mode: Mode, done: &[Done<Self>], dir: &Path) -> Result<ReportSection, Error> {
        let (runs, episodes) = scale(mode);
        let outs: Vec<&Output> = done.iter().map(|(_, o)| o).collect();
        let f = Formation::collect(&outs, runs, self.0)
            .ok_or_else(|| report_error(self.id())("no cells".into()))?;
        let mut files = f.write_per_episode(self.id(), dir)?;
        let mut figures = Vec::new();
        if let Some(grid) = &f.first.map {
            figures.push(f.write_map(grid, dir)?);
            files.extend(write_map_series(self.id(), grid, dir)?);
        }
        figures.push(f.write_per_episode_figure(dir)?);
        Ok(ReportSection {
            id: self.id().into(),
            title: self.title().into(),
            computed: f.computed(),
            runs: format!(
                "{runs} runs x {episodes} episodes (the thesis's figures show single runs)"
            ),
            comparison: f.comparison(episodes),
            tables: vec![],
            claims: f.claims(),
            figures,
            files,
        })
    }
}

/// How the clusters formed over the runs.
struct Formation<'a> {
    /// Every run's output; the first records the map.
    outs: &'a [&'a Output],
    /// Run 0.
    first: &'a Output,
    /// Runs.
    runs: u32,
    /// Mean final number of clusters.
    final_mean: f64,
    /// Episodes by which both overlap clusters existed, in the runs where
    /// they did, sorted.
    found: Vec<u32>,
    /// Their median.
    median: Option<u32>,
    /// The reading the runs followed.
    reading: Reading,
    /// Mean share of the final clusters present after episode [`EARLY`].
    early_share: f64,
}

impl<'a> Formation<'a> {
    /// `None` without runs.
    fn collect(outs: &'a [&'a Output], runs: u32, reading: Reading) -> Option<Self> {
        let first = *outs.first()?;
        let last_count = |o: &Output| f64::from(o.clusters.last().copied().unwrap_or(0));
        let final_mean = mean(outs.iter().map(|o| last_count(o)));
        // Episode by which both overlap clusters exist, per run.
        let mut found: Vec<u32> = outs
            .iter()
            .filter_map(|o| {
                OVERLAPS
                    .iter()
                    .map(|p| {
                        o.patterns
                            .iter()
                            .zip(&o.created_episode)
                            .filter(|(q, _)| q == p)
                            .map(|(_, &e)| e)
                            .min()
                    })
                    .collect::<Option<Vec<u32>>>()
                    .and_then(|v| v.into_iter().max())
            })
            .collect();
        found.sort_unstable();
        let median = found.get(found.len() / 2).copied();
        let early_share = mean(outs.iter().map(|o| {
            let k = last_count(o).max(1.0);
            let at = o
                .clusters
                .get(EARLY as usize)
                .or(o.clusters.last())
                .copied()
                .unwrap_or(0);
            f64::from(at) / k
        }));
        Some(Formation {
            outs,
            first,
            runs,
            final_mean,
            found,
            median,
            reading,
            early_share,
        })
    }

    /// The thesis's cluster count and timing beside ours.
    fn comparison(&self, episodes: u32) -> MdTable {
        let runs = self.runs;
        let mut comparison = MdTable::new("", &["quantity", "thesis", "ours", "runs"]);
        comparison.push(vec![
            "clusters found".into(),
            "7 (Fig. 3.3)".into(),
            format!("{} (mean final count)", sig(self.final_mean, 3)),
            format!("{runs} runs x {episodes} episodes"),
        ]);
        comparison.push(vec![
            "episode by which the overlap clusters exist".into(),
            "after episode 6 (Fig. 3.4)".into(),
            match self.median {
                Some(m) => format!(
                    "median episode {m} ({} of {runs} runs found both)",
                    self.found.len()
                ),
                None => format!("not found in any of {runs} runs"),
            },
            format!("{runs} runs"),
        ]);
        comparison.push(vec![
            format!("share of the final clusters present after episode {EARLY}"),
            "\"mostly identified during the early episodes\"".into(),
            format!("{} %", sig(100.0 * self.early_share, 3)),
            format!("{runs} runs"),
        ]);
        comparison
    }

    /// Seven clusters, the overlaps found early, most clusters found early.
    fn claims(&self) -> Vec<Claim> {
        let found = &self.found;
        vec![
            Claim::new(
                "7 clusters are identified in the environment of Fig. 3.2",
                "the mean final number of clusters lies within 0.5 of 7",
                (self.final_mean - 7.0).abs() <= 0.5,
                format!("mean final count {}", sig(self.final_mean, 3)),
            ),
            Claim::new(
                "overlapping regions are distinguished as separate clusters within the first episodes (after episode 6)",
                format!(
                    "in at least half the runs both overlap clusters ({}) exist, with a median episode of at most {EARLY}",
                    OVERLAPS.join(", ")
                ),
                found.len() * 2 >= self.outs.len() && self.median.is_some_and(|m| m <= EARLY),
                format!(
                    "found in {} of {} runs; episodes {:?}",
                    found.len(),
                    self.outs.len(),
                    found
                ),
            ),
            Claim::new(
                "the clusters were mostly identified during the early episodes",
                format!(
                    "on average at least 90 % of the final clusters exist after episode {EARLY}"
                ),
                self.early_share >= 0.9,
                format!("{} %", sig(100.0 * self.early_share, 3)),
            ),
        ]
    }

    /// Clusters per episode (F3.4), mean over runs, with the episodes 1,
    /// 2, ...
    fn per_episode(&self) -> (Vec<f64>, Vec<f64>) {
        let len = self
            .outs
            .iter()
            .map(|o| o.clusters.len())
            .max()
            .unwrap_or(0);
        let per_episode: Vec<f64> = (0..len)
            .map(|e| {
                mean(
                    self.outs
                        .iter()
                        .filter_map(|o| o.clusters.get(e))
                        .map(|&k| f64::from(k)),
                )
            })
            .collect();
        ((1..=len).map(|e| e as f64).collect(), per_episode)
    }

    /// `clusters_per_episode.csv` and `.json`.
    fn write_per_episode(&self, target: &str, dir: &Path) -> Result<Vec<String>, Error> {
        let (episodes, clusters) = self.per_episode();
        let table = Table::from_columns(&[("episode", &episodes), ("mean_clusters", &clusters)]);
        write_series(target, dir, "clusters_per_episode", table)
    }

    /// `fig3_4.svg`: the first episodes' mean clusters, and run 0's.
    fn write_per_episode_figure(&self, dir: &Path) -> Result<FigureRef, Error> {
        let (episodes, clusters) = self.per_episode();
        let shown = episodes.len().min(30);
        let series = vec![
            Series::line(
                format!("ours, mean of {} runs", self.runs),
                xy(&episodes, &clusters).take(shown),
                Colour::Palette(0),
            ),
            Series::markers(
                "run 0",
                self.first
                    .clusters
                    .iter()
                    .enumerate()
                    .take(shown)
                    .map(|(e, &k)| ((e + 1) as f64, f64::from(k))),
                Colour::Palette(1),
            ),
        ];
        let plot = LinePlot::new(
            "Fig. 3.4: clusters per episode",
            "episode",
            "clusters",
            series,
        )
        .starting_at_zero();
        write_figure(
            dir,
            "fig3_4.svg",
            format!("number of clusters after each of the first {shown} episodes"),
            &[plot],
            (640, 420),
        )
    }

    /// `fig3_3.svg`: run 0's map of the cluster sensed most often in each
    /// place.
    fn write_map(&self, grid: &[i32], dir: &Path) -> Result<FigureRef, Error> {
        let layout = match self.reading {
            Reading::Thesis => Layout::thesis(),
            Reading::Author => Layout::author(),
        };
        let map = CategoryMap {
            title: "Fig. 3.3: cluster sensed most often in each place (run 0)".into(),
            size: layout.size,
            cells: MAP_CELLS as usize,
            grid: grid.to_vec(),
            labels: self
                .first
                .patterns
                .iter()
                .enumerate()
                .map(|(i, p)| format!("{} {}", i + 1, pattern_label(p)))
                .collect(),
            outlines: layout
                .outlines()
                .iter()
                .map(|r| (r.min.x, r.min.y, r.max.x, r.max.y))
                .collect(),
        };
        let file = "fig3_3.svg";
        write_map_svg(&dir.join(file), &map, 560)?;
        Ok(FigureRef {
            file: file.into(),
            caption: "cluster map: each place coloured by the cluster sensed there most often over run 0; black outlines: obstacles".into(),
        })
    }

    /// The setup and run 0's clusters.
    fn computed(&self) -> String {
        let diverged = self.outs.iter().filter(|o| o.diverged_at.is_some()).count();
        let setup = match self.reading {
            Reading::Thesis => {
                "Algorithm 2 in our ch. 3 world with n = 1, seed variance 0.1, eps 0.3 and Q(lambda) with the \
                 Watkins cut."
            }
            Reading::Author => {
                "Algorithm 2 under the author's reading (RunConfig::author: the published world, variance update, \
                 one start per run, Watkins's cut, alpha per feature, U(0, 1) initial weights, episodes of at most \
                 15000 steps; see T3.1-author and docs/thesis-map.md) with n = 1 and seed variance 1 (std_dev_tol and \
                 init_var, parameters.m lines 25-26), eps 0.3 (as the thesis's reading; parameters.m line 16 holds 0.1)."
            }
        };
        format!(
            "{setup} Fig. 3.4: the number of clusters after each episode, mean over the runs. Fig. 3.3: \
             for run 0, the world divided into {MAP_CELLS} x {MAP_CELLS} places, each coloured by the cluster \
             its observations were assigned to most often over the whole run. Clusters of run 0: {}. \
             Runs that diverged: {diverged}.",
            self.first
                .patterns
                .iter()
                .enumerate()
                .map(|(i, p)| format!("{} = {}", i + 1, pattern_label(p)))
                .collect::<Vec<_>>()
                .join(", ")
        )
    }
}

/// `cluster_map.csv` and `.json`: the map's places and their clusters.
fn write_map_series(target: &str, grid: &[i32], dir: &Path) -> Result<Vec<String>, Error> {
    let side = MAP_CELLS as usize;
    let cells_x: Vec<f64> = (0..grid.len()).map(|i| (i % side) as f64).collect();
    let cells_y: Vec<f64> = (0..grid.len()).map(|i| (i / side) as f64).collect();
    let cats: Vec<f64> = grid.iter().map(|&c| f64::from(c)).collect();
    let table = Table::from_columns(&[("col", &cells_x), ("row", &cells_y), ("cluster", &cats)]);
    write_series(target, dir, "cluster_map", table)
}
