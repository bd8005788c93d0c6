//! F5.5: SOM-advised exploration (Algorithm 7) against epsilon-greedy on
//! task 5, advised by the knowledge base of tasks 1-4, G_T = 0.3 and
//! epsilon 0.3, 10 runs x 1000 episodes (thesis section 5.4.1, Fig. 5.5),
//! under one reading.

use std::path::Path;

use rl_core::seed::Seed;

use super::compare::{self, CompareConfig, CompareOutput, MethodSpec, MethodSummary, ROW_HEADER};
use super::setup::{self, Ch5Error, Representation, SourcesConfig};
use crate::Error;
use crate::reproduce::format::sig;
use crate::reproduce::{Claim, MdTable, Mode, Reading, ReportSection};
use crate::targets::common::{Done, Experiment, RunCell, by_mode, runs_at};

/// The target task of Figs. 5.5, 5.6 and 5.8.
pub const TARGET: usize = 5;

/// The exploration (and advice) probability of Fig. 5.5.
pub const EPSILON: f64 = 0.3;

/// The F5.5 target under one reading.
#[derive(Debug, Clone, Copy)]
pub struct LearningCurves(pub Reading);

/// One cell: one run of both methods.
pub type Cell = RunCell<CompareConfig>;

/// The comparison of run `run`: task 5 with the tasks 1-4 stored.
pub fn config(mode: Mode, reading: Reading, run: u32, methods: Vec<MethodSpec>) -> CompareConfig {
    CompareConfig {
        sources: SourcesConfig::new(mode, reading, Representation::Linear, run),
        target: TARGET,
        stored: TARGET - 1,
        methods,
        keep_trace: false,
    }
}

impl Experiment for LearningCurves {
    type Cell = Cell;
    type Output = CompareOutput;
    type RunError = Ch5Error;

    fn id(&self) -> &'static str {
        setup::target_id(self.0, "F5.5", "F5.5-author")
    }

    fn title(&self) -> &'static str {
        setup::by_reading(
            self.0,
            "SOM-advised vs epsilon-greedy learning curves on task 5, G_T = 0.3 (Fig. 5.5), thesis reading",
            "SOM-advised vs epsilon-greedy learning curves on task 5, G_T = 0.3 (Fig. 5.5), author's reading",
        )
    }

    fn reading(&self) -> Option<Reading> {
        Some(self.0)
    }

    fn grid(&self, mode: Mode) -> Vec<(String, Cell)> {
        let reading = self.0;
        runs_at("", by_mode(mode, 2, 10), (), move |r| {
            let methods = vec![
                MethodSpec::epsilon_greedy(mode, reading, EPSILON),
                MethodSpec::som_advised(mode, reading, EPSILON),
            ];
            config(mode, reading, r, methods)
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
        let outs: Vec<&CompareOutput> = done.iter().map(|(_, o)| o).collect();
        let eg = MethodSummary::of(0, outs.iter().copied());
        let som = MethodSummary::of(1, outs.iter().copied());
        let cfg = &done
            .first()
            .ok_or_else(|| crate::reproduce::report::report_error(self.id())("no cells".into()))?
            .0
            .config;
        let mut comparison = MdTable::new(
            format!(
                "Task 5, tasks 1-4 in the knowledge base ({} nodes in run 0), eps = advice probability = {EPSILON}. \
                 G_e: the mean of the greedy policy's average return g (eq. 3.6, {} roll-outs x {} steps after every episode). \
                 The thesis gives Fig. 5.5 only, no numbers.",
                outs.first().map_or(0, |o| o.kb_nodes),
                cfg.methods[0].config.eval.trials,
                cfg.methods[0].config.eval.steps,
            ),
            &ROW_HEADER,
        );
        comparison.push(eg.row());
        comparison.push(som.row());
        let claims = claims(&eg, &som);
        let name = self.id().replace('.', "_").to_lowercase();
        let figure = compare::curves_figure(
            dir,
            &format!("{name}.svg"),
            &format!("{}: task 5, eps {EPSILON}", self.id()),
            "mean g per episode over the runs, +- one sd (thin lines): epsilon-greedy and SOM-advised",
            &[&eg, &som],
        )?;
        let files = compare::curves_series(
            self.id(),
            dir,
            "returns",
            &[("eps_greedy".into(), &eg), ("som".into(), &som)],
        )?;
        Ok(ReportSection {
            id: self.id().into(),
            title: self.title().into(),
            computed: computed(self.0, cfg),
            runs: format!(
                "{} runs x {} episodes per method (thesis: 10 runs x 1000 episodes)",
                outs.len(),
                cfg.methods[0].config.episodes
            ),
            comparison,
            tables: vec![],
            claims,
            figures: vec![figure],
            files,
        })
    }
}

/// How the runs were made, for the report.
pub fn computed(reading: Reading, cfg: &CompareConfig) -> String {
    let s = &cfg.sources;
    format!(
        "Reading `{}`: the stimulus world with linear features; tasks {:?} learned one after another by \
         epsilon-greedy Q(lambda) (eps 0.3, {} episodes each) and added to the knowledge base task by task \
         (section 5.3.1; map {}, initial 2 x 2, G_T {}); the sources are seeded from their own root ({}), so every \
         ch. 5 figure of this reading uses the same knowledge base per run. Each run learns its target with every \
         method from the same seed (paired). Learner: {:?}, initial weights {:?}; Q(lambda) update: {}; evaluation: {}. \
         Advice: {:?}.",
        setup::reading_name(reading),
        s.tasks,
        s.learn.episodes,
        match reading {
            Reading::Thesis => "the thesis text's schedule",
            Reading::Author => "the author's GSOM_add_new.m schedule",
        },
        growth_threshold(&s.som),
        s.seed,
        cfg.methods[0].config.learner,
        cfg.methods[0].config.init,
        match cfg.methods[0].config.trace_update {
            agents::transfer::TraceUpdate::Eligible =>
                "every weight with a trace moves (eq. 2.7, TraceUpdate::Eligible)",
            agents::transfer::TraceUpdate::TakenColumn =>
                "only the taken action's weight column moves while every trace decays \
                 (Q_learnfromSOM_explore.m:63-77, TraceUpdate::TakenColumn)",
        },
        match cfg.methods[0].config.eval_task {
            agents::transfer::EvalTask::Learning =>
                "the learning task's own rewards and starts (EvalTask::Learning)",
            agents::transfer::EvalTask::Separate =>
                "the author's calcret.m task, without the bump penalty (EvalTask::Separate)",
        },
        cfg.methods.iter().find_map(|m| match m.config.method {
            agents::transfer::Method::SomAdvised(a) => Some(a.recompute),
            _ => None,
        })
    )
}

/// The map's growth threshold, for the report.
pub fn growth_threshold(p: &som_transfer::SomParams) -> String {
    match p.growth {
        som_transfer::GrowthKind::Square(g) => sig(g.threshold(), 3),
        other => format!("{other:?}"),
    }
}

fn claims(eg: &MethodSummary, som: &MethodSummary) -> Vec<Claim> {
    let (d_early, se_early) = compare::paired(som, eg, compare::early);
    let (d_all, se_all) = compare::paired(som, eg, compare::g_e);
    vec![
        Claim::new(
            "higher returns are achieved at a significantly faster rate using SOM-based exploration",
            "over the first 10 % of the episodes, SOM-advised's mean g exceeds epsilon-greedy's (paired over runs)",
            d_early > 0.0,
            format!(
                "early g: SOM {} vs eps-greedy {} (paired difference {} +- {} SE)",
                sig(som.mean_early(), 4),
                sig(eg.mean_early(), 4),
                sig(d_early, 3),
                sig(se_early, 2)
            ),
        ),
        Claim::new(
            "SOM-based exploration achieves a better performance (Fig. 5.5)",
            "SOM-advised's G_e over all episodes exceeds epsilon-greedy's",
            d_all > 0.0,
            format!(
                "G_e: SOM {} vs eps-greedy {} (paired difference {} +- {} SE)",
                sig(som.mean_g_e(), 4),
                sig(eg.mean_g_e(), 4),
                sig(d_all, 3),
                sig(se_all, 2)
            ),
        ),
        Claim::new(
            "a quicker accumulation of higher returns (section 5.5): the agent learns more cheaply",
            "SOM-advised's mean learning-episode return exceeds epsilon-greedy's",
            som.mean_learning() > eg.mean_learning(),
            format!(
                "learning return per episode: SOM {} vs eps-greedy {}; steps per run {} vs {}",
                sig(som.mean_learning(), 4),
                sig(eg.mean_learning(), 4),
                sig(som.mean_steps(), 4),
                sig(eg.mean_steps(), 4)
            ),
        ),
    ]
}
