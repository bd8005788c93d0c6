//! The author's reading of ch. 4 (issue 9): the presets of the navigation
//! experiment as the published code runs it
//! (`GKthom/Experience-replay-using-transition-sequences`: `parameters.m`,
//! `transition.m`, `Q_learn.m`, `Q_learn_ER.m`, `Q_learn_PER.m`,
//! `pol_sim.m`, `gen_virtual_pols.m`, `calcret.m`) and of the mountain car
//! with the published replay, the report section of F4.4-author and
//! F4.7-author (the targets themselves are
//! [`super::f4_4::NAVIGATION_AUTHOR`] and
//! [`super::f4_4::MOUNTAIN_CAR_AUTHOR`]), and the ablations (F4.4-ablation,
//! F4.7-ablation) that switch one difference at a time back to the thesis's
//! reading to find which of them decide "transition sequences beat uniform
//! and prioritized replay".
//!
//! Every difference is a field of the cell's configuration: the world's
//! ([`NavWorldConfig`]) or the agent's ([`AgentConfig`]); [`DIFFERENCES`]
//! lists them with their sources.

use std::path::Path;

use rl_core::seed::Seed;
use serde::{Deserialize, Serialize};

use agents::secondary::SecondaryOutput;
use agents::{
    AgentConfig, AgentError, BudgetRule, EvalConfig, EvalSchedule, ReplayConfig,
    ReplayLearnerConfig, StepReplay,
};
use evobot_sim::nav_grid::{Motion, NavLayout, NavWorldConfig, Starts, Walls};
use replay::{Sources, StepSequenceParams};

use super::f4_4::{ReplayTarget, Replayed};
use super::worlds::{self, World};
use crate::Error;
use crate::reproduce::format::sig;
use crate::reproduce::report::report_error;
use crate::reproduce::table::Table;
use crate::reproduce::{Claim, MdTable, Mode, Reading, ReportSection};
use crate::targets::common::{Done, Experiment, RunCell, by_mode, runs_at, write_series};

/// The per-episode update count uniform and prioritized replay are topped
/// up to (`Q_learn_ER.m` and `Q_learn_PER.m`, line 87 / 97: 19000).
pub const TOP_UP: usize = 19_000;

/// Runs of the ablation in full mode.
pub const ABLATION_FULL_RUNS: u32 = 10;

/// The author's reading of F4.4: the published world and replay, with the
/// thesis's stated alpha 0.3, gamma 0.9 and eps 0.1 (section 4.4.1: "in
/// all simulations"; the published `parameters.m` holds alpha 0.1 and
/// epsilon 0.7 on lines 13-15, values we read as left from another
/// experiment), zero initial values (`main.m`, lines 16-17; the thesis
/// says random), episodes ending at B or after 1000 steps (`Q_learn.m`
/// line 16: `cnt < 2000` with `cnt` counted twice per step).
pub fn author_config(mode: Mode) -> (u32, AgentConfig) {
    let (runs, episodes, trials) = by_mode(mode, (2, 100, 20), (50, 1000, 100));
    let mut cfg = AgentConfig::new(worlds::learner(), 0.1, episodes, 1000);
    cfg.eval = EvalConfig {
        trials,
        steps: 100,
        schedule: EvalSchedule::Every(1),
    };
    cfg.replay = ReplayLearnerConfig::published_strategies(TOP_UP);
    cfg.bootstrap_at_goal = true;
    (runs, cfg)
}

/// The runs and agent of F4.4-author: [`author_config`] with the memory
/// settings of Table 4.1.
pub fn navigation_config(mode: Mode) -> (u32, AgentConfig) {
    let (runs, cfg) = author_config(mode);
    (runs, with_settings(cfg))
}

/// [`author_config`] with one more published transition-sequence learner
/// per memory setting of Table 4.1 (`act_mem` = m_b, `targ_pol_mem` = m_t,
/// `N_targ_pols` = n_v, so n_v + 1 kept).
fn with_settings(mut cfg: AgentConfig) -> AgentConfig {
    for m in super::f4_4::SETTINGS {
        cfg.replay.push(ReplayLearnerConfig::at_episode_end(
            format!("TS mb={} mt={} nv={}", m.m_b, m.m_t, m.n_v),
            ReplayConfig::StepSequences(StepSequenceParams {
                m_b: m.m_b,
                m_t: m.m_t,
                keep: m.n_v + 1,
                ..StepSequenceParams::published()
            }),
            BudgetRule::Updates(0),
        ));
    }
    cfg
}

/// One difference between the readings: its name, where the published
/// code has it, and how to switch it to the thesis's reading.
pub struct Difference {
    /// Short name (a cell id part: letters, digits, `-`).
    pub id: &'static str,
    /// What the thesis's reading does instead.
    pub thesis: &'static str,
    /// The published code's source (file and lines).
    pub source: &'static str,
    /// Switches the difference to the thesis's reading.
    pub apply: fn(&mut NavWorldConfig, &mut AgentConfig),
}

fn each_sampled(cfg: &mut AgentConfig, f: impl Fn(&mut ReplayLearnerConfig)) {
    for l in cfg.replay.iter_mut() {
        if matches!(l.strategy, ReplayConfig::RandomEviction { .. }) {
            f(l);
        }
    }
}

/// The differences of F4.4, in the order of the ablation table.
pub const DIFFERENCES: [Difference; 11] = [
    Difference {
        id: "layout",
        thesis: "our 20 x 20 layout (T walled on eight sides but one)",
        source: "parameters.m:35-43 (30 x 30, B (28,2), T (2,29) of line 32's comment)",
        apply: |w, _| w.layout = NavLayout::thesis(),
    },
    Difference {
        id: "noise",
        thesis: "a deviating move goes to an adjacent displacement, never 2 cells",
        source: "transition.m:3-54 (each coordinate + round(2U-1); no bump at the edge)",
        apply: |w, _| {
            w.learning.motion = Motion::Adjacent;
            w.evaluation.motion = Motion::Adjacent;
        },
    },
    Difference {
        id: "goal-radius",
        thesis: "a goal is one cell",
        source: "parameters.m:28, Q_learn.m:16,28,40 (norm <= target_thresh = 1)",
        apply: |w, _| w.goal_radius = 0.0,
    },
    Difference {
        id: "goal-terminal",
        thesis: "a goal is terminal for its task",
        source: "Q_learn.m:34-36,47-49 (every update bootstraps from s')",
        apply: |_, c| c.bootstrap_at_goal = false,
    },
    Difference {
        id: "eval-walls",
        thesis: "evaluation in the learning world: walls block, -100 per bump",
        source: "calcret.m:40-47 (transition.m only, +100 / -10)",
        apply: |w, _| w.evaluation.walls = Walls::Block,
    },
    Difference {
        id: "eval-starts",
        thesis: "evaluation from uniform free non-goal cells",
        source: "calcret.m:23-35 (round(U 30) clamped, walls included)",
        apply: |w, _| w.evaluation.starts = Starts::FreeNonGoal,
    },
    Difference {
        id: "buffer-size",
        thesis: "buffers of 10^5 transitions",
        source: "Q_learn_ER.m:5,45-50, Q_learn_PER.m:5,45-50 (2000, random eviction)",
        apply: |_, c| {
            each_sampled(c, |l| {
                if let ReplayConfig::RandomEviction { capacity, .. } = &mut l.strategy {
                    *capacity = 100_000;
                }
            })
        },
    },
    Difference {
        id: "replay-timing",
        thesis: "uniform and prioritized replay at episode ends, as many updates as TS made",
        source: "Q_learn_ER.m:54-64,85-96 (35 x 0.5 per step, top-up to 19000)",
        apply: |_, c| {
            each_sampled(c, |l| {
                if let ReplayConfig::RandomEviction { per_step, .. } = &mut l.strategy {
                    *per_step = StepReplay::None;
                }
                l.budget = BudgetRule::SameAs(0);
            })
        },
    },
    Difference {
        id: "per-rule",
        thesis: "our prioritized replay (priorities updated, beta 0.4, ring of 2001, batches of 32, all 19000 updates at the episode end)",
        source: "Q_learn_PER.m:46-53, selectsample.m (|delta| at insertion, never updated, no IS weights)",
        apply: |_, c| {
            if let Some(l) = c.replay.iter_mut().find(|l| l.name == "prioritized") {
                l.strategy = ReplayConfig::prioritized(ReplayLearnerConfig::PUBLISHED_BUFFER);
            }
        },
    },
    Difference {
        id: "ts-sources",
        thesis: "every stored sequence that meets the current state",
        source: "gen_virtual_pols.m:19 (find(..) == 1 keeps the oldest only)",
        apply: |_, c| {
            if let ReplayConfig::StepSequences(p) = &mut c.replay[0].strategy {
                p.sources = Sources::All;
            }
        },
    },
    Difference {
        id: "ts-algorithm",
        thesis: "Alg. 3-5: last m_t transitions, L_v built at episode ends, replayed first to last",
        source: "Q_learn.m:54-86, pol_sim.m (episode prefixes, every step, last first)",
        apply: |_, c| {
            c.replay[0] = worlds::sequences(
                "transition sequences",
                worlds::DEFAULT_MEMORY,
                replay::ReplayOrder::Forward,
            );
        },
    },
];

/// A variant of the author's reading: `author` or one difference switched.
#[derive(Debug, Clone, PartialEq)]
struct Variant {
    /// `author`, or the id of the difference switched to the thesis.
    variant: String,
    /// The navigation world (`None` for the mountain car).
    world: Option<NavWorldConfig>,
    /// The agent.
    config: AgentConfig,
}

/// The author's reading of `world` and every single-difference switch that
/// changes its configuration (in the mountain car, which has no published
/// world, only the replay's differences do).
fn variants(world: World, mode: Mode) -> (u32, Vec<Variant>) {
    let (runs, cfg, base_world) = match world {
        World::Navigation => {
            let (runs, cfg) = author_config(mode);
            (runs, cfg, Some(NavWorldConfig::author()))
        }
        World::MountainCar => {
            let (runs, cfg) = mountain_car_base(mode);
            (runs, cfg, None)
        }
    };
    // The ablation is twelve experiments per run: its full mode runs 10
    // runs (the thesis's 50 would take about 7 CPU hours here); the
    // variants share each run's seed, so the rows differ by the switch.
    let runs = by_mode(mode, runs, ABLATION_FULL_RUNS);
    let mut out = vec![Variant {
        variant: "author".into(),
        world: base_world.clone(),
        config: cfg.clone(),
    }];
    for d in &DIFFERENCES {
        let mut w = base_world.clone().unwrap_or_else(NavWorldConfig::author);
        let mut c = cfg.clone();
        (d.apply)(&mut w, &mut c);
        let world = base_world.as_ref().map(|_| w);
        if world == base_world && c == cfg {
            continue;
        }
        out.push(Variant {
            variant: d.id.into(),
            world,
            config: c,
        });
    }
    (runs, out)
}

/// An ablation: the author's reading with one difference at a time
/// switched to the thesis's.
#[derive(Debug, Clone, Copy)]
pub struct Ablation {
    id: &'static str,
    title: &'static str,
    world: World,
}

/// The F4.4 ablation (navigation: the published world and replay).
pub const NAVIGATION_ABLATION: Ablation = Ablation {
    id: "F4.4-ablation",
    title: "F4.4 ablation: the author's reading with one difference at a time switched to the thesis's",
    world: World::Navigation,
};

/// The F4.7 / T4.2 ablation (our mountain car with the published replay:
/// the replay's differences only).
pub const MOUNTAIN_CAR_ABLATION: Ablation = Ablation {
    id: "F4.7-ablation",
    title: "F4.7 / T4.2 ablation: our mountain car with the author's replay choices, one replay difference at a time switched to the thesis's",
    world: World::MountainCar,
};

fn ts_first(ge: &[f64]) -> bool {
    ge[0] > ge[1] && ge[0] > ge[2]
}

const COMPUTED: &str = "The navigation experiment of Fig. 4.4 as the author's published code runs it \
    (docs/thesis-map.md, \"Readings\"): the 30 x 30 layout of parameters.m with B (28,2) and T (2,29), \
    goals within distance 1, per-coordinate transition noise (a deviating move can travel two cells), \
    goals not terminal for their tasks; transition sequences stored as episode prefixes shorter than \
    m_t = 1000 and replayed after every step, last transition first, from the oldest stored sequence \
    only (the published filter); uniform and prioritized replay (|delta| at insertion, never updated) \
    from buffers of 2001 with random eviction, 35 tries at 0.5 per step and a top-up to 19000 updates \
    per episode; evaluation (eq. 3.6) with passable walls from rounded random cells, +100 within \
    distance 1 of T, -10 otherwise. alpha 0.3, gamma 0.9, eps 0.1 (the thesis's), zero initial values \
    (main.m). rho is the share of behaviour episodes that reach T.";

/// What F4.7-author runs.
const MOUNTAIN_CAR_COMPUTED: &str = "Our mountain car variant and tasks (F4.7; the author published no mountain-car code), with the published replay: transition sequences stored as episode prefixes shorter than m_t and replayed after every step, last transition first, from the oldest stored sequence only; uniform and prioritized replay (|delta| at insertion, never updated) from buffers of 2001 with random eviction, 35 tries at 0.5 per step and a top-up to 19000 updates per episode. Goals terminal for their tasks, evaluation as F4.7's (eq. 3.6, 100 greedy steps). alpha 0.3, gamma 0.9, eps 0.1.";

/// One ablation cell: every variant of one run, computed from the one
/// seed of the cell, so the variants share their random streams (common
/// random numbers: a switch that does not touch the behaviour leaves it
/// identical, and rows differ by the switch, not by luck).
pub type AblationCell = RunCell<Vec<AblationVariant>>;

/// A variant in an ablation cell.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AblationVariant {
    /// `author`, or the id of the difference switched to the thesis.
    pub variant: String,
    /// The navigation world (`None`, and no key: the mountain car).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub world: Option<NavWorldConfig>,
    /// The agent.
    pub config: AgentConfig,
}

impl Experiment for Ablation {
    type Cell = AblationCell;
    type Output = Vec<SecondaryOutput>;
    type RunError = AgentError;

    fn id(&self) -> &'static str {
        self.id
    }

    fn title(&self) -> &'static str {
        self.title
    }

    fn reading(&self) -> Option<Reading> {
        Some(Reading::Author)
    }

    fn grid(&self, mode: Mode) -> Vec<(String, AblationCell)> {
        let (runs, all) = variants(self.world, mode);
        let cell: Vec<AblationVariant> = all
            .into_iter()
            .map(|v| AblationVariant {
                variant: v.variant,
                world: v.world,
                config: v.config,
            })
            .collect();
        runs_at("", runs, (), |_| cell.clone()).collect()
    }

    fn run(&self, cell: &AblationCell, seed: Seed) -> Result<Vec<SecondaryOutput>, AgentError> {
        cell.config
            .iter()
            .map(|v| match &v.world {
                Some(w) => worlds::run_secondary_in(w, &v.config, seed),
                None => worlds::run_secondary(self.world, &v.config, seed),
            })
            .collect()
    }

    fn section(
        &self,
        _mode: Mode,
        done: &[Done<Self>],
        dir: &Path,
    ) -> Result<ReportSection, Error> {
        let fail = report_error(self.id());
        let first = done.first().ok_or_else(|| fail("no cells".to_string()))?;
        let variants = &first.0.config;
        let mut results = Vec::with_capacity(variants.len());
        for (k, v) in variants.iter().enumerate() {
            let outs: Vec<&SecondaryOutput> =
                done.iter().filter_map(|(_, outs)| outs.get(k)).collect();
            if outs.len() != done.len() {
                return Err(fail(format!("a cell lacks variant {}", v.variant)));
            }
            let r = Replayed::collect(&outs, &v.config).map_err(&fail)?;
            results.push((v.variant.clone(), r));
        }
        let (runs, base) = (done.len(), &results[0].1);
        let base_order = ts_first(&base.ge_mean);
        let mut comparison = MdTable::new(
            format!(
                "G_e of each learner, mean over {runs} runs x {} episodes per row (every row from the same random streams); each row after the first switches one difference of the author's reading to the thesis's.",
                variants[0].config.episodes
            ),
            &[
                "switched to the thesis's reading",
                "published code",
                "TS",
                "uniform",
                "prioritized",
                "none",
                "rho",
                "TS first",
            ],
        );
        let mut flips = Vec::new();
        for (v, r) in &results {
            let d = DIFFERENCES.iter().find(|d| d.id == v);
            let g = &r.ge_mean;
            let first = ts_first(g);
            if d.is_some() && first != base_order {
                flips.push(v.clone());
            }
            comparison.push(vec![
                d.map_or("nothing (the author's reading)".into(), |d| {
                    format!("{}: {}", d.id, d.thesis)
                }),
                d.map_or("-".into(), |d| d.source.into()),
                sig(g[0], 4),
                sig(g[1], 4),
                sig(g[2], 4),
                sig(g[3], 4),
                sig(r.rho(), 3),
                if first { "yes" } else { "no" }.into(),
            ]);
        }
        let mut columns: Vec<(String, Vec<f64>)> =
            vec![("row".into(), (0..results.len()).map(|i| i as f64).collect())];
        for (i, name) in ["ts", "uniform", "prioritized", "none"].iter().enumerate() {
            columns.push((
                (*name).into(),
                results.iter().map(|(_, r)| r.ge_mean[i]).collect(),
            ));
        }
        let files = write_series(
            self.id(),
            dir,
            "ablation_ge",
            Table::from_named_columns(&columns),
        )?;
        let (reading, computed) = match self.world {
            World::Navigation => ("author's reading", COMPUTED),
            World::MountainCar => (
                "author's replay choices in our mountain car",
                MOUNTAIN_CAR_COMPUTED,
            ),
        };
        let claims = vec![Claim::new(
            format!(
                "transition sequences accumulate higher secondary returns than uniform and prioritized replay ({reading}, the ablation's first row)"
            ),
            "G_e(TS) exceeds both in the first row; the evidence names the single switches that flip the order",
            base_order,
            if flips.is_empty() {
                "no single switch flips the order".to_string()
            } else {
                format!("the order flips when switching: {}", flips.join(", "))
            },
        )];
        Ok(ReportSection {
            id: self.id().into(),
            title: self.title().into(),
            computed: format!(
                "{computed} Each further row starts from that reading and switches one difference to the thesis's \
                 reading (docs/thesis-map.md, \"Readings\"); rows whose order of TS against the best of uniform \
                 and prioritized differs from the first row's name a difference that decides the claim. The \
                 variants of a run share its seed. Row order in ablation_ge.csv: as in the table."
            ),
            runs: format!("{} variants x {runs} runs", results.len()),
            comparison,
            tables: vec![],
            claims,
            figures: vec![],
            files,
        })
    }
}

/// The section of a target of the author's reading (F4.4-author,
/// F4.7-author): the thesis's G_e beside ours per learner, rho, the claims
/// of Tables 4.1 / 4.2, the curves and their series.
pub(super) fn replay_section(
    target: &ReplayTarget,
    r: &Replayed,
    cfg: &AgentConfig,
    runs: u32,
    dir: &Path,
) -> Result<ReportSection, Error> {
    let (id, title, _) = target.names();
    let th = target.thesis_numbers();
    let scale = format!("{} x {}", th.scale.0, th.scale.1);
    let done_runs = r.runs;
    let mut comparison = MdTable::new(
        format!(
            "G_e (mean over the evaluated episodes, every {}, of the secondary task's g_k, eq. 3.6 as calcret.m: {} trials x 100 greedy steps), mean over {} runs x {} episodes (thesis: {}); replay updates per run.",
            worlds::eval_every(cfg),
            cfg.eval.trials,
            done_runs,
            cfg.episodes,
            scale
        ),
        &[
            "learner",
            "thesis G_e",
            "author reading G_e",
            "replay updates per run",
        ],
    );
    for (i, name) in r.names.iter().enumerate() {
        let thesis = match i {
            0 => th.ts.to_string(),
            3 => th.none.to_string(),
            1 | 2 => "figure only".into(),
            _ => th.settings[i - 4].to_string(),
        };
        comparison.push(vec![
            name.clone(),
            thesis,
            sig(r.ge_mean[i], 4),
            sig(r.updates[i], 3),
        ]);
    }
    comparison.push(vec![
        "difficulty ratio rho (share of behaviour episodes that reach T)".into(),
        th.rho.to_string(),
        sig(r.rho(), 3),
        format!("{} episodes", r.episodes_run),
    ]);
    Ok(ReportSection {
        id: id.into(),
        title: title.into(),
        computed: match target.world() {
            World::Navigation => COMPUTED,
            World::MountainCar => MOUNTAIN_CAR_COMPUTED,
        }
        .into(),
        runs: format!(
            "{} runs x {} episodes (thesis: {})",
            done_runs, cfg.episodes, scale
        ),
        comparison,
        tables: vec![],
        claims: r.claims(Reading::Author),
        figures: vec![r.write_figure(target, runs, dir)?],
        files: r.write_series(id, dir)?,
    })
}

/// The runs and agent of the mountain car with the author's replay
/// choices, before the memory settings: our world's episodes, step limit
/// and evaluation (F4.7's), the published strategies.
fn mountain_car_base(mode: Mode) -> (u32, AgentConfig) {
    let (runs, episodes, trials, every) = by_mode(mode, (2, 100, 20, 5), (50, 5000, 100, 25));
    let mut cfg = AgentConfig::new(worlds::learner(), 0.1, episodes, 2000);
    cfg.eval = EvalConfig {
        trials,
        steps: 100,
        schedule: EvalSchedule::Every(every),
    };
    cfg.replay = ReplayLearnerConfig::published_strategies(TOP_UP);
    (runs, cfg)
}

/// The runs and agent of F4.7-author: `mountain_car_base` with the
/// memory settings of Table 4.2 as published transition sequences.
pub fn mountain_car_config(mode: Mode) -> (u32, AgentConfig) {
    let (runs, cfg) = mountain_car_base(mode);
    (runs, with_settings(cfg))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_difference_changes_the_cell_and_ids_are_valid() {
        let cells = NAVIGATION_ABLATION.grid(Mode::Quick);
        let variants = &cells[0].1.config;
        assert_eq!(variants.len(), DIFFERENCES.len() + 1);
        for v in &variants[1..] {
            assert!(
                v.world != variants[0].world || v.config != variants[0].config,
                "{} changes nothing",
                v.variant
            );
            assert!(v.config.check().is_ok(), "{}", v.variant);
        }
        for (id, _) in &cells {
            assert_eq!(
                crate::reproduce::target::validate_cell_id(id),
                Ok(()),
                "{id}"
            );
        }
        for (id, _) in &super::super::f4_4::NAVIGATION_AUTHOR.grid(Mode::Full) {
            assert_eq!(
                crate::reproduce::target::validate_cell_id(id),
                Ok(()),
                "{id}"
            );
        }
    }

    #[test]
    fn the_mountain_car_ablation_switches_the_replay_differences_only() {
        let cells = MOUNTAIN_CAR_ABLATION.grid(Mode::Full);
        assert_eq!(cells.len() as u32, ABLATION_FULL_RUNS);
        let variants = &cells[0].1.config;
        let ids: Vec<&str> = variants.iter().map(|v| v.variant.as_str()).collect();
        assert_eq!(
            ids,
            [
                "author",
                "buffer-size",
                "replay-timing",
                "per-rule",
                "ts-sources",
                "ts-algorithm"
            ]
        );
        for v in variants {
            assert!(v.world.is_none(), "{}", v.variant);
            assert!(v.config.check().is_ok(), "{}", v.variant);
            assert_eq!(v.config.episodes, 5000);
        }
        // The base is F4.7-author's agent without the memory settings.
        let (_, full) = mountain_car_config(Mode::Full);
        assert_eq!(variants[0].config.replay[..], full.replay[..4]);
        // No world key in the cells of the mountain car.
        let json = serde_json::to_value(&cells[0].1).expect("json");
        assert!(json["config"][0].get("world").is_none());
    }

    #[test]
    fn navigation_ablation_cells_keep_their_world_key() {
        let cells = NAVIGATION_ABLATION.grid(Mode::Quick);
        let json = serde_json::to_value(&cells[0].1).expect("json");
        let expected = serde_json::to_value(NavWorldConfig::author()).expect("json");
        assert_eq!(json["config"][0]["world"], expected);
        let back: AblationCell = serde_json::from_value(json).expect("parse");
        assert_eq!(back, cells[0].1);
    }

    #[test]
    fn the_author_preset_is_the_published_code() {
        let (_, c) = author_config(Mode::Full);
        assert!(c.bootstrap_at_goal);
        assert_eq!(
            c.replay[0].strategy,
            ReplayConfig::StepSequences(StepSequenceParams::published())
        );
        assert_eq!(c.replay[1].budget, BudgetRule::TopUp(19_000));
        assert_eq!(NavWorldConfig::author().goal_radius, 1.0);
    }
}
