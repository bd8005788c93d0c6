//! A paired comparison of transfer methods on one target task (F5.5-F5.8):
//! every method of a cell learns the same target from the same seed,
//! advised by (or reusing) the same run's sources, so the methods differ
//! only in how they explore.

use agents::stats::{head_mean, mean, mean_sd};
use agents::transfer::{Method, ReuseOutput, SourceLibrary, TransferConfig};
use rl_core::seed::Seed;
use serde::{Deserialize, Serialize};

use std::path::Path;

use super::setup::{self, ACTIONS, Ch5Error, Divergence, SourcesConfig};
use crate::Error;
use crate::reproduce::FigureRef;
use crate::reproduce::figure::{Colour, LinePlot, Series, write_figure};
use crate::reproduce::format::sig;
use crate::reproduce::table::Table;
use crate::targets::common::write_series;

/// Where a method's sources come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Library {
    /// None (epsilon-greedy).
    None,
    /// The nodes of the knowledge base holding the stored tasks.
    KnowledgeBase,
    /// The stored tasks' learned value functions (PPR's policy library).
    Policies,
}

/// One method of a comparison.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MethodSpec {
    /// Its name in the report.
    pub name: String,
    /// Its sources.
    pub library: Library,
    /// Its learning run.
    pub config: TransferConfig,
}

impl MethodSpec {
    /// Epsilon-greedy Q-learning at `epsilon` under `reading`.
    pub fn epsilon_greedy(
        mode: crate::reproduce::Mode,
        reading: crate::reproduce::Reading,
        epsilon: f64,
    ) -> Self {
        MethodSpec {
            name: "eps-greedy".into(),
            library: Library::None,
            config: setup::target_config(mode, reading, Method::EpsilonGreedy { epsilon }),
        }
    }

    /// Algorithm 7 with advice probability `epsilon` under `reading`.
    pub fn som_advised(
        mode: crate::reproduce::Mode,
        reading: crate::reproduce::Reading,
        epsilon: f64,
    ) -> Self {
        let advice = setup::advice(reading, epsilon);
        MethodSpec {
            name: "SOM-advised".into(),
            library: Library::KnowledgeBase,
            config: setup::target_config(mode, reading, Method::SomAdvised(advice)),
        }
    }
}

/// A comparison on one target.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CompareConfig {
    /// The run's sources.
    pub sources: SourcesConfig,
    /// The target task's number.
    pub target: usize,
    /// How many of the sources (the first, in learning order) the knowledge
    /// base and the policy library hold.
    pub stored: usize,
    /// The methods, all from the same seed.
    pub methods: Vec<MethodSpec>,
    /// Keep Algorithm 7's similarity/advising-node trace (Fig. 5.6).
    pub keep_trace: bool,
}

/// One look-up of the advising node.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TraceSample {
    /// Look-up index (0-based).
    pub lookup: u64,
    /// Learning episode of the look-up.
    pub episode: u32,
    /// Agent-environment interactions before it.
    pub step: u64,
    /// The advising node.
    pub node: u32,
    /// Its cosine similarity to the target's weights.
    pub similarity: f64,
}

/// What one method did.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MethodRun {
    /// The method's name.
    pub name: String,
    /// The greedy policy's average return after each episode (eq. 3.6).
    pub eval: Vec<f64>,
    /// The return of each learning episode.
    pub returns: Vec<f64>,
    /// Interactions in all.
    pub steps: u64,
    /// Steps whose action a source chose.
    pub guided_steps: u64,
    /// Learning episodes that reached the goal.
    pub goals: u32,
    /// Set if the target's weights diverged.
    pub diverged: Option<Divergence>,
    /// Fig. 5.6's trace (if kept).
    pub trace: Option<Vec<TraceSample>>,
    /// PRQ-learning's gains and choices (PPR runs).
    pub reuse: Option<ReuseOutput>,
}

/// What a comparison cell keeps.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CompareOutput {
    /// Set if a source task diverged (then no method ran).
    pub sources_diverged: Option<Divergence>,
    /// Nodes of the knowledge base the SOM-advised methods used.
    pub kb_nodes: usize,
    /// The methods, in configuration order.
    pub methods: Vec<MethodRun>,
}

/// Runs every method of `config` on its target from `seed`'s stream
/// `target` (the same for all methods).
pub fn run(config: &CompareConfig, seed: Seed) -> Result<CompareOutput, Ch5Error> {
    let shared = setup::sources(&config.sources)?;
    let sources = match shared.as_ref() {
        Ok(s) => s,
        Err(d) => {
            return Ok(CompareOutput {
                sources_diverged: Some(d.clone()),
                kb_nodes: 0,
                methods: vec![],
            });
        }
    };
    let world = setup::world(config.sources.reading);
    let features = setup::features(&world, config.sources.representation);
    let task = world
        .task(config.target)
        .map_err(|e| Ch5Error::World(e.to_string()))?;
    let kb = sources
        .kbs
        .get(config.stored)
        .ok_or_else(|| Ch5Error::World(format!("no knowledge base of {} tasks", config.stored)))?;
    let mut methods = Vec::new();
    for m in &config.methods {
        let library = match m.library {
            Library::None => SourceLibrary::new(vec![])?,
            Library::KnowledgeBase => SourceLibrary::from_knowledge_base(kb, ACTIONS)?,
            Library::Policies => SourceLibrary::new(
                sources.learned[..config.stored.min(sources.learned.len())].to_vec(),
            )?,
        };
        let l = setup::learn(
            &world,
            &features,
            &task,
            library,
            &m.config,
            seed.child("target"),
        )?;
        let o = l.output;
        let trace = match (&o.advice, config.keep_trace) {
            (Some(a), true) => Some(
                a.trace
                    .samples()
                    .iter()
                    .map(|s| TraceSample {
                        lookup: s.lookup,
                        episode: s.episode,
                        step: s.step,
                        node: s.node,
                        similarity: s.similarity,
                    })
                    .collect(),
            ),
            _ => None,
        };
        methods.push(MethodRun {
            name: m.name.clone(),
            eval: o.eval.iter().map(|e| e.average_return).collect(),
            returns: o.episodes.iter().map(|e| e.total_reward).collect(),
            steps: o.steps,
            guided_steps: o.episodes.iter().map(|e| u64::from(e.guided_steps)).sum(),
            goals: o.episodes.iter().filter(|e| e.reached_goal).count() as u32,
            diverged: l.diverged.map(|mut d| {
                d.what = m.name.clone();
                d
            }),
            trace,
            reuse: o.reuse,
        });
    }
    Ok(CompareOutput {
        sources_diverged: None,
        kb_nodes: kb.som().len(),
        methods,
    })
}

/// Share of the episodes that counts as "early".
pub const EARLY: f64 = 0.1;

/// One method's runs at one grid point, summarised over the runs that
/// neither diverged nor lost their sources.
#[derive(Debug, Clone)]
pub struct MethodSummary {
    /// The method.
    pub name: String,
    /// Runs summarised.
    pub runs: usize,
    /// Runs dropped: diverged (the method's or a source's).
    pub diverged: usize,
    /// Mean greedy return per episode over the runs.
    pub curve: Vec<f64>,
    /// Its standard deviation over the runs.
    pub sd: Vec<f64>,
    /// Each run's `G_e`: the mean of its evaluation curve.
    pub g_e: Vec<f64>,
    /// Each run's mean over the first [`EARLY`] of the episodes.
    pub early: Vec<f64>,
    /// Each run's mean learning-episode return.
    pub learning: Vec<f64>,
    /// Each run's interactions.
    pub steps: Vec<f64>,
    /// Each run's share of learning episodes that reached the goal.
    pub goal_share: Vec<f64>,
    /// Each run's interactions per learning episode.
    pub steps_per_episode: Vec<f64>,
    /// Each run's share of interactions whose action a source chose.
    pub guided_share: Vec<f64>,
    /// The index (among the outputs) of each summarised run, to pair runs.
    pub ids: Vec<usize>,
}

impl MethodSummary {
    /// The summary of method `index` over `outputs`.
    pub fn of<'a>(index: usize, outputs: impl IntoIterator<Item = &'a CompareOutput>) -> Self {
        let mut s = MethodSummary {
            name: String::new(),
            runs: 0,
            diverged: 0,
            curve: vec![],
            sd: vec![],
            g_e: vec![],
            early: vec![],
            learning: vec![],
            steps: vec![],
            goal_share: vec![],
            steps_per_episode: vec![],
            guided_share: vec![],
            ids: vec![],
        };
        let mut curves: Vec<&[f64]> = Vec::new();
        for (id, o) in outputs.into_iter().enumerate() {
            let Some(m) = o.methods.get(index) else {
                s.diverged += 1;
                continue;
            };
            s.name.clone_from(&m.name);
            if m.diverged.is_some() || m.eval.is_empty() {
                s.diverged += 1;
                continue;
            }
            s.runs += 1;
            s.ids.push(id);
            curves.push(&m.eval);
            s.g_e.push(mean(m.eval.iter().copied()));
            s.early.push(head_mean(&m.eval, EARLY));
            s.learning.push(mean(m.returns.iter().copied()));
            s.steps.push(m.steps as f64);
            let episodes = m.returns.len().max(1) as f64;
            s.goal_share.push(f64::from(m.goals) / episodes);
            s.steps_per_episode.push(m.steps as f64 / episodes);
            s.guided_share
                .push(m.guided_steps as f64 / (m.steps.max(1) as f64));
        }
        let len = curves.iter().map(|c| c.len()).min().unwrap_or(0);
        for k in 0..len {
            let at: Vec<f64> = curves.iter().map(|c| c[k]).collect();
            let (m, sd) = mean_sd(&at);
            s.curve.push(m);
            s.sd.push(sd);
        }
        s
    }

    /// Mean `G_e` over the runs (NaN for none).
    pub fn mean_g_e(&self) -> f64 {
        mean_or_nan(&self.g_e)
    }

    /// Mean early return over the runs.
    pub fn mean_early(&self) -> f64 {
        mean_or_nan(&self.early)
    }

    /// Mean learning return over the runs.
    pub fn mean_learning(&self) -> f64 {
        mean_or_nan(&self.learning)
    }

    /// Mean interactions per run.
    pub fn mean_steps(&self) -> f64 {
        mean_or_nan(&self.steps)
    }

    /// The table row: runs, G_e +- sd, early, learning return, steps.
    pub fn row(&self) -> Vec<String> {
        let (g, sd) = if self.g_e.is_empty() {
            (f64::NAN, f64::NAN)
        } else {
            mean_sd(&self.g_e)
        };
        vec![
            self.name.clone(),
            format!("{} ({} diverged)", self.runs, self.diverged),
            format!("{} +- {}", sig(g, 4), sig(sd, 3)),
            sig(self.mean_early(), 4),
            sig(self.mean_learning(), 4),
            sig(self.mean_steps(), 4),
        ]
    }

    /// The mean curve and the mean +- sd band as three lines of colour
    /// `colour`.
    pub fn lines(&self, colour: usize) -> Vec<Series> {
        let x = |k: usize| (k + 1) as f64;
        let band = |sign: f64| {
            Series::line(
                "",
                self.curve
                    .iter()
                    .zip(&self.sd)
                    .enumerate()
                    .map(move |(k, (m, s))| (x(k), m + sign * s)),
                Colour::Palette(colour),
            )
        };
        vec![
            Series::line(
                format!("{} (mean of {})", self.name, self.runs),
                self.curve.iter().enumerate().map(|(k, m)| (x(k), *m)),
                Colour::Palette(colour),
            ),
            band(1.0),
            band(-1.0),
        ]
    }
}

/// The header of [`MethodSummary::row`].
pub const ROW_HEADER: [&str; 6] = [
    "method",
    "runs",
    "G_e (mean +- sd over runs)",
    "early g (first 10 %)",
    "learning return per episode",
    "steps per run",
];

/// Mean of `v`, NaN for none (a report cell of no runs reads "NaN", not 0).
pub fn mean_or_nan(v: &[f64]) -> f64 {
    if v.is_empty() {
        f64::NAN
    } else {
        mean(v.iter().copied())
    }
}

/// Paired differences `a - b` of the per-run values `value` of the runs
/// both summaries hold (paired by seed): their mean and standard error
/// (NaN for fewer than two pairs).
pub fn paired(
    a: &MethodSummary,
    b: &MethodSummary,
    value: fn(&MethodSummary) -> &[f64],
) -> (f64, f64) {
    let (va, vb) = (value(a), value(b));
    let d: Vec<f64> = a
        .ids
        .iter()
        .zip(va)
        .filter_map(|(id, x)| {
            let j = b.ids.iter().position(|i| i == id)?;
            Some(x - vb[j])
        })
        .collect();
    mean_and_error(&d)
}

/// Mean of the paired differences `d` and its standard error (NaN for none;
/// the error is NaN for fewer than two).
pub fn mean_and_error(d: &[f64]) -> (f64, f64) {
    if d.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    let (m, sd) = mean_sd(d);
    let se = if d.len() > 1 {
        sd / (d.len() as f64).sqrt()
    } else {
        f64::NAN
    };
    (m, se)
}

/// `G_e` of each run.
pub fn g_e(s: &MethodSummary) -> &[f64] {
    &s.g_e
}

/// The early mean of each run.
pub fn early(s: &MethodSummary) -> &[f64] {
    &s.early
}

/// "Comparable": the paired mean difference of `G_e` lies within two
/// standard errors of zero, or within 5 % of the larger magnitude.
pub fn comparable(a: &MethodSummary, b: &MethodSummary) -> bool {
    let (d, se) = paired(a, b, g_e);
    let scale = a.mean_g_e().abs().max(b.mean_g_e().abs());
    d.abs() <= 2.0 * se || d.abs() <= 0.05 * scale
}

/// The mean curves of `summaries` (one panel) as `<dir>/<file>`.
pub fn curves_figure(
    dir: &Path,
    file: &str,
    title: &str,
    caption: &str,
    summaries: &[&MethodSummary],
) -> Result<FigureRef, Error> {
    let series = summaries
        .iter()
        .enumerate()
        .flat_map(|(i, s)| s.lines(i))
        .collect();
    let plot = LinePlot::new(title, "episode", "average return g (eq. 3.6)", series);
    write_figure(dir, file, caption, &[plot], (720, 420))
}

/// The mean and sd curves of `summaries` as the series `<dir>/<name>`.
pub fn curves_series(
    target: &str,
    dir: &Path,
    name: &str,
    summaries: &[(String, &MethodSummary)],
) -> Result<Vec<String>, Error> {
    let len = summaries
        .iter()
        .map(|(_, s)| s.curve.len())
        .min()
        .unwrap_or(0);
    let mut columns: Vec<(String, Vec<f64>)> =
        vec![("episode".into(), (1..=len).map(|e| e as f64).collect())];
    for (label, s) in summaries {
        columns.push((format!("{label}_mean"), s.curve[..len].to_vec()));
        columns.push((format!("{label}_sd"), s.sd[..len].to_vec()));
    }
    write_series(target, dir, name, Table::from_named_columns(&columns))
}
