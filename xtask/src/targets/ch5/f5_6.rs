//! F5.6: while SOM-advised learning of task 5 runs (as in F5.5), (a) the
//! cosine similarity between the target's weights and the most similar
//! node and (b) that node's index, at every look-up (thesis section 5.4.1,
//! Fig. 5.6), under one reading.

use std::path::Path;

use agents::stats::mean;
use rl_core::seed::Seed;

use super::compare::{self, CompareOutput, MethodSpec, TraceSample};
use super::f5_5::{self, EPSILON};
use super::setup::{self, Ch5Error};
use crate::Error;
use crate::reproduce::figure::{Colour, Legend, LinePlot, Series, write_figure};
use crate::reproduce::format::sig;
use crate::reproduce::report::report_error;
use crate::reproduce::table::Table;
use crate::reproduce::{Claim, MdTable, Mode, Reading, ReportSection};
use crate::targets::common::{Done, Experiment, by_mode, runs_at, write_series};

/// Share of the look-ups that counts as "early".
const EARLY: f64 = 0.1;
/// Share of the look-ups that counts as "late".
const LATE: f64 = 0.25;

/// The F5.6 target under one reading.
#[derive(Debug, Clone, Copy)]
pub struct AdviceTrace(pub Reading);

/// One cell: one SOM-advised run with its trace.
pub type Cell = f5_5::Cell;

impl Experiment for AdviceTrace {
    type Cell = Cell;
    type Output = CompareOutput;
    type RunError = Ch5Error;

    fn id(&self) -> &'static str {
        setup::target_id(self.0, "F5.6", "F5.6-author")
    }

    fn title(&self) -> &'static str {
        setup::by_reading(
            self.0,
            "similarity to the most similar SOM node and its index over time, task 5 (Fig. 5.6), thesis reading",
            "similarity to the most similar SOM node and its index over time, task 5 (Fig. 5.6), author's reading",
        )
    }

    fn reading(&self) -> Option<Reading> {
        Some(self.0)
    }

    fn grid(&self, mode: Mode) -> Vec<(String, Cell)> {
        let reading = self.0;
        runs_at("", by_mode(mode, 1, 3), (), move |r| {
            let mut c = f5_5::config(
                mode,
                reading,
                r,
                vec![MethodSpec::som_advised(mode, reading, EPSILON)],
            );
            c.keep_trace = true;
            c
        })
        .collect()
    }

    fn run(&self, cell: &Cell, seed: Seed) -> Result<CompareOutput, Ch5Error> {
        compare::run(&cell.config, seed)
    }

    fn section(
        &self,
        _mode: Mode,
        done: &[Done<Self>],
        dir: &Path,
    ) -> Result<ReportSection, Error> {
        let err = report_error(self.id());
        let kept: Vec<(usize, &[TraceSample])> = done
            .iter()
            .filter_map(|(_, o)| Some((o.kb_nodes, o.methods.first()?.trace.as_deref()?)))
            .filter(|(_, t)| t.len() >= 4)
            .collect();
        let traces: Vec<&[TraceSample]> = kept.iter().map(|(_, t)| *t).collect();
        let first = done.first().ok_or_else(|| err("no cells".into()))?;
        let stats: Vec<TraceStats> = traces.iter().map(|t| TraceStats::of(t)).collect();
        let mut comparison = MdTable::new(
            format!(
                "Per run: the look-ups of the advising node ({}), the mean similarity of the first {:.0} % and the last {:.0} % \
                 of the kept samples, and how often the advising node changed between consecutive samples. The thesis gives \
                 Fig. 5.6 (one representative run) and no numbers.",
                match self.0 {
                    Reading::Thesis => "at every advised step, Algorithm 7",
                    Reading::Author => "once per episode, Q_learnfromSOM_explore.m",
                },
                EARLY * 100.0,
                LATE * 100.0
            ),
            &[
                "run",
                "look-ups",
                "samples kept",
                "similarity early",
                "similarity late",
                "node changes early",
                "node changes late",
                "nodes in the map",
            ],
        );
        for (i, s) in stats.iter().enumerate() {
            comparison.push(vec![
                i.to_string(),
                s.lookups.to_string(),
                s.samples.to_string(),
                sig(s.sim_early, 4),
                sig(s.sim_late, 4),
                sig(s.change_early, 3),
                sig(s.change_late, 3),
                kept[i].0.to_string(),
            ]);
        }
        let n = stats.len().max(1) as f64;
        let held_sim = stats.iter().filter(|s| s.sim_late > s.sim_early).count();
        let held_node = stats
            .iter()
            .filter(|s| s.change_early > s.change_late)
            .count();
        let claims = vec![
            Claim::new(
                "with more interactions the target's weights improve and it receives more relevant advice: the similarity to the most similar node rises (Fig. 5.6a)",
                "in most runs the late mean similarity exceeds the early one",
                held_sim as f64 > n / 2.0,
                format!(
                    "{held_sim} of {} runs; mean early {} vs late {}",
                    stats.len(),
                    sig(mean(stats.iter().map(|s| s.sim_early)), 4),
                    sig(mean(stats.iter().map(|s| s.sim_late)), 4)
                ),
            ),
            Claim::new(
                "the index of the most similar node fluctuates significantly early and settles later (Fig. 5.6b)",
                "in most runs the advising node changes between consecutive samples more often early than late",
                held_node as f64 > n / 2.0,
                format!(
                    "{held_node} of {} runs; mean change rate early {} vs late {}",
                    stats.len(),
                    sig(mean(stats.iter().map(|s| s.change_early)), 3),
                    sig(mean(stats.iter().map(|s| s.change_late)), 3)
                ),
            ),
        ];
        let mut figures = vec![];
        let mut files = vec![];
        if let Some(t) = traces.first() {
            let x: Vec<f64> = t.iter().map(|s| s.lookup as f64).collect();
            let sim: Vec<f64> = t.iter().map(|s| s.similarity).collect();
            let node: Vec<f64> = t.iter().map(|s| f64::from(s.node)).collect();
            let panels = [
                LinePlot::new(
                    format!("{} (a): run 0", self.id()),
                    "look-up",
                    "cosine similarity to the advising node",
                    vec![Series::line(
                        "similarity",
                        x.iter().copied().zip(sim.iter().copied()),
                        Colour::Palette(0),
                    )],
                )
                .legend_at(Legend::LowerRight),
                LinePlot::new(
                    format!("{} (b): run 0", self.id()),
                    "look-up",
                    "index of the most similar node",
                    vec![Series::markers(
                        "node",
                        x.iter().copied().zip(node.iter().copied()),
                        Colour::Palette(1),
                    )],
                )
                .legend_at(Legend::UpperRight),
            ];
            let file = format!("{}.svg", self.id().replace('.', "_").to_lowercase());
            figures.push(write_figure(
                dir,
                &file,
                "run 0: the similarity of the advising node to the target's weights, and its index, at each kept look-up",
                &panels,
                (560, 380),
            )?);
            let episode: Vec<f64> = t.iter().map(|s| f64::from(s.episode)).collect();
            files = write_series(
                self.id(),
                dir,
                "trace_run0",
                Table::from_columns(&[
                    ("lookup", &x),
                    ("episode", &episode),
                    ("node", &node),
                    ("similarity", &sim),
                ]),
            )?;
        }
        Ok(ReportSection {
            id: self.id().into(),
            title: self.title().into(),
            computed: format!(
                "The SOM-advised runs of F5.5 (same sources, same cell configuration except that the trace is kept; \
                 the cells' seeds differ from F5.5's). {} The trace keeps at most 4096 samples; when full every other \
                 sample is dropped and the stride doubles, so samples stay evenly spread over the look-ups.",
                f5_5::computed(self.0, &first.0.config)
            ),
            runs: format!(
                "{} runs x {} episodes (thesis: one representative run)",
                done.len(),
                first.0.config.methods[0].config.episodes
            ),
            comparison,
            tables: vec![],
            claims,
            figures,
            files,
        })
    }
}

/// Early/late summaries of one trace.
struct TraceStats {
    lookups: u64,
    samples: usize,
    sim_early: f64,
    sim_late: f64,
    change_early: f64,
    change_late: f64,
}

impl TraceStats {
    fn of(t: &[TraceSample]) -> Self {
        let n = t.len();
        let early = ((n as f64 * EARLY).ceil() as usize).clamp(2, n);
        let late = ((n as f64 * LATE).ceil() as usize).clamp(2, n);
        let changes = |s: &[TraceSample]| {
            let c = s.windows(2).filter(|w| w[0].node != w[1].node).count();
            c as f64 / (s.len() - 1).max(1) as f64
        };
        TraceStats {
            lookups: t.last().map_or(0, |s| s.lookup + 1),
            samples: n,
            sim_early: mean(t[..early].iter().map(|s| s.similarity)),
            sim_late: mean(t[n - late..].iter().map(|s| s.similarity)),
            change_early: changes(&t[..early]),
            change_late: changes(&t[n - late..]),
        }
    }
}
