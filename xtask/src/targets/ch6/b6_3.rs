//! B6.3 (beyond the thesis, section 6.3, the Baldwin effect): priors for a
//! Q-learner evolved by Algorithm 8 with lifetime learning success as the
//! replication rule, in the ch. 4 navigation grid (task B), against tabula
//! rasa and against off-policy priors learned as in ch. 3. The learner loop
//! and the rule live in `agents::baldwin`.

use std::path::Path;

use agents::baldwin::{
    BaldwinError, LearningSuccess, Lifetime, PriorCode, lifetime, off_policy_prior,
};
use agents::stats::{mean, quantile, std_error};
use evobot_sim::nav_grid::{Cell, NavFeatures, NavGrid};
use evolve::{Evolution, EvolveConfig, Extinction, PopulationModel};
use rl_core::features::FeatureMap;
use rl_core::seed::Seed;
use rl_core::value::LinearQ;
use serde::{Deserialize, Serialize};

use crate::Error;
use crate::reproduce::figure::write_figure;
use crate::reproduce::figure::{Colour, Legend, LinePlot, Series};
use crate::reproduce::format::sig;
use crate::reproduce::table::Table;
use crate::reproduce::{Claim, MdTable, Mode, ReportSection};
use crate::targets::common::{Done, Experiment, RunCell, by_mode, runs_at, write_series};

/// Everything a run needs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Config {
    /// Algorithm 8's hyperparameters (thesis defaults, a population cap by
    /// extinction, fewer generations).
    pub evolve: EvolveConfig,
    /// A lifetime of the learner judged by the rule.
    pub life: Lifetime,
    /// Side of the square blocks of cells a prior element covers.
    pub block: usize,
    /// Initial-value bonus of one prior element.
    pub bonus: f64,
    /// Tabula-rasa lifetimes whose median total steps sets the rule's
    /// budget.
    pub calibration: u32,
    /// Episodes of the evaluation lifetimes.
    pub eval_episodes: u32,
    /// Evaluation lifetimes per condition.
    pub eval_lifetimes: u32,
}

fn config(mode: Mode) -> Config {
    Config {
        evolve: EvolveConfig {
            generations: by_mode(mode, 12, 100),
            ..EvolveConfig::thesis()
        }
        .with_extinction(by_mode(
            mode,
            Extinction {
                threshold: 1_000,
                survivors: 250,
            },
            Extinction {
                threshold: 2_000,
                survivors: 500,
            },
        )),
        life: Lifetime {
            alpha: 0.3,
            gamma: 0.9,
            epsilon: 0.1,
            episodes: 10,
            max_steps: 200,
        },
        block: 5,
        bonus: 20.0,
        calibration: 41,
        eval_episodes: 20,
        eval_lifetimes: by_mode(mode, 10, 30),
    }
}

fn runs(mode: Mode) -> u32 {
    by_mode(mode, 2, 10)
}

/// The B6.3 target.
#[derive(Debug, Clone, Copy, Default)]
pub struct EvolvedPriors;

/// One cell: one evolution and its evaluation.
pub type CellCfg = RunCell<Config>;

/// What a run keeps.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Output {
    /// The rule's budget: total steps of a 10-episode lifetime.
    pub budget: u64,
    /// Generations run and whether the population died out.
    pub generations: u32,
    /// Whether the population survived to the last generation.
    pub survived: bool,
    /// The evolved priors: the most numerous genotype that satisfies the
    /// rule at the end (empty if none).
    pub evolved: Vec<u32>,
    /// Mean genotype length at the end.
    pub mean_complexity: f64,
    /// Distinct genotypes judged by the rule (lifetimes run).
    pub evaluations: u64,
    /// Mean steps per evaluation episode, tabula rasa.
    pub tabula_rasa: Vec<f64>,
    /// The same from the evolved priors.
    pub evolved_curve: Vec<f64>,
    /// The same from off-policy priors (ch. 3).
    pub off_policy: Vec<f64>,
}

/// The square blocks of `block` x `block` cells of the grid, as feature
/// groups.
fn blocks(env: &NavGrid, block: usize) -> Vec<Vec<usize>> {
    let layout = env.layout();
    let mut groups = Vec::new();
    for by in (0..layout.height()).step_by(block) {
        for bx in (0..layout.width()).step_by(block) {
            let mut g = Vec::new();
            for y in by..(by + block).min(layout.height()) {
                for x in bx..(bx + block).min(layout.width()) {
                    g.push(layout.index(Cell::new(x, y)));
                }
            }
            groups.push(g);
        }
    }
    groups
}

fn mean_curve(curves: &[Vec<u32>]) -> Vec<f64> {
    let len = curves.iter().map(Vec::len).min().unwrap_or(0);
    (0..len)
        .map(|k| mean(curves.iter().map(|c| f64::from(c[k]))))
        .collect()
}

impl Experiment for EvolvedPriors {
    type Cell = CellCfg;
    type Output = Output;
    type RunError = BaldwinError;

    fn id(&self) -> &'static str {
        "B6.3"
    }

    fn title(&self) -> &'static str {
        "beyond the thesis: evolved priors for a Q-learner (Baldwin effect) vs tabula rasa and ch. 3 off-policy priors"
    }

    fn grid(&self, mode: Mode) -> Vec<(String, CellCfg)> {
        let c = config(mode);
        runs_at("", runs(mode), (), move |_| c.clone()).collect()
    }

    fn run(&self, cell: &CellCfg, seed: Seed) -> Result<Output, BaldwinError> {
        let c = &cell.config;
        let env = NavGrid::thesis();
        let layout = env.layout().clone();
        let features = NavFeatures::new(&layout);
        let (b, t) = (layout.primary_task(), layout.secondary_task());
        let code = PriorCode::new(
            NavGrid::ACTIONS,
            features.dim(),
            blocks(&env, c.block),
            c.bonus,
        )?;
        let zeros = LinearQ::zeros(NavGrid::ACTIONS, features.dim())?;
        // The budget: the median total steps of tabula-rasa lifetimes.
        let mut totals = Vec::new();
        for i in 0..c.calibration {
            let curve = lifetime(
                &mut env.clone(),
                &features,
                &b,
                zeros.clone(),
                &c.life,
                seed.child("calibrate").index(u64::from(i)),
            )?;
            totals.push(curve.iter().map(|&s| f64::from(s)).sum::<f64>());
        }
        let budget = quantile(&totals, 0.5).unwrap_or(0.0) as u64;
        let rule = LearningSuccess::new(
            env.clone(),
            &features,
            &b,
            &code,
            c.life,
            budget,
            seed.child("lifetimes"),
        )?;
        let mut evo = Evolution::new(&rule, &c.evolve, seed.child("evolution"))?;
        let mut survived = true;
        while evo.generation() < c.evolve.generations {
            let g = evo.step()?;
            if g.snapshot.population == 0 {
                survived = false;
                break;
            }
        }
        let pop = evo.population();
        let snap = pop.snapshot(&rule);
        let mut by_genotype: Vec<(Vec<u32>, u64)> = Vec::new();
        for (g, _, n) in pop.classes() {
            match by_genotype.last_mut() {
                Some((lg, m)) if *lg == g => *m += n,
                _ => by_genotype.push((g, n)),
            }
        }
        let evolved = by_genotype
            .into_iter()
            .filter(|(g, _)| evolve::ReplicationRule::replicates(&rule, g))
            .max_by(|a, b| a.1.cmp(&b.1).then_with(|| b.0.cmp(&a.0)))
            .map(|(g, _)| g)
            .unwrap_or_default();
        let q_evolved = code.decode(&evolved)?;
        let eval = Lifetime {
            episodes: c.eval_episodes,
            ..c.life
        };
        let (mut tr, mut ev, mut op) = (Vec::new(), Vec::new(), Vec::new());
        for i in 0..c.eval_lifetimes {
            let s = seed.child("eval").index(u64::from(i));
            tr.push(lifetime(
                &mut env.clone(),
                &features,
                &b,
                zeros.clone(),
                &eval,
                s,
            )?);
            ev.push(lifetime(
                &mut env.clone(),
                &features,
                &b,
                q_evolved.clone(),
                &eval,
                s,
            )?);
            let prior = off_policy_prior(
                &mut env.clone(),
                &features,
                &t,
                &b,
                &c.life,
                s.child("off-policy"),
            )?;
            op.push(lifetime(&mut env.clone(), &features, &b, prior, &eval, s)?);
        }
        Ok(Output {
            budget,
            generations: evo.generation(),
            survived,
            evolved,
            mean_complexity: snap.mean_complexity,
            evaluations: rule.evaluations() as u64,
            tabula_rasa: mean_curve(&tr),
            evolved_curve: mean_curve(&ev),
            off_policy: mean_curve(&op),
        })
    }

    fn section(&self, mode: Mode, done: &[Done<Self>], dir: &Path) -> Result<ReportSection, Error> {
        let c = config(mode);
        let outs: Vec<&Output> = done.iter().map(|(_, o)| o).collect();
        let first = |pick: fn(&Output) -> &Vec<f64>| -> Vec<f64> {
            outs.iter()
                .map(|o| pick(o).first().copied().unwrap_or(0.0))
                .collect()
        };
        let auc = |pick: fn(&Output) -> &Vec<f64>| -> Vec<f64> {
            outs.iter().map(|o| mean(pick(o).iter().copied())).collect()
        };
        let diff =
            |a: &[f64], b: &[f64]| -> Vec<f64> { a.iter().zip(b).map(|(x, y)| x - y).collect() };
        let (tr1, ev1, op1) = (
            first(|o| &o.tabula_rasa),
            first(|o| &o.evolved_curve),
            first(|o| &o.off_policy),
        );
        let (tra, eva, opa) = (
            auc(|o| &o.tabula_rasa),
            auc(|o| &o.evolved_curve),
            auc(|o| &o.off_policy),
        );
        let jump_ev = diff(&tr1, &ev1);
        let jump_op = diff(&tr1, &op1);
        let gain_ev = diff(&tra, &eva);
        let gain_op = diff(&tra, &opa);
        let ev_vs_op = diff(&opa, &eva);
        let ms = |v: &[f64]| {
            format!(
                "{} +- {}",
                sig(mean(v.iter().copied()), 3),
                sig(std_error(v), 2)
            )
        };
        let mut comparison = MdTable::new(
            format!(
                "Learning task B of the ch. 4 grid from three starts ({} runs; per run {} evaluation lifetimes of {} episodes; steps per episode, capped at {}; mean +- standard error over runs). The thesis proposes this (section 6.3) but reports no numbers.",
                outs.len(),
                c.eval_lifetimes,
                c.eval_episodes,
                c.life.max_steps
            ),
            &[
                "start",
                "steps in episode 1",
                "jumpstart (steps saved in episode 1)",
                "mean steps per episode (area under the curve)",
                "saved per episode vs tabula rasa",
            ],
        );
        comparison.push(vec![
            "tabula rasa (zeros)".into(),
            ms(&tr1),
            "0".into(),
            ms(&tra),
            "0".into(),
        ]);
        comparison.push(vec![
            "evolved priors (Alg. 8, lifetime learning success)".into(),
            ms(&ev1),
            ms(&jump_ev),
            ms(&eva),
            ms(&gain_ev),
        ]);
        comparison.push(vec![
            "off-policy priors (ch. 3: task B learned while behaving for T)".into(),
            ms(&op1),
            ms(&jump_op),
            ms(&opa),
            ms(&gain_op),
        ]);
        let sig_pos = |v: &[f64]| {
            mean(v.iter().copied()) > 2.0 * std_error(v) && mean(v.iter().copied()) > 0.0
        };
        let survived = outs
            .iter()
            .filter(|o| o.survived && !o.evolved.is_empty())
            .count();
        let claims = vec![
            Claim::new(
                "section 6.3 (proposed, not measured in the thesis): evolved priors give a learner a jumpstart",
                "the mean over runs of the steps saved in episode 1 against tabula rasa is positive and more than 2 standard errors",
                sig_pos(&jump_ev),
                format!(
                    "{} steps saved in episode 1 ({} of {} populations survived with a viable genotype)",
                    ms(&jump_ev),
                    survived,
                    outs.len()
                ),
            ),
            Claim::new(
                "... and learn faster over the lifetime (area under the learning curve)",
                "the mean steps per episode over the evaluation lifetime are lower than tabula rasa's by more than 2 standard errors",
                sig_pos(&gain_ev),
                format!("{} steps per episode saved", ms(&gain_ev)),
            ),
            Claim::new(
                "evolved priors do at least as well as the ch. 3 off-policy priors",
                "the mean steps per episode from evolved priors are not higher than from off-policy priors by more than 2 standard errors",
                !(mean(ev_vs_op.iter().copied()) < 0.0
                    && -mean(ev_vs_op.iter().copied()) > 2.0 * std_error(&ev_vs_op)),
                format!(
                    "off-policy minus evolved: {} steps per episode",
                    ms(&ev_vs_op)
                ),
            ),
        ];
        let curve_of = |pick: fn(&Output) -> &Vec<f64>| -> Vec<f64> {
            let curves: Vec<Vec<f64>> = outs.iter().map(|o| pick(o).clone()).collect();
            let len = curves.iter().map(Vec::len).min().unwrap_or(0);
            (0..len)
                .map(|k| mean(curves.iter().map(|c| c[k])))
                .collect()
        };
        let curves = [
            ("tabula rasa", curve_of(|o| &o.tabula_rasa)),
            ("evolved priors", curve_of(|o| &o.evolved_curve)),
            ("off-policy priors (ch. 3)", curve_of(|o| &o.off_policy)),
        ];
        let series: Vec<Series> = curves
            .iter()
            .enumerate()
            .map(|(i, (name, c))| {
                Series::line(
                    *name,
                    c.iter().enumerate().map(|(k, &y)| ((k + 1) as f64, y)),
                    Colour::Palette(i),
                )
            })
            .collect();
        let figure = write_figure(
            dir,
            "baldwin.svg",
            "mean steps per episode of task B from tabula rasa, evolved priors and off-policy priors (means over runs and evaluation lifetimes)",
            &[LinePlot::new(
                "evolved priors (Baldwin effect)",
                "episode",
                "steps to goal (capped)",
                series,
            )
            .starting_at_zero()
            .legend_at(Legend::UpperRight)],
            (640, 420),
        )?;
        let len = curves.iter().map(|c| c.1.len()).min().unwrap_or(0);
        let mut columns = vec![(
            "episode".to_string(),
            (1..=len).map(|k| k as f64).collect::<Vec<f64>>(),
        )];
        for (name, c) in &curves {
            columns.push((name.replace(' ', "_"), c[..len].to_vec()));
        }
        let files = write_series(
            self.id(),
            dir,
            "curves",
            Table::from_named_columns(&columns),
        )?;
        let evolved: Vec<String> = outs
            .iter()
            .map(|o| format!("{} elements", o.evolved.len()))
            .collect();
        Ok(ReportSection {
            id: self.id().into(),
            title: self.title().into(),
            computed: format!(
                "The ch. 4 navigation grid (20 x 20, 9 actions, 80 % intended moves, random non-goal starts), task B (+100 at B, -100 per bump, -10 per step). Learner: one-step Q-learning, alpha {}, gamma {}, epsilon-greedy {}, tabular features, episodes end at B or after {} steps. A genotype's element e means 'in the {}x{} block of cells e / 9, prefer action e mod 9': it adds {} to that action's initial value on the block's cells. Replication rule: a lifetime of {} episodes from the genotype's priors (its stream derived from the genotype) takes at most the median total steps of {} tabula-rasa lifetimes. Algorithm 8 with Na = 100, L = 4, Pm = 0.2 for {} generations, extinction above {} agents keeping {} (a compute cap). The evolved prior of a run is the most numerous viable genotype at the end ({}). Off-policy priors (ch. 3): task B learned by Q-learning off policy for {} episodes while behaving epsilon-greedy for task T. The three starts are evaluated on the same {} lifetime streams per run (common random numbers).",
                c.life.alpha,
                c.life.gamma,
                c.life.epsilon,
                c.life.max_steps,
                c.block,
                c.block,
                c.bonus,
                c.life.episodes,
                c.calibration,
                c.evolve.generations,
                c.evolve.extinction.map_or(0, |e| e.threshold),
                c.evolve.extinction.map_or(0, |e| e.survivors),
                evolved.join(", "),
                c.life.episodes,
                c.eval_lifetimes
            ),
            runs: format!(
                "{} runs (each: one evolution, then {} evaluation lifetimes per start)",
                outs.len(),
                c.eval_lifetimes
            ),
            comparison,
            tables: vec![],
            claims,
            figures: vec![figure],
            files,
        })
    }
}
