//! F4.4 with T4.1 (navigation) and F4.7 with T4.2 (mountain car): the
//! secondary task learned off policy with transition sequences, uniform,
//! prioritized and no replay at equal replay budgets, and G_e for each
//! memory setting (thesis Fig. 4.4 and 4.7, Tables 4.1 and 4.2). One target
//! type serves both worlds under both readings (F4.4, F4.4-author, F4.7,
//! F4.7-author).

use std::path::Path;

use rl_core::seed::Seed;

use agents::secondary::SecondaryOutput;
use agents::stats::{mean, min_max};
use agents::{AgentConfig, AgentError, EvalConfig, EvalSchedule};
use evobot_sim::nav_grid::NavWorldConfig;
use serde::{Deserialize, Serialize};

use super::learners::{LearnerRuns, column_name, learner_lines};
use super::worlds::{self, DEFAULT_MEMORY, Memory, World};
use crate::Error;
use crate::reproduce::figure::{LinePlot, write_figure};
use crate::reproduce::format::sig;
use crate::reproduce::report::report_error;
use crate::reproduce::table::Table;
use crate::reproduce::{Claim, FigureRef, MdTable, Mode, Reading, ReportSection};
use crate::targets::common::{Done, Experiment, RunCell, runs_at, write_series};

/// Table 4.1's and 4.2's settings beyond the default (mb = mt = 1000, nv = 50).
pub const SETTINGS: [Memory; 6] = [
    Memory {
        m_b: 10,
        m_t: 1000,
        n_v: 50,
    },
    Memory {
        m_b: 100,
        m_t: 1000,
        n_v: 50,
    },
    Memory {
        m_b: 1000,
        m_t: 10,
        n_v: 50,
    },
    Memory {
        m_b: 1000,
        m_t: 100,
        n_v: 50,
    },
    Memory {
        m_b: 1000,
        m_t: 1000,
        n_v: 10,
    },
    Memory {
        m_b: 1000,
        m_t: 1000,
        n_v: 100,
    },
];

/// The thesis's numbers for one world.
#[derive(Debug, Clone, Copy)]
pub struct Thesis {
    /// G_e with the default memory.
    pub ts: f64,
    /// G_e without replay.
    pub none: f64,
    /// G_e for each of [`SETTINGS`].
    pub settings: [f64; 6],
    /// The difficulty ratio rho.
    pub rho: f64,
    /// Runs x episodes of the thesis.
    pub scale: (u32, u32),
}

/// The F4.4 / T4.1 and F4.7 / T4.2 targets, each under one reading: the
/// thesis's (our worlds and Alg. 3-5 at equal budgets) or the author's
/// (the published replay, and for the navigation world the published world;
/// see [`super::author`]).
#[derive(Debug, Clone, Copy)]
pub struct ReplayTarget {
    id: &'static str,
    title: &'static str,
    figure: &'static str,
    world: World,
    reading: Reading,
    thesis: Thesis,
}

/// The thesis's Table 4.1 (and Fig. 4.4's rho).
const TABLE_4_1: Thesis = Thesis {
    ts: 2610.4,
    none: 122.9,
    settings: [1559.7, 2509.7, 1072.5, 1159.2, 2236.6, 2679.5],
    rho: 0.0065,
    scale: (50, 1000),
};

/// The thesis's Table 4.2 (and Fig. 4.7's rho).
const TABLE_4_2: Thesis = Thesis {
    ts: 229.9,
    none: 132.9,
    settings: [221.0, 225.1, 129.9, 190.5, 225.6, 228.4],
    rho: 0.0354,
    scale: (50, 5000),
};

/// F4.4 with T4.1: the navigation world.
pub const NAVIGATION: ReplayTarget = ReplayTarget {
    id: "F4.4",
    title: "navigation secondary task with transition-sequence, uniform, prioritized and no replay (Fig. 4.4) and G_e per memory setting (Table 4.1)",
    figure: "fig4_4.svg",
    world: World::Navigation,
    reading: Reading::Thesis,
    thesis: TABLE_4_1,
};

/// F4.7 with T4.2: the mountain car variant.
pub const MOUNTAIN_CAR: ReplayTarget = ReplayTarget {
    id: "F4.7",
    title: "mountain car secondary task with transition-sequence, uniform, prioritized and no replay (Fig. 4.7) and G_e per memory setting (Table 4.2)",
    figure: "fig4_7.svg",
    world: World::MountainCar,
    reading: Reading::Thesis,
    thesis: TABLE_4_2,
};

/// F4.4 with T4.1 under the author's reading: the published world and
/// replay ([`super::author::navigation_config`]).
pub const NAVIGATION_AUTHOR: ReplayTarget = ReplayTarget {
    id: "F4.4-author",
    title: "F4.4 / Table 4.1 under the author's reading: transition-sequence, uniform, prioritized and no replay as the published code runs them",
    figure: "fig4_4_author.svg",
    world: World::Navigation,
    reading: Reading::Author,
    thesis: TABLE_4_1,
};

/// F4.7 with T4.2 under the author's replay choices: there is no published
/// mountain-car code, so the world, its tasks and its evaluation stay
/// ours, and only the replay is the published one
/// ([`super::author::mountain_car_config`]).
pub const MOUNTAIN_CAR_AUTHOR: ReplayTarget = ReplayTarget {
    id: "F4.7-author",
    title: "F4.7 / Table 4.2 with the author's replay choices (our mountain car: no published code)",
    figure: "fig4_7_author.svg",
    world: World::MountainCar,
    reading: Reading::Author,
    thesis: TABLE_4_2,
};

impl ReplayTarget {
    fn config(&self, mode: Mode) -> (u32, AgentConfig) {
        match (self.reading, self.world) {
            (Reading::Author, World::Navigation) => super::author::navigation_config(mode),
            (Reading::Author, World::MountainCar) => super::author::mountain_car_config(mode),
            (Reading::Thesis, _) => self.thesis_config(mode),
        }
    }

    fn thesis_config(&self, mode: Mode) -> (u32, AgentConfig) {
        // The mountain car runs 5000 episodes in the thesis; evaluating all
        // eleven learners after every one of them would cost 5.5e8 greedy
        // steps per run, so its full mode evaluates every 25th episode.
        let (runs, episodes, trials, every, max_steps) = match (mode, self.world) {
            (Mode::Quick, World::Navigation) => (3, 150, 20, 1, 1000),
            (Mode::Full, World::Navigation) => (50, 1000, 100, 1, 1000),
            (Mode::Quick, World::MountainCar) => (2, 100, 20, 5, 2000),
            (Mode::Full, World::MountainCar) => (50, 5000, 100, 25, 2000),
        };
        let mut cfg = AgentConfig::new(worlds::learner(), 0.1, episodes, max_steps);
        cfg.eval = EvalConfig {
            trials,
            steps: 100,
            schedule: EvalSchedule::Every(every),
        };
        cfg.replay = worlds::secondary_learners(100_000, &SETTINGS, true);
        (runs, cfg)
    }

    /// The world of the author's reading's navigation cells (the published
    /// one); `None` for our worlds.
    fn world_point(&self) -> (String, WorldPoint) {
        match (self.reading, self.world) {
            (Reading::Author, World::Navigation) => (
                "variant=author".into(),
                WorldPoint {
                    variant: Some("author".into()),
                    world: Some(NavWorldConfig::author()),
                },
            ),
            _ => (String::new(), WorldPoint::default()),
        }
    }

    /// The thesis's numbers for this world.
    pub(super) fn thesis_numbers(&self) -> &Thesis {
        &self.thesis
    }

    /// The world.
    pub(super) fn world(&self) -> World {
        self.world
    }

    /// The report's id, title and figure file.
    pub(super) fn names(&self) -> (&'static str, &'static str, &'static str) {
        (self.id, self.title, self.figure)
    }
}

/// Where a run happens: our world of the target (no keys), or, for the
/// author's reading of the navigation experiment, the published world
/// (the keys `variant` and `world`, as the cells of F4.4-author have always
/// had them).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct WorldPoint {
    /// `author` for the published world.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub variant: Option<String>,
    /// The navigation world, if not our world of the target.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub world: Option<NavWorldConfig>,
}

/// One cell: a run.
pub type Cell = RunCell<AgentConfig, WorldPoint>;

/// G_e: the mean of the evaluated returns.
fn ge(v: &[f64]) -> f64 {
    mean(v.iter().copied())
}

impl Experiment for ReplayTarget {
    type Cell = Cell;
    type Output = SecondaryOutput;
    type RunError = AgentError;

    fn id(&self) -> &'static str {
        self.id
    }

    fn title(&self) -> &'static str {
        self.title
    }

    fn reading(&self) -> Option<Reading> {
        Some(self.reading)
    }

    fn grid(&self, mode: Mode) -> Vec<(String, Cell)> {
        let (runs, cfg) = self.config(mode);
        let (prefix, point) = self.world_point();
        runs_at(prefix, runs, point, |_| cfg.clone()).collect()
    }

    fn run(&self, cell: &Cell, seed: Seed) -> Result<SecondaryOutput, AgentError> {
        match &cell.point.world {
            Some(w) => worlds::run_secondary_in(w, &cell.config, seed),
            None => worlds::run_secondary(self.world, &cell.config, seed),
        }
    }

    fn section(&self, mode: Mode, done: &[Done<Self>], dir: &Path) -> Result<ReportSection, Error> {
        let (runs, cfg) = self.config(mode);
        let outs: Vec<&SecondaryOutput> = done.iter().map(|(_, o)| o).collect();
        let r = Replayed::collect(&outs, &cfg).map_err(report_error(self.id))?;
        if self.reading == Reading::Author {
            return super::author::replay_section(self, &r, &cfg, runs, dir);
        }
        let th = self.thesis;
        Ok(ReportSection {
            id: self.id().into(),
            title: self.title().into(),
            computed: self.computed(&cfg),
            runs: format!(
                "{runs} runs x {} episodes (thesis: {} x {})",
                cfg.episodes, th.scale.0, th.scale.1
            ),
            comparison: r.comparison(&th, runs, &cfg),
            tables: vec![],
            claims: r.claims(Reading::Thesis),
            figures: vec![r.write_figure(self, runs, dir)?],
            files: r.write_series(self.id, dir)?,
        })
    }
}

impl ReplayTarget {
    /// The world, the learners and how they share the replay budget.
    fn computed(&self, cfg: &AgentConfig) -> String {
        format!(
            "The ch. 4 {} (docs/thesis-map.md), primary task B learned by Q-learning with an \
             eps-greedy behaviour (eps {}), alpha {}, gamma {}; the secondary task T learned off policy from \
             the same transitions by Q-learning plus replay. All learners of a run see one behaviour stream; at \
             each episode end the default transition-sequence learner (mb = mt = {}, nv = {}, tau 1) replays its \
             libraries in full (Alg. 5) and uniform and prioritized replay (exponent 1, buffers of {}) get exactly \
             as many updates; the other memory settings replay in full, and one more learner replays the \
             default libraries last transition first (not the thesis's order). Episodes end at B or after {} steps. \
             rho is the share of behaviour episodes that reach T (the thesis's \"executed behavior policies\"); \
             the share of steps is shown too. Where ours differs from the thesis's, secondary rewards are \
             correspondingly rarer or more frequent than in the thesis.",
            match self.world {
                World::Navigation => "navigation world",
                World::MountainCar => "mountain car variant",
            },
            cfg.epsilon,
            cfg.learner.alpha,
            cfg.learner.gamma,
            DEFAULT_MEMORY.m_b,
            DEFAULT_MEMORY.n_v,
            worlds::buffer_capacity(cfg),
            cfg.max_steps
        )
    }
}

/// What the runs of one world measured, per learner (in the order of the
/// configuration's learners) and for the behaviour.
pub(super) struct Replayed {
    /// The learners' names.
    pub(super) names: Vec<String>,
    /// Runs.
    pub(super) runs: usize,
    /// Per learner, G_e averaged over the runs.
    pub(super) ge_mean: Vec<f64>,
    /// Per learner, the mean learning curve.
    pub(super) curve: Vec<Vec<f64>>,
    /// The episodes at which the curves were evaluated.
    pub(super) episodes_axis: Vec<f64>,
    /// Per learner, the mean replay updates per run.
    pub(super) updates: Vec<f64>,
    /// Behaviour steps in all, and those that reached T.
    pub(super) steps: u64,
    pub(super) hits: u64,
    /// Behaviour episodes that reached T, and episodes in all.
    pub(super) hit_episodes: u64,
    pub(super) episodes_run: u64,
}

impl Replayed {
    pub(super) fn collect(outs: &[&SecondaryOutput], cfg: &AgentConfig) -> Result<Self, String> {
        let names: Vec<String> = cfg.replay.iter().map(|l| l.name.clone()).collect();
        if outs.is_empty() {
            return Err("no cells".into());
        }
        let n = names.len();
        if let Some(bad) = outs
            .iter()
            .find(|o| o.returns.len() != n || o.updates.len() != n)
        {
            let learners = bad.returns.len();
            return Err(format!("a cell has {learners} learners, expected {n}"));
        }
        let runs = LearnerRuns {
            returns: outs.iter().map(|o| o.returns.as_slice()).collect(),
            updates: outs.iter().map(|o| o.updates.as_slice()).collect(),
        };
        // G_e per learner per run, and the mean curve per learner.
        let ge_mean = (0..n)
            .map(|i| {
                let per_run: Vec<f64> = outs.iter().map(|o| ge(&o.returns[i])).collect();
                ge(&per_run)
            })
            .collect();
        let evals = outs.iter().map(|o| o.returns[0].len()).min().unwrap_or(0);
        Ok(Replayed {
            ge_mean,
            curve: runs.mean_curves(n),
            episodes_axis: (1..=evals)
                .map(|e| (e * worlds::eval_every(cfg) as usize) as f64)
                .collect(),
            updates: runs.mean_updates(n),
            steps: outs.iter().map(|o| o.steps).sum(),
            hits: outs.iter().map(|o| o.secondary_hits).sum(),
            hit_episodes: outs.iter().map(|o| o.secondary_episodes).sum(),
            episodes_run: outs.len() as u64 * u64::from(cfg.episodes),
            runs: outs.len(),
            names,
        })
    }

    /// Tables 4.1 / 4.2: the thesis's G_e beside ours, replay updates, and
    /// the difficulty ratio rho.
    fn comparison(&self, th: &Thesis, runs: u32, cfg: &AgentConfig) -> MdTable {
        let mut comparison = MdTable::new(
            format!(
                "G_e (mean over the evaluated episodes, every {}, of the secondary task's g_k, eq. 3.6 with {} trials x {} greedy steps), mean over {runs} runs x {} episodes (thesis: {} x {}, every episode), and replay updates per run.",
                worlds::eval_every(cfg),
                cfg.eval.trials,
                cfg.eval.steps,
                cfg.episodes,
                th.scale.0,
                th.scale.1
            ),
            &["learner", "thesis G_e", "our G_e", "replay updates per run"],
        );
        let thesis: Vec<Option<f64>> = [Some(th.ts), None, None, Some(th.none)]
            .into_iter()
            .chain(th.settings.iter().map(|g| Some(*g)))
            .chain([None])
            .collect();
        for (i, name) in self.names.iter().enumerate() {
            comparison.push(vec![
                name.clone(),
                match (thesis[i], i) {
                    (Some(g), _) => g.to_string(),
                    (None, 1 | 2) => "figure only".into(),
                    (None, _) => "not in the thesis".into(),
                },
                sig(self.ge_mean[i], 4),
                sig(self.updates[i], 3),
            ]);
        }
        let (steps, hits) = (self.steps, self.hits);
        comparison.push(vec![
            "difficulty ratio rho, per episode (share of behaviour episodes that reach T; the thesis's reading)".into(),
            th.rho.to_string(),
            if self.hit_episodes == 0 && hits > 0 {
                "not recorded in these cells".into()
            } else {
                sig(self.hit_episodes as f64 / self.episodes_run.max(1) as f64, 3)
            },
            format!("{} episodes", self.episodes_run),
        ]);
        comparison.push(vec![
            "share of behaviour steps that reach T".into(),
            "not in the thesis".into(),
            sig(hits as f64 / steps.max(1) as f64, 3),
            format!("{steps} steps"),
        ]);
        comparison
    }

    /// The difficulty ratio rho: the share of behaviour episodes that
    /// reached T.
    pub(super) fn rho(&self) -> f64 {
        self.hit_episodes as f64 / self.episodes_run.max(1) as f64
    }

    /// TS beats the other replays, uniform ~ prioritized, replay beats none,
    /// m_t matters and n_v does not; under `reading` (the author's
    /// statements say so).
    pub(super) fn claims(&self, reading: Reading) -> Vec<Claim> {
        let said = |s: &str| match reading {
            Reading::Thesis => s.to_string(),
            Reading::Author => format!("{s} (author's reading)"),
        };
        let g = &self.ge_mean;
        let (ts, uni, per, none) = (g[0], g[1], g[2], g[3]);
        // If no learner ever did better than a learner that never saw the
        // goal, "equivalent" and "no influence" would hold vacuously: such
        // runs support no claim, and the verdicts say NOT HELD.
        let learned = g.iter().any(|&x| x > none);
        let close = learned && (uni - per).abs() <= 0.2 * uni.abs().max(per.abs()).max(1.0);
        let (lo, hi) = min_max([g[8], ts, g[9]]);
        vec![
            Claim::new(
                match reading {
                    Reading::Thesis => "transition sequences accumulate higher secondary returns than the other replay approaches at the same number of replay updates".to_string(),
                    Reading::Author => said("transition sequences accumulate higher secondary returns than the other replay approaches"),
                },
                "G_e(TS) exceeds G_e(uniform) and G_e(prioritized)",
                ts > uni && ts > per,
                format!(
                    "TS {} / uniform {} / prioritized {}",
                    sig(ts, 4),
                    sig(uni, 4),
                    sig(per, 4)
                ),
            ),
            Claim::new(
                said("uniform and prioritized replay are nearly equivalent"),
                "some learner beats no replay, and their G_e differ by at most 20 % of the larger",
                close,
                format!("uniform {} / prioritized {}", sig(uni, 4), sig(per, 4)),
            ),
            Claim::new(
                said("every replay approach beats Q-learning without replay"),
                "G_e of TS, uniform and prioritized each exceed G_e without replay",
                ts > none && uni > none && per > none,
                format!("none {}", sig(none, 4)),
            ),
            Claim::new(
                said("performance is most sensitive to m_t: larger m_t, higher returns"),
                "G_e(mt = 10) < G_e(mt = 100) < G_e(mt = 1000)",
                g[6] < g[7] && g[7] < ts,
                format!(
                    "mt 10 / 100 / 1000: {} / {} / {}",
                    sig(g[6], 4),
                    sig(g[7], 4),
                    sig(ts, 4)
                ),
            ),
            Claim::new(
                said("n_v has no noticeable influence"),
                "some learner beats no replay, and G_e for nv = 10, 50, 100 lie within 15 % of each other",
                learned && hi - lo <= 0.15 * hi.abs().max(1.0),
                format!(
                    "nv 10 / 50 / 100: {} / {} / {}",
                    sig(g[8], 4),
                    sig(ts, 4),
                    sig(g[9], 4)
                ),
            ),
        ]
    }

    /// `secondary_returns.csv` and `.json`: every learner's mean curve.
    pub(super) fn write_series(&self, target: &str, dir: &Path) -> Result<Vec<String>, Error> {
        let mut columns: Vec<(String, Vec<f64>)> =
            vec![("episode".into(), self.episodes_axis.clone())];
        for (name, curve) in self.names.iter().zip(&self.curve) {
            columns.push((column_name(name), curve.clone()));
        }
        write_series(
            target,
            dir,
            "secondary_returns",
            Table::from_named_columns(&columns),
        )
    }

    /// Fig. 4.4 / 4.7: the mean curves of the four compared strategies.
    pub(super) fn write_figure(
        &self,
        target: &ReplayTarget,
        runs: u32,
        dir: &Path,
    ) -> Result<FigureRef, Error> {
        let (title, caption) = match target.reading {
            Reading::Thesis => (
                format!("{}: secondary returns", target.id),
                format!(
                    "secondary task's g_k per episode, mean over {runs} runs, at equal replay budgets"
                ),
            ),
            Reading::Author => (
                format!("{}, author's reading: secondary returns", target.id),
                format!(
                    "secondary task's g_k per episode under the author's reading, mean over {runs} runs"
                ),
            ),
        };
        let plot = LinePlot::new(
            title,
            "episode",
            "average secondary return g_k",
            learner_lines(&self.names[..4], &self.curve[..4], &self.episodes_axis),
        );
        write_figure(dir, target.figure, caption, &[plot], (720, 460))
    }
}
