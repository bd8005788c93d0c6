//! F3.3 and F3.4: the cluster map and the progression of cluster formation
//! with episodes (thesis Fig. 3.3 and 3.4).

use std::path::Path;

use evobot_sim::sensor_world::Layout;
use rl_core::seed::Seed;
use serde::{Deserialize, Serialize};

use agents::stats::mean;

use super::run::{self, MAP_CELLS, RunConfig};
use crate::Error;
use crate::reproduce::figure::{self, Colour, Legend, LinePlot, Series, Style};
use crate::reproduce::format::sig;
use crate::reproduce::map::{CategoryMap, write_map_svg};
use crate::reproduce::report::Claim;
use crate::reproduce::table::Table;
use crate::reproduce::target::{cell_error, from_json, to_json};
use crate::reproduce::{CellOutput, CellSpec, FigureRef, MdTable, Mode, ReportSection, Target};

/// The overlap kinds of place of Fig. 3.3 (clusters 6 and 7): rough floor
/// near a wall, and the target region near an obstacle.
pub const OVERLAPS: [&str; 2] = ["1010", "1001"];

fn scale(mode: Mode) -> (u32, u32) {
    match mode {
        Mode::Quick => (8, 100),
        Mode::Full => (50, 1000),
    }
}

/// The F3.3/F3.4 target.
#[derive(Debug, Clone, Copy, Default)]
pub struct ClusterMap;

/// One cell: a run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Cell {
    /// Run index (run 0 records the map).
    pub run: u32,
    /// The run.
    pub config: RunConfig,
}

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

impl Target for ClusterMap {
    fn id(&self) -> &'static str {
        "F3.3"
    }

    fn title(&self) -> &'static str {
        "cluster map (Fig. 3.3) and clusters per episode (Fig. 3.4)"
    }

    fn cells(&self, mode: Mode) -> Result<Vec<CellSpec>, Error> {
        let (runs, episodes) = scale(mode);
        (0..runs)
            .map(|r| {
                let cell = Cell {
                    run: r,
                    config: {
                        // The cut keeps Q(lambda) stable (see T3.2), so the
                        // map is drawn from a run that does not diverge.
                        let mut c = RunConfig::new(1.0, 0.1, 0.3, episodes, true);
                        c.map_cells = if r == 0 { MAP_CELLS } else { 0 };
                        c
                    },
                };
                CellSpec::new(format!("run={r}"), &cell)
            })
            .collect()
    }

    fn run_cell(&self, cell: &CellSpec, seed: Seed) -> Result<CellOutput, Error> {
        let c: Cell = cell.config_as()?;
        let out = run::run(&c.config, seed).map_err(cell_error(self.id(), cell))?;
        to_json(
            "F3.3 output",
            &Output {
                clusters: out.run.clusters,
                patterns: out.run.patterns,
                created_episode: out.run.created_episode,
                map: out.map,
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
        let report_err = |message: String| Error::Report {
            target: "F3.3".into(),
            message,
        };
        let mut outs = Vec::new();
        for (spec, output) in cells {
            outs.push(from_json::<Output>(
                &format!("output of {}", spec.id),
                output,
            )?);
        }
        let first = outs.first().ok_or_else(|| report_err("no cells".into()))?;
        let finals: Vec<f64> = outs
            .iter()
            .map(|o| f64::from(o.clusters.last().copied().unwrap_or(0)))
            .collect();
        let final_mean = mean(finals.iter().copied());
        // Episode by which both overlap clusters exist, per run.
        let overlap_episode: Vec<Option<u32>> = outs
            .iter()
            .map(|o| {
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
        let mut found: Vec<u32> = overlap_episode.iter().flatten().copied().collect();
        found.sort_unstable();
        let median = found.get(found.len() / 2).copied();
        let early = 10u32;
        let by_early: Vec<f64> = outs
            .iter()
            .map(|o| {
                let k = f64::from(o.clusters.last().copied().unwrap_or(0)).max(1.0);
                let at = o
                    .clusters
                    .get(early as usize)
                    .or(o.clusters.last())
                    .copied()
                    .unwrap_or(0);
                f64::from(at) / k
            })
            .collect();
        let early_share = mean(by_early.iter().copied());

        let mut comparison = MdTable::new("", &["quantity", "thesis", "ours", "runs"]);
        comparison.push(vec![
            "clusters found".into(),
            "7 (Fig. 3.3)".into(),
            format!("{} (mean final count)", sig(final_mean, 3)),
            format!("{runs} runs x {episodes} episodes"),
        ]);
        comparison.push(vec![
            "episode by which the overlap clusters exist".into(),
            "after episode 6 (Fig. 3.4)".into(),
            match median {
                Some(m) => format!(
                    "median episode {m} ({} of {runs} runs found both)",
                    found.len()
                ),
                None => format!("not found in any of {runs} runs"),
            },
            format!("{runs} runs"),
        ]);
        comparison.push(vec![
            format!("share of the final clusters present after episode {early}"),
            "\"mostly identified during the early episodes\"".into(),
            format!("{} %", sig(100.0 * early_share, 3)),
            format!("{runs} runs"),
        ]);
        let claims = vec![
            Claim::new(
                "7 clusters are identified in the environment of Fig. 3.2",
                "the mean final number of clusters lies within 0.5 of 7",
                (final_mean - 7.0).abs() <= 0.5,
                format!("mean final count {}", sig(final_mean, 3)),
            ),
            Claim::new(
                "overlapping regions are distinguished as separate clusters within the first episodes (after episode 6)",
                format!(
                    "in at least half the runs both overlap clusters ({}) exist, with a median episode of at most {early}",
                    OVERLAPS.join(", ")
                ),
                found.len() * 2 >= outs.len() && median.is_some_and(|m| m <= early),
                format!(
                    "found in {} of {} runs; episodes {:?}",
                    found.len(),
                    outs.len(),
                    found
                ),
            ),
            Claim::new(
                "the clusters were mostly identified during the early episodes",
                format!(
                    "on average at least 90 % of the final clusters exist after episode {early}"
                ),
                early_share >= 0.9,
                format!("{} %", sig(100.0 * early_share, 3)),
            ),
        ];

        // Clusters per episode (F3.4), mean over runs.
        let len = outs.iter().map(|o| o.clusters.len()).max().unwrap_or(0);
        let per_episode: Vec<f64> = (0..len)
            .map(|e| {
                mean(
                    outs.iter()
                        .filter_map(|o| o.clusters.get(e))
                        .map(|&k| f64::from(k)),
                )
            })
            .collect();
        let episodes_axis: Vec<f64> = (1..=len).map(|e| e as f64).collect();
        let table =
            Table::from_columns(&[("episode", &episodes_axis), ("mean_clusters", &per_episode)])
                .map_err(report_err)?;
        let mut files = table
            .write(out_dir, "clusters_per_episode")
            .map(|f| f.to_vec())?;
        let shown = len.min(30);
        let mut series = vec![Series {
            label: format!("ours, mean of {runs} runs"),
            points: episodes_axis
                .iter()
                .copied()
                .zip(per_episode.iter().copied())
                .take(shown)
                .collect(),
            style: Style::Line,
            colour: Colour::Palette(0),
        }];
        series.push(Series {
            label: "run 0".into(),
            points: first
                .clusters
                .iter()
                .enumerate()
                .take(shown)
                .map(|(e, &k)| ((e + 1) as f64, f64::from(k)))
                .collect(),
            style: Style::Markers,
            colour: Colour::Palette(1),
        });
        let mut figures = vec![FigureRef {
            file: "fig3_4.svg".into(),
            caption: format!("number of clusters after each of the first {shown} episodes"),
        }];
        figure::write_svg(
            &out_dir.join(&figures[0].file),
            &[LinePlot {
                title: "Fig. 3.4: clusters per episode".into(),
                x_label: "episode".into(),
                y_label: "clusters".into(),
                log_x: false,
                y_from_zero: true,
                legend: Legend::LowerRight,
                series,
            }],
            (640, 420),
        )?;

        // The map (F3.3) from run 0.
        if let Some(grid) = &first.map {
            let layout = Layout::thesis();
            let map = CategoryMap {
                title: "Fig. 3.3: cluster sensed most often in each place (run 0)".into(),
                size: layout.size,
                cells: MAP_CELLS as usize,
                grid: grid.clone(),
                labels: first
                    .patterns
                    .iter()
                    .enumerate()
                    .map(|(i, p)| format!("{} {}", i + 1, pattern_label(p)))
                    .collect(),
                outlines: layout
                    .obstacles
                    .iter()
                    .map(|r| (r.min.x, r.min.y, r.max.x, r.max.y))
                    .collect(),
            };
            write_map_svg(&out_dir.join("fig3_3.svg"), &map, 560)?;
            figures.insert(
                0,
                FigureRef {
                    file: "fig3_3.svg".into(),
                    caption: "cluster map: each place coloured by the cluster sensed there most often over run 0; black outlines: obstacles".into(),
                },
            );
            let side = MAP_CELLS as usize;
            let cells_x: Vec<f64> = (0..grid.len()).map(|i| (i % side) as f64).collect();
            let cells_y: Vec<f64> = (0..grid.len()).map(|i| (i / side) as f64).collect();
            let cats: Vec<f64> = grid.iter().map(|&c| f64::from(c)).collect();
            let t =
                Table::from_columns(&[("col", &cells_x), ("row", &cells_y), ("cluster", &cats)])
                    .map_err(report_err)?;
            files.extend(t.write(out_dir, "cluster_map")?);
        }
        let diverged = outs.iter().filter(|o| o.diverged_at.is_some()).count();
        let computed = format!(
            "Algorithm 2 in our ch. 3 world with n = 1, seed variance 0.1, eps 0.3 and Q(lambda) with the \
             Watkins cut. Fig. 3.4: the number of clusters after each episode, mean over the runs. Fig. 3.3: \
             for run 0, the world divided into {MAP_CELLS} x {MAP_CELLS} places, each coloured by the cluster \
             its observations were assigned to most often over the whole run. Clusters of run 0: {}. \
             Runs that diverged: {diverged}.",
            first
                .patterns
                .iter()
                .enumerate()
                .map(|(i, p)| format!("{} = {}", i + 1, pattern_label(p)))
                .collect::<Vec<_>>()
                .join(", ")
        );
        Ok(ReportSection {
            id: self.id().into(),
            title: self.title().into(),
            computed,
            runs: format!(
                "{runs} runs x {episodes} episodes (the thesis's figures show single runs)"
            ),
            comparison,
            tables: vec![],
            claims,
            figures,
            files,
        })
    }
}
