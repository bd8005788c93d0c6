//! F5.7-ablation: why epsilon-greedy Q(lambda) diverges at eps 0.7 under
//! the thesis reading (F5.7's "not compared" points). The eps-greedy
//! learner of F5.7's thesis reading learns task 1 at eps 0.7, as built
//! and with one learner choice changed at a time (towards the author's
//! code where the two readings differ, or towards a more conservative
//! rule), each variant from the same seeds; the report counts the runs
//! whose TD error became infinite and when.

use std::path::Path;

use agents::TraceRule;
use agents::transfer::{Method, TraceUpdate, TransferConfig};
use rl_core::learner::StepScaling;
use rl_core::seed::Seed;
use serde::{Deserialize, Serialize};

use super::compare::{self, CompareConfig, CompareOutput, Library, MethodSpec};
use super::setup::{self, Ch5Error, Representation, SourcesConfig};
use crate::Error;
use crate::reproduce::format::sig;
use crate::reproduce::report::report_error;
use crate::reproduce::{Claim, MdTable, Mode, Reading, ReportSection};
use crate::targets::common::{Done, Experiment, RunCell, by_mode, run_id};

/// The exploration rate at which F5.7's thesis-reading eps-greedy runs
/// all diverged.
const EPSILON: f64 = 0.7;
/// The target task (any of F5.7's five diverged; task 1 needs no stored
/// sources).
const TASK: usize = 1;

/// One learner change from the thesis reading's eps-greedy run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Variant {
    /// F5.7's thesis-reading learner at eps 0.7.
    AsBuilt,
    /// Watkins's cut: traces reset after an exploratory action.
    WatkinsCut,
    /// lambda = 0: one-step Q-learning, no traces.
    NoTraces,
    /// Only the taken action's column moves (the author's update).
    TakenColumn,
    /// alpha per active feature (the author's step scaling).
    PerFeature,
    /// alpha 0.1 instead of 0.3.
    SmallerAlpha,
    /// eps 0.3 (the exploration of F5.7's first column), as a control.
    LessExploration,
}

/// Every variant, the as-built run first.
pub const VARIANTS: [Variant; 7] = [
    Variant::AsBuilt,
    Variant::WatkinsCut,
    Variant::NoTraces,
    Variant::TakenColumn,
    Variant::PerFeature,
    Variant::SmallerAlpha,
    Variant::LessExploration,
];

impl Variant {
    /// Its label in the report and the cell ids.
    pub fn label(self) -> &'static str {
        match self {
            Variant::AsBuilt => "as built (thesis reading, eps 0.7)",
            Variant::WatkinsCut => "Watkins cut",
            Variant::NoTraces => "lambda 0 (one-step Q)",
            Variant::TakenColumn => "taken column only (author's update)",
            Variant::PerFeature => "alpha per feature (author's scaling)",
            Variant::SmallerAlpha => "alpha 0.1",
            Variant::LessExploration => "eps 0.3 (control)",
        }
    }

    fn key(self) -> &'static str {
        match self {
            Variant::AsBuilt => "as-built",
            Variant::WatkinsCut => "watkins",
            Variant::NoTraces => "lambda0",
            Variant::TakenColumn => "taken-column",
            Variant::PerFeature => "per-feature",
            Variant::SmallerAlpha => "alpha0.1",
            Variant::LessExploration => "eps0.3",
        }
    }

    /// The thesis reading's eps-greedy run with this one change.
    fn config(self, mode: Mode) -> TransferConfig {
        let epsilon = if self == Variant::LessExploration {
            0.3
        } else {
            EPSILON
        };
        let mut c = setup::target_config(mode, Reading::Thesis, Method::EpsilonGreedy { epsilon });
        match self {
            Variant::AsBuilt | Variant::LessExploration => {}
            Variant::WatkinsCut | Variant::NoTraces => {
                if let TraceRule::Replacing { lambda, .. } = c.learner.traces {
                    c.learner.traces = if self == Variant::WatkinsCut {
                        TraceRule::Replacing {
                            lambda,
                            watkins: true,
                        }
                    } else {
                        TraceRule::Replacing {
                            lambda: 0.0,
                            watkins: false,
                        }
                    };
                }
            }
            Variant::TakenColumn => c.trace_update = TraceUpdate::TakenColumn,
            Variant::PerFeature => c.learner.step_scaling = StepScaling::PerFeature,
            Variant::SmallerAlpha => c.learner.alpha = 0.1,
        }
        c
    }
}

/// The F5.7-ablation target.
#[derive(Debug, Clone, Copy)]
pub struct DivergenceAblation;

/// One cell: one run of one variant.
pub type Cell = RunCell<CompareConfig, Variant>;

impl Experiment for DivergenceAblation {
    type Cell = Cell;
    type Output = CompareOutput;
    type RunError = Ch5Error;

    fn id(&self) -> &'static str {
        "F5.7-ablation"
    }

    fn title(&self) -> &'static str {
        "F5.7 ablation: why eps-greedy diverges at eps 0.7 under the thesis reading, one learner choice at a time"
    }

    fn reading(&self) -> Option<Reading> {
        Some(Reading::Thesis)
    }

    fn grid(&self, mode: Mode) -> Vec<(String, Cell)> {
        let runs = by_mode(mode, 2, 10);
        let mut cells = vec![];
        for variant in VARIANTS {
            for run in 0..runs {
                let config = CompareConfig {
                    sources: SourcesConfig::new(mode, Reading::Thesis, Representation::Linear, run),
                    target: TASK,
                    stored: TASK - 1,
                    methods: vec![MethodSpec {
                        name: "eps-greedy".into(),
                        library: Library::None,
                        config: variant.config(mode),
                    }],
                    keep_trace: false,
                };
                cells.push((
                    run_id(variant.key(), run),
                    RunCell {
                        point: variant,
                        run,
                        config,
                    },
                ));
            }
        }
        cells
    }

    fn run(&self, cell: &Cell, seed: Seed) -> Result<CompareOutput, Ch5Error> {
        compare::run(&cell.config, seed)
    }

    fn section(
        &self,
        mode: Mode,
        done: &[Done<Self>],
        _dir: &Path,
    ) -> Result<ReportSection, Error> {
        let err = report_error(self.id());
        let first = done.first().ok_or_else(|| err("no cells".into()))?;
        let mut table = MdTable::new(
            "Per variant: the runs whose TD error became infinite (the learner's divergence check), the episode it \
             happened in (median, range), and over the runs that did not diverge the mean G_e (eq. 3.6, evaluated after \
             every episode) and the share of learning episodes that reached the goal. Every variant learns task 1 from \
             the same seeds.",
            &[
                "variant",
                "runs diverged",
                "diverged at episode: median (range)",
                "G_e (runs not diverged)",
                "goal reached (runs not diverged)",
            ],
        );
        let mut rows = vec![];
        for variant in VARIANTS {
            let runs: Vec<&compare::MethodRun> = done
                .iter()
                .filter(|(c, _)| c.point == variant)
                .filter_map(|(_, o)| o.methods.first())
                .collect();
            let mut at: Vec<u32> = runs
                .iter()
                .filter_map(|m| m.diverged.as_ref().map(|d| d.episode))
                .collect();
            at.sort_unstable();
            let kept: Vec<&&compare::MethodRun> =
                runs.iter().filter(|m| m.diverged.is_none()).collect();
            let g_e: Vec<f64> = kept.iter().map(|m| compare::mean_or_nan(&m.eval)).collect();
            let goals: Vec<f64> = kept
                .iter()
                .map(|m| f64::from(m.goals) / m.returns.len().max(1) as f64)
                .collect();
            table.push(vec![
                variant.label().into(),
                format!("{} / {}", at.len(), runs.len()),
                match (at.first(), at.last()) {
                    (Some(lo), Some(hi)) => format!("{} ({lo}-{hi})", at[at.len() / 2]),
                    _ => "-".into(),
                },
                if g_e.is_empty() {
                    "-".into()
                } else {
                    sig(compare::mean_or_nan(&g_e), 4)
                },
                if goals.is_empty() {
                    "-".into()
                } else {
                    format!("{:.1} %", 100.0 * compare::mean_or_nan(&goals))
                },
            ]);
            rows.push((variant, at.len(), runs.len()));
        }
        let as_built = rows.iter().find(|r| r.0 == Variant::AsBuilt);
        let diverges = as_built.is_some_and(|&(_, d, n)| n > 0 && 2 * d >= n);
        let stoppers: Vec<&str> = rows
            .iter()
            .filter(|&&(v, d, n)| {
                !matches!(v, Variant::AsBuilt | Variant::LessExploration) && n > 0 && d == 0
            })
            .map(|&(v, _, _)| v.label())
            .collect();
        let claims = vec![
            Claim::new(
                "F5.7's thesis-reading eps-greedy learner diverges at eps 0.7 (ours, from F5.7's full run; the thesis reports no divergence)",
                "at least half of the as-built runs diverge",
                diverges,
                as_built.map_or("no runs".into(), |&(_, d, n)| {
                    format!("{d} of {n} as-built runs diverged")
                }),
            ),
            Claim::new(
                "one learner choice, changed alone, stops the divergence (ours)",
                "the as-built runs diverge (claim above) and some learner variant (not the eps 0.3 control) has no \
                 diverged run; the evidence names every such variant",
                diverges && !stoppers.is_empty(),
                if stoppers.is_empty() {
                    "no single change stops it".into()
                } else {
                    format!("no run diverges with: {}", stoppers.join("; "))
                },
            ),
        ];
        let as_built_config = Variant::AsBuilt.config(mode);
        Ok(ReportSection {
            id: self.id().into(),
            title: self.title().into(),
            computed: format!(
                "Task {TASK} of the thesis reading learned by F5.7's eps-greedy Q(lambda) (linear features) at eps \
                 {EPSILON}, as built: {:?}, TraceUpdate::{:?}; then the same with one change at a time (a row each). \
                 In F5.7's full run every eps-greedy run at eps 0.7 diverged, on every task; the SOM-advised runs at the \
                 same eps did not.",
                as_built_config.learner, as_built_config.trace_update,
            ),
            runs: format!(
                "{} runs x {} episodes per variant, {} variants",
                by_mode(mode, 2, 10),
                first.0.config.methods[0].config.episodes,
                VARIANTS.len()
            ),
            comparison: table,
            tables: vec![],
            claims,
            figures: vec![],
            files: vec![],
        })
    }
}
