//! F5.8: SOM-advised exploration against PPR (PRQ-learning with pi-reuse,
//! psi = 1, nu = 0.95, tau = 0, delta tau = 0.05) on task 5, the policy
//! library and the SOM both built from tasks 1-4 (thesis section 5.4.1,
//! Fig. 5.8), 10 runs x 1000 episodes, under one reading.

use std::path::Path;

use agents::transfer::{Method, PolicyReuse};
use rl_core::seed::Seed;

use super::compare::{self, CompareOutput, Library, MethodSpec, MethodSummary, ROW_HEADER};
use super::f5_5::{self, EPSILON};
use super::setup::{self, Ch5Error};
use crate::Error;
use crate::reproduce::format::sig;
use crate::reproduce::report::report_error;
use crate::reproduce::{Claim, MdTable, Mode, Reading, ReportSection};
use crate::targets::common::{Done, Experiment, by_mode, runs_at};

/// The F5.8 target under one reading.
#[derive(Debug, Clone, Copy)]
pub struct PolicyReuseComparison(pub Reading);

/// One cell: one run of PPR, SOM-advised and (for reference)
/// epsilon-greedy.
pub type Cell = f5_5::Cell;

impl Experiment for PolicyReuseComparison {
    type Cell = Cell;
    type Output = CompareOutput;
    type RunError = Ch5Error;

    fn id(&self) -> &'static str {
        setup::target_id(self.0, "F5.8", "F5.8-author")
    }

    fn title(&self) -> &'static str {
        setup::by_reading(
            self.0,
            "SOM-advised exploration vs PPR on task 5 (Fig. 5.8), thesis reading",
            "SOM-advised exploration vs PPR on task 5 (Fig. 5.8), author's reading",
        )
    }

    fn reading(&self) -> Option<Reading> {
        Some(self.0)
    }

    fn grid(&self, mode: Mode) -> Vec<(String, Cell)> {
        let reading = self.0;
        runs_at("", by_mode(mode, 2, 10), (), move |r| {
            let ppr = MethodSpec {
                name: "PPR".into(),
                library: Library::Policies,
                config: setup::target_config(
                    mode,
                    reading,
                    Method::PolicyReuse(PolicyReuse::thesis()),
                ),
            };
            let methods = vec![
                ppr,
                MethodSpec::som_advised(mode, reading, EPSILON),
                MethodSpec::epsilon_greedy(mode, reading, EPSILON),
            ];
            f5_5::config(mode, reading, r, methods)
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
        let first = done
            .first()
            .ok_or_else(|| report_error(self.id())("no cells".into()))?;
        let outs: Vec<&CompareOutput> = done.iter().map(|(_, o)| o).collect();
        let ppr = MethodSummary::of(0, outs.iter().copied());
        let som = MethodSummary::of(1, outs.iter().copied());
        let eg = MethodSummary::of(2, outs.iter().copied());
        let mut comparison = MdTable::new(
            "Task 5; PPR reuses the learned policies of tasks 1-4, SOM-advised exploration the knowledge base of the \
             same tasks; epsilon-greedy (not in the thesis's figure) for reference. The thesis gives Fig. 5.8 only, no numbers.",
            &ROW_HEADER,
        );
        for s in [&ppr, &som, &eg] {
            comparison.push(s.row());
        }
        // PRQ-learning's choices: how often each policy was chosen.
        let mut uses = MdTable::new(
            "PPR's episodes per policy, summed over the runs (Pi_Omega: the new task's own; source i: task i), and the final gain W.",
            &["policy", "episodes", "mean final W"],
        );
        let reuse: Vec<_> = outs
            .iter()
            .filter_map(|o| o.methods.first()?.reuse.as_ref())
            .collect();
        if let Some(r0) = reuse.first() {
            for j in 0..r0.uses.len() {
                let total: u64 = reuse
                    .iter()
                    .map(|r| r.uses.get(j).copied().unwrap_or(0))
                    .sum();
                let w =
                    agents::stats::mean(reuse.iter().map(|r| r.w.get(j).copied().unwrap_or(0.0)));
                uses.push(vec![
                    if j == 0 {
                        "Pi_Omega".into()
                    } else {
                        format!("source task {j}")
                    },
                    total.to_string(),
                    sig(w, 4),
                ]);
            }
        }
        let (d, se) = compare::paired(&som, &ppr, compare::g_e);
        let (de, see) = compare::paired(&som, &ppr, compare::early);
        let claims = vec![
            Claim::new(
                "the learning performance of the agent is superior when it employs the SOM-based exploration approach (than PPR)",
                "SOM-advised's G_e exceeds PPR's (paired over runs)",
                d > 0.0,
                format!(
                    "G_e: SOM {} vs PPR {} (paired difference {} +- {} SE)",
                    sig(som.mean_g_e(), 4),
                    sig(ppr.mean_g_e(), 4),
                    sig(d, 3),
                    sig(se, 2)
                ),
            ),
            Claim::new(
                "SOM-based exploration is superior to PPR early in learning (Fig. 5.8's curves)",
                "SOM-advised's mean g over the first 10 % of the episodes exceeds PPR's",
                de > 0.0,
                format!(
                    "early g: SOM {} vs PPR {} (paired difference {} +- {} SE)",
                    sig(som.mean_early(), 4),
                    sig(ppr.mean_early(), 4),
                    sig(de, 3),
                    sig(see, 2)
                ),
            ),
        ];
        let name = self.id().replace('.', "_").to_lowercase();
        let figure = compare::curves_figure(
            dir,
            &format!("{name}.svg"),
            &format!("{}: task 5", self.id()),
            "mean g per episode over the runs, +- one sd (thin lines): PPR, SOM-advised and epsilon-greedy",
            &[&ppr, &som, &eg],
        )?;
        let files = compare::curves_series(
            self.id(),
            dir,
            "returns",
            &[
                ("ppr".into(), &ppr),
                ("som".into(), &som),
                ("eps_greedy".into(), &eg),
            ],
        )?;
        Ok(ReportSection {
            id: self.id().into(),
            title: self.title().into(),
            computed: format!(
                "PPR: PRQ-learning choosing each episode among the new task's own policy and the 4 sources by a softmax \
                 of their average discounted gains (tau 0, + 0.05 per episode), a source's episode following it with \
                 probability psi nu^h (psi 1, nu 0.95) and otherwise eps-greedy (0.3) on the target's values. {}",
                f5_5::computed(self.0, &first.0.config)
            ),
            runs: format!(
                "{} runs x {} episodes per method (thesis: 10 runs x 1000 episodes)",
                outs.len(),
                first.0.config.methods[0].config.episodes
            ),
            comparison,
            tables: vec![uses],
            claims,
            figures: vec![figure],
            files,
        })
    }
}
