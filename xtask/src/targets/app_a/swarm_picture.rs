//! A.swarm: a picture of a swarm run (issue 12): many simulated EvoBots
//! (`evobot_sim::swarm`) wander in one arena with walls and obstacles, and
//! the figure shows each robot's trajectory in its own hue, its start and
//! end poses, as a static SVG and as an animated one (SMIL, one moving and
//! turning body per robot).
//!
//! The thesis has no such figure (appendix A describes the EvoBot platform
//! and its multi-robot experiments, Figs. A.5-A.6, with 2-6 robots); the
//! target is the picture issue 12 asks for, and it checks what the picture
//! should show from the run itself, at every step: no two bodies overlap
//! (while some do touch), every body stays in the free space, every robot
//! moves, the swarm spreads over the arena, and the same seed gives the
//! same trajectories on 1 and 2 threads.
//!
//! The controller ([`Wander`]) is a seeded random walk with the firmware
//! robot's reflexes, close to FA.6's exploration without the EKF (that one
//! is private to FA.6 and drives the robots through the EKF's slip test):
//! drive straight for a random time, turn in place away from what the
//! front IR sensors see (or to a random side) until they see nothing near,
//! and back off when the body is blocked (in the swarm a blocked robot's
//! treads slip; FA.6 reads that from its filter, here the simulator's flag
//! stands in for it). The rules that keep robots from being trapped were
//! found by running it: see [`Wander::command`].
//!
//! The figures are SVG written here (plotters draws no animation): paths
//! simplified by [`decimate`] (Ramer-Douglas-Peucker), drawn with exact
//! relative path data ([`path_data`]), one hue per robot
//! ([`robot_colour`]), the animation's keyframes evenly spaced in time
//! ([`frame_indices`], [`frame_stride`]).
//!
//! Regenerate the README's copies (`docs/img/swarm.svg`,
//! `docs/img/swarm_animated.svg`, quick mode, root seed 1):
//!
//! ```text
//! cargo xtask reproduce --only A.swarm --out target/swarm-picture
//! cp target/swarm-picture/A.swarm/swarm*.svg docs/img/
//! ```

use std::fmt::Write as _;
use std::path::Path;

use agents::stats::mean;
use evobot_sim::evobot::arena::{Arena, Obstacle};
use evobot_sim::geometry::{Circle, Rect, Vec2};
use evobot_sim::robot_arena::RobotArenaLayout;
use evobot_sim::swarm::{Swarm, SwarmParams};
use rand::RngExt;
use rl_core::seed::{RlRng, Seed};
use serde::{Deserialize, Serialize};

use crate::Error;
use crate::reproduce::format::{percent, sig};
use crate::reproduce::table::Table;
use crate::reproduce::{Claim, FigureRef, MdTable, Mode, ReportSection, write_file};
use crate::targets::common::{Done, Experiment, RunCell, by_mode, runs_at, write_series};

/// The target's id.
pub const ID: &str = "A.swarm";

/// A gap below this (mm) between two bodies counts as contact.
pub const CONTACT_MM: f64 = 1.0;
/// Two bodies closer than `2 r - OVERLAP_TOLERANCE_MM` overlap (a
/// nanometre of floating-point slack on touching bodies).
pub const OVERLAP_TOLERANCE_MM: f64 = 1e-6;
/// Side of the cells of the coverage grid, mm.
pub const COVERAGE_CELL_MM: f64 = 100.0;
/// Every robot's path must be at least this share of what it would drive
/// at its forward speed, unobstructed, in the run.
pub const MIN_PATH_SHARE: f64 = 0.1;
/// The swarm must visit at least this share of the coverage cells a body
/// centre can occupy.
pub const MIN_COVERAGE: f64 = 0.5;
/// Most poses a run records (robots x recorded steps), 24 MB of poses.
pub const MAX_RECORDED_POSES: u64 = 1_000_000;
/// Width of the figures, px.
const WIDTH_PX: f64 = 640.0;

/// The arena the swarm runs in.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Layout {
    /// The 1.8 m x 1.8 m arena of Fig. 5.10 with its two wall boxes
    /// (`RobotArenaLayout::thesis`).
    Fig510,
    /// A square hall of `side_mm`: Fig. 5.10's two boxes scaled to it and
    /// three posts of 100 mm radius.
    Hall {
        /// Side, mm.
        side_mm: f64,
    },
}

impl Layout {
    /// The arena: walls and obstacles.
    pub fn arena(self) -> Result<Arena, rl_core::ParamError> {
        match self {
            Layout::Fig510 => Ok(RobotArenaLayout::thesis().arena),
            Layout::Hall { side_mm: s } => {
                let k = s / Arena::THESIS_SIDE_MM;
                let post = |x: f64, y: f64| Obstacle::Disc(Circle::new(x * s, y * s, 100.0));
                Arena::new(s, s)?
                    .with_obstacle(Obstacle::Box(Rect::new(
                        600.0 * k,
                        0.0,
                        700.0 * k,
                        700.0 * k,
                    )))?
                    .with_obstacle(Obstacle::Box(Rect::new(
                        1100.0 * k,
                        1000.0 * k,
                        s,
                        1100.0 * k,
                    )))?
                    .with_obstacle(post(0.2, 0.75))?
                    .with_obstacle(post(0.5, 0.45))?
                    .with_obstacle(post(0.8, 0.3))
            }
        }
    }

    /// A name for titles and captions.
    pub fn describe(self) -> String {
        match self {
            Layout::Fig510 => "the Fig. 5.10 arena, 1.8 m x 1.8 m".into(),
            Layout::Hall { side_mm } => format!(
                "a {} m x {} m hall",
                sig(side_mm / 1000.0, 2),
                sig(side_mm / 1000.0, 2)
            ),
        }
    }
}

/// The random walk's constants.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct WanderParams {
    /// Tread speed driving straight (and backing off), mm/s (100).
    pub forward_mm_s: i32,
    /// Tread speed turning in place, mm/s (70).
    pub turn_mm_s: i32,
    /// Turn when the centre IR sensor reads this close, mm (280; readings
    /// are 170-708 mm or -1 for nothing). Above the firmware's obstacle
    /// stop (270 mm on the centre sensor): a robot the firmware stops must
    /// not go on "driving straight" until its leg ends.
    pub avoid_centre_mm: i32,
    /// Turn away when a side IR sensor reads this close, mm (200).
    pub avoid_side_mm: i32,
    /// A turn lasts uniformly this long, s (0.3 to 1.2).
    pub turn_s: (f64, f64),
    /// A straight leg lasts at most uniformly this long, s (1 to 5).
    pub straight_s: (f64, f64),
    /// How long to back off when blocked, s (0.5).
    pub back_s: f64,
}

impl Default for WanderParams {
    fn default() -> Self {
        WanderParams {
            forward_mm_s: 100,
            turn_mm_s: 70,
            avoid_centre_mm: 280,
            avoid_side_mm: 200,
            turn_s: (0.3, 1.2),
            straight_s: (1.0, 5.0),
            back_s: 0.5,
        }
    }
}

/// What a wandering robot is doing, until when (s).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Leg {
    /// Driving straight.
    Straight {
        /// End of the leg, s.
        until_s: f64,
    },
    /// Turning in place, to the left (counter-clockwise) or right.
    Turn {
        /// End of the turn, s.
        until_s: f64,
        /// Counter-clockwise.
        left: bool,
    },
    /// Backing off.
    Back {
        /// End of the manoeuvre, s.
        until_s: f64,
    },
}

/// The wandering controller of a whole swarm: each robot's [`Leg`] and one
/// seeded stream for every draw (drawn in robot order, so a run is a
/// function of its seed).
#[derive(Debug, Clone)]
pub struct Wander {
    params: WanderParams,
    legs: Vec<Leg>,
    rng: RlRng,
}

impl Wander {
    /// `robots` walkers, all starting a straight leg that ends at once.
    pub fn new(params: WanderParams, robots: usize, seed: Seed) -> Self {
        Wander {
            params,
            legs: vec![Leg::Straight { until_s: 0.0 }; robots],
            rng: seed.rng(),
        }
    }

    /// Robot `i`'s current leg.
    pub fn leg(&self, i: usize) -> Option<Leg> {
        self.legs.get(i).copied()
    }

    fn uniform(&mut self, (lo, hi): (f64, f64)) -> f64 {
        lo + (hi - lo) * self.rng.random::<f64>()
    }

    /// Robot `i`'s wheel set-points `(left, right)`, mm/s, at time `t_s`
    /// from its front IR readings `[left, centre, right]` (mm, -1 for
    /// nothing) and whether its body was blocked in the last step; `None`
    /// for an unknown robot.
    ///
    /// Three rules came from runs where robots got stuck: the centre
    /// threshold sits above the firmware's obstacle stop (else the firmware
    /// halts a robot that still thinks it drives straight); a turn lasts
    /// until no sensor sees anything near (else a robot in a corner turns
    /// back and forth); only a straight leg backs off when blocked (else
    /// the motors' lag after a change of leg reads as a new block and a
    /// robot between two others backs for ever).
    pub fn command(
        &mut self,
        i: usize,
        t_s: f64,
        ir_mm: [i32; 3],
        blocked: bool,
    ) -> Option<(i32, i32)> {
        let p = self.params;
        let near = |mm: i32, limit: i32| mm > 0 && mm <= limit;
        let [left, centre, right] = ir_mm;
        let (left, right) = (near(left, p.avoid_side_mm), near(right, p.avoid_side_mm));
        let sees = left || right || near(centre, p.avoid_centre_mm);
        let leg = match *self.legs.get(i)? {
            // Only a straight leg backs off: right after a change of leg
            // the motors still run on (the speed loop's lag) and a robot
            // that starts a turn may still be pushing, which is no reason
            // to back again (that loop can pin a robot between two others).
            Leg::Straight { .. } if blocked => Leg::Back {
                until_s: t_s + p.back_s,
            },
            Leg::Back { until_s } if t_s >= until_s => Leg::Turn {
                until_s: t_s + self.uniform(p.turn_s),
                left: self.rng.random::<bool>(),
            },
            Leg::Straight { until_s } if sees || t_s >= until_s => {
                // Away from a side that sees something, else at random.
                let turn_left = if left {
                    false
                } else if right {
                    true
                } else {
                    self.rng.random::<bool>()
                };
                Leg::Turn {
                    until_s: t_s + self.uniform(p.turn_s),
                    left: turn_left,
                }
            }
            // A turn goes on while a sensor still sees something near, so
            // a robot in a corner turns until it faces out of it.
            Leg::Turn { until_s, .. } if t_s >= until_s && !sees => Leg::Straight {
                until_s: t_s + self.uniform(p.straight_s),
            },
            leg => leg,
        };
        self.legs[i] = leg;
        Some(match leg {
            Leg::Straight { .. } => (p.forward_mm_s, p.forward_mm_s),
            Leg::Turn { left: true, .. } => (-p.turn_mm_s, p.turn_mm_s),
            Leg::Turn { left: false, .. } => (p.turn_mm_s, -p.turn_mm_s),
            Leg::Back { .. } => (-p.forward_mm_s, -p.forward_mm_s),
        })
    }
}

/// One run's settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Config {
    /// Robots, scattered uniformly over the free space.
    pub robots: usize,
    /// Length, s.
    pub seconds: f64,
    /// Swarm step, ms (50: the firmware's speed loop).
    pub dt_ms: u32,
    /// Keep the poses of every `record_every`-th step.
    pub record_every: u32,
    /// Where.
    pub layout: Layout,
    /// The controller.
    pub wander: WanderParams,
    /// Most `(x, y, heading)` keyframes of all robots in the animated
    /// figure (each about 14 bytes of SVG).
    pub keyframes: usize,
}

impl Config {
    /// Quick mode: 24 robots, 60 s in the Fig. 5.10 arena (about 8
    /// robots per square metre of free floor; the bodies cover 9 % of it).
    pub fn quick() -> Self {
        Config {
            robots: 24,
            seconds: 60.0,
            dt_ms: 50,
            record_every: 2,
            layout: Layout::Fig510,
            wander: WanderParams::default(),
            keyframes: 8000,
        }
    }

    /// Full mode: 300 robots, 120 s in a 6 m hall (the same density; above
    /// 256 robots the swarm steps in parallel, so the thread check means
    /// something).
    pub fn full() -> Self {
        Config {
            robots: 300,
            seconds: 120.0,
            record_every: 10,
            layout: Layout::Hall { side_mm: 6000.0 },
            keyframes: 60_000,
            ..Config::quick()
        }
    }

    /// Steps of the run.
    pub fn steps(&self) -> u64 {
        (self.seconds * 1000.0 / f64::from(self.dt_ms.max(1))).round() as u64
    }

    fn dt_s(&self) -> f64 {
        f64::from(self.dt_ms) / 1000.0
    }
}

/// One cell.
pub type Cell = RunCell<Config>;

/// Why a run failed.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The swarm refused a setup or a step.
    #[error(transparent)]
    Swarm(#[from] evobot_sim::swarm::SwarmError),
    /// The arena could not be built.
    #[error(transparent)]
    Param(#[from] rl_core::ParamError),
    /// A thread pool for the thread check could not be built.
    #[error("thread pool: {0}")]
    Pool(#[from] rayon::ThreadPoolBuildError),
    /// A setting that cannot make a run.
    #[error("bad configuration: {0}")]
    Config(&'static str),
}

/// What the checks measured over every step of a run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Checks {
    /// Steps run.
    pub steps: u64,
    /// Robot pairs times steps examined.
    pub pair_steps: u64,
    /// Pair-steps where two bodies overlapped.
    pub overlaps: u64,
    /// Pair-steps where two bodies touched (gap below [`CONTACT_MM`]).
    pub contacts: u64,
    /// Smallest gap between two bodies at any step, mm (negative: overlap).
    pub min_gap_mm: f64,
    /// Robot-steps with a body outside the free space (beyond a wall or in
    /// an obstacle).
    pub outside: u64,
    /// Smallest distance from a body to a wall at any step, mm.
    pub min_wall_clearance_mm: f64,
    /// Robot-steps in which a body was blocked.
    pub blocked_robot_steps: u64,
    /// Each robot's path length (sum of its per-step displacements), mm.
    pub path_mm: Vec<f64>,
    /// Each robot's largest distance from its start, mm.
    pub excursion_mm: Vec<f64>,
    /// Share of the coverage cells a body centre can occupy that some
    /// robot's centre entered.
    pub coverage: f64,
    /// Whether the run on a 1-thread and on a 2-thread pool gave the same
    /// trajectories bit for bit.
    pub threads_identical: bool,
}

/// What a run keeps.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Output {
    /// The cell's seed (shown in the figure's title).
    pub seed: u64,
    /// The robots' body radius, mm.
    pub body_radius_mm: f64,
    /// Time between recorded poses, s.
    pub sample_dt_s: f64,
    /// Each robot's recorded poses `[x mm, y mm, heading rad]` (heading not
    /// wrapped), from its start; rounded to 0.1 mm and 1e-4 rad.
    pub tracks: Vec<Vec<[f64; 3]>>,
    /// The checks.
    pub checks: Checks,
}

/// The smallest gap, the overlaps and the contacts among bodies of radius
/// `r` at `centres` (every pair, independently of the simulator's grid).
pub fn pair_gaps(centres: &[Vec2], r: f64) -> (f64, u64, u64) {
    let (mut min_gap, mut overlaps, mut contacts) = (f64::INFINITY, 0, 0);
    for (i, a) in centres.iter().enumerate() {
        for b in &centres[i + 1..] {
            let gap = a.distance(*b) - 2.0 * r;
            min_gap = min_gap.min(gap);
            overlaps += u64::from(gap < -OVERLAP_TOLERANCE_MM);
            contacts += u64::from(gap < CONTACT_MM);
        }
    }
    (min_gap, overlaps, contacts)
}

/// Accumulates [`Checks`] step by step.
struct Checker {
    r: f64,
    arena: Arena,
    checks: Checks,
    last: Vec<Vec2>,
    start: Vec<Vec2>,
    /// Coverage cells: `None` where no body centre fits, else visited.
    cells: Vec<Option<bool>>,
    columns: usize,
}

impl Checker {
    fn new(arena: &Arena, r: f64, start: Vec<Vec2>) -> Self {
        let columns = (arena.width() / COVERAGE_CELL_MM).ceil() as usize;
        let rows = (arena.height() / COVERAGE_CELL_MM).ceil() as usize;
        let cells = (0..rows * columns)
            .map(|k| {
                let c = Vec2::new(
                    ((k % columns) as f64 + 0.5) * COVERAGE_CELL_MM,
                    ((k / columns) as f64 + 0.5) * COVERAGE_CELL_MM,
                );
                arena.body_is_free(c, r).then_some(false)
            })
            .collect();
        let n = start.len();
        let mut checker = Checker {
            r,
            arena: arena.clone(),
            checks: Checks {
                steps: 0,
                pair_steps: 0,
                overlaps: 0,
                contacts: 0,
                min_gap_mm: f64::INFINITY,
                outside: 0,
                min_wall_clearance_mm: f64::INFINITY,
                blocked_robot_steps: 0,
                path_mm: vec![0.0; n],
                excursion_mm: vec![0.0; n],
                coverage: 0.0,
                threads_identical: false,
            },
            last: start.clone(),
            start,
            cells,
            columns,
        };
        checker.visit();
        checker
    }

    fn visit(&mut self) {
        for c in &self.last {
            let (col, row) = (
                (c.x / COVERAGE_CELL_MM).floor(),
                (c.y / COVERAGE_CELL_MM).floor(),
            );
            if col >= 0.0 && row >= 0.0 && (col as usize) < self.columns {
                if let Some(Some(v)) = self
                    .cells
                    .get_mut(row as usize * self.columns + col as usize)
                {
                    *v = true;
                }
            }
        }
    }

    fn observe(&mut self, swarm: &Swarm) -> Result<(), RunError> {
        let now: Vec<Vec2> = swarm.poses().iter().map(|p| Vec2::new(p.x, p.y)).collect();
        let ch = &mut self.checks;
        ch.steps += 1;
        let n = now.len() as u64;
        ch.pair_steps += n * n.saturating_sub(1) / 2;
        let (gap, overlaps, contacts) = pair_gaps(&now, self.r);
        ch.min_gap_mm = ch.min_gap_mm.min(gap);
        ch.overlaps += overlaps;
        ch.contacts += contacts;
        let (w, h) = (self.arena.width(), self.arena.height());
        for (i, c) in now.iter().enumerate() {
            ch.outside += u64::from(!self.arena.body_is_free(*c, self.r));
            let wall = (c.x).min(c.y).min(w - c.x).min(h - c.y) - self.r;
            ch.min_wall_clearance_mm = ch.min_wall_clearance_mm.min(wall);
            ch.blocked_robot_steps += u64::from(swarm.is_blocked(i)?);
            ch.path_mm[i] += c.distance(self.last[i]);
            ch.excursion_mm[i] = ch.excursion_mm[i].max(c.distance(self.start[i]));
        }
        self.last = now;
        self.visit();
        Ok(())
    }

    fn finish(mut self) -> Checks {
        let free = self.cells.iter().filter(|c| c.is_some()).count();
        let visited = self.cells.iter().filter(|c| **c == Some(true)).count();
        self.checks.coverage = if free == 0 {
            0.0
        } else {
            visited as f64 / free as f64
        };
        self.checks
    }
}

/// Every robot's full-precision poses at every recorded step, and the
/// checks (without the thread check).
type Simulated = (Vec<Vec<[f64; 3]>>, Checks, f64);

fn simulate(c: &Config, seed: Seed) -> Result<Simulated, RunError> {
    if c.dt_ms == 0 || c.record_every == 0 || c.seconds.is_nan() || c.seconds <= 0.0 {
        return Err(RunError::Config(
            "dt_ms, record_every and seconds must be positive",
        ));
    }
    // The recorded poses are the run's only allocation that grows with
    // its length: bound it before stepping.
    let samples = (c.steps() / u64::from(c.record_every) + 1).saturating_mul(c.robots as u64);
    if samples > MAX_RECORDED_POSES {
        return Err(RunError::Config(
            "robots x recorded steps exceeds MAX_RECORDED_POSES",
        ));
    }
    let arena = c.layout.arena()?;
    let mut swarm = Swarm::new(SwarmParams::default(), arena.clone(), seed.child("swarm"))?;
    swarm.scatter(c.robots, &mut seed.child("place").rng())?;
    let r = swarm.params().robot.body_radius_mm;
    let mut wander = Wander::new(c.wander, c.robots, seed.child("wander"));
    let pose = |p: &evobot_sim::evobot::kinematics::Pose| [p.x, p.y, p.theta];
    let mut tracks: Vec<Vec<[f64; 3]>> = swarm.poses().iter().map(|p| vec![pose(p)]).collect();
    let start = swarm.poses().iter().map(|p| Vec2::new(p.x, p.y)).collect();
    let mut checker = Checker::new(&arena, r, start);
    for k in 1..=c.steps() {
        let t = swarm.time_s();
        for i in 0..c.robots {
            let (left, right) = wander
                .command(i, t, swarm.ir_mm(i)?, swarm.is_blocked(i)?)
                .ok_or(RunError::Config("robot count"))?;
            swarm.set_wheel_speeds(i, left, right)?;
        }
        swarm.step(c.dt_s())?;
        checker.observe(&swarm)?;
        if k % u64::from(c.record_every) == 0 {
            for (t, p) in tracks.iter_mut().zip(swarm.poses()) {
                t.push(pose(p));
            }
        }
    }
    Ok((tracks, checker.finish(), r))
}

fn same_bits(a: &[Vec<[f64; 3]>], b: &[Vec<[f64; 3]>]) -> bool {
    a.len() == b.len()
        && a.iter().zip(b).all(|(x, y)| {
            x.len() == y.len()
                && x.iter()
                    .flatten()
                    .zip(y.iter().flatten())
                    .all(|(p, q)| p.to_bits() == q.to_bits())
        })
}

/// Runs the swarm of `c` from `seed` on a 1-thread pool, checking every
/// step, and again on a 2-thread pool to compare the trajectories.
pub fn run(c: &Config, seed: Seed) -> Result<Output, RunError> {
    let pool = |n| rayon::ThreadPoolBuilder::new().num_threads(n).build();
    let (tracks, mut checks, r) = pool(1)?.install(|| simulate(c, seed))?;
    let (again, _, _) = pool(2)?.install(|| simulate(c, seed))?;
    checks.threads_identical = same_bits(&tracks, &again);
    let round = |v: f64, k: f64| (v * k).round() / k;
    let tracks = tracks
        .into_iter()
        .map(|t| {
            t.into_iter()
                .map(|[x, y, th]| [round(x, 10.0), round(y, 10.0), round(th, 1e4)])
                .collect()
        })
        .collect();
    Ok(Output {
        seed: seed.value(),
        body_radius_mm: r,
        sample_dt_s: c.dt_s() * f64::from(c.record_every),
        tracks,
        checks,
    })
}

// ---- The figures: hand-written SVG (plotters has no animation). ----

/// HSL (hue in degrees, saturation and lightness in `[0, 1]`) to RGB.
pub fn hsl_to_rgb(h: f64, s: f64, l: f64) -> [u8; 3] {
    let h = h.rem_euclid(360.0) / 60.0;
    let c = (1.0 - (2.0 * l - 1.0).abs()) * s;
    let x = c * (1.0 - (h.rem_euclid(2.0) - 1.0).abs());
    let (r, g, b) = match h as u32 {
        0 => (c, x, 0.0),
        1 => (x, c, 0.0),
        2 => (0.0, c, x),
        3 => (0.0, x, c),
        4 => (x, 0.0, c),
        _ => (c, 0.0, x),
    };
    let m = l - c / 2.0;
    [r, g, b].map(|v| (255.0 * (v + m)).round().clamp(0.0, 255.0) as u8)
}

/// Robot `i`'s colour as `#rrggbb`: hues a golden angle apart (any number
/// of robots gets well separated hues, neighbours in index differ most),
/// alternating two lightnesses.
pub fn robot_colour(i: usize) -> String {
    const GOLDEN: f64 = 0.618_033_988_749_895;
    let hue = (i as f64 * GOLDEN).fract() * 360.0;
    let l = if i % 2 == 0 { 0.42 } else { 0.52 };
    let [r, g, b] = hsl_to_rgb(hue, 0.8, l);
    format!("#{r:02x}{g:02x}{b:02x}")
}

/// The points of the polyline `points` kept by Ramer-Douglas-Peucker
/// simplification with tolerance `tol`: the first and last always, and
/// enough others that no dropped point lies further than `tol` from the
/// segment between the kept points around it.
pub fn decimate(points: &[(f64, f64)], tol: f64) -> Vec<(f64, f64)> {
    if points.len() <= 2 {
        return points.to_vec();
    }
    let mut keep = vec![false; points.len()];
    keep[0] = true;
    keep[points.len() - 1] = true;
    // An explicit stack: a long straight leg must not recurse deeply.
    let mut stack = vec![(0, points.len() - 1)];
    while let Some((a, b)) = stack.pop() {
        let (far, d) = (a + 1..b)
            .map(|k| (k, segment_distance(points[k], points[a], points[b])))
            .fold((a, -1.0), |best, x| if x.1 > best.1 { x } else { best });
        if d > tol {
            keep[far] = true;
            stack.push((a, far));
            stack.push((far, b));
        }
    }
    points
        .iter()
        .zip(&keep)
        .filter_map(|(p, k)| k.then_some(*p))
        .collect()
}

/// Distance from `p` to the segment `a`-`b`.
pub fn segment_distance(p: (f64, f64), a: (f64, f64), b: (f64, f64)) -> f64 {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let len2 = dx * dx + dy * dy;
    let t = if len2 > 0.0 {
        (((p.0 - a.0) * dx + (p.1 - a.1) * dy) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (p.0 - a.0 - t * dx).hypot(p.1 - a.1 - t * dy)
}

/// SVG path data through integer points: an absolute move, then relative
/// lines between the points (exact: differences of the rounded points);
/// repeated points are dropped.
pub fn path_data(points: &[(i64, i64)]) -> String {
    let Some((&(x0, y0), rest)) = points.split_first() else {
        return String::new();
    };
    let mut d = format!("M{x0} {y0}");
    let (mut last, mut lines) = ((x0, y0), false);
    for &(x, y) in rest {
        let (dx, dy) = (x - last.0, y - last.1);
        if dx == 0 && dy == 0 {
            continue;
        }
        if !lines {
            d.push('l');
            lines = true;
        } else if dx >= 0 {
            d.push(' ');
        }
        let _ = write!(d, "{dx}{}{dy}", if dy < 0 { "" } else { " " });
        last = (x, y);
    }
    d
}

/// Every `stride`-th index of `0..len` (stride 0 counts as 1): the
/// animation's keyframes, evenly spaced in time.
pub fn frame_indices(len: usize, stride: usize) -> Vec<usize> {
    (0..len).step_by(stride.max(1)).collect()
}

/// The smallest stride that keeps `robots x frames` within `budget` (at
/// least two frames per robot).
pub fn frame_stride(samples: usize, robots: usize, budget: usize) -> usize {
    let per_robot = (budget / robots.max(1)).max(2);
    samples.div_ceil(per_robot).max(1)
}

/// The world (mm, y up) drawn in SVG user units (mm, y down).
struct Canvas {
    w: f64,
    h: f64,
    /// Size unit: 1 for the 1.8 m arena.
    u: f64,
    svg: String,
}

impl Canvas {
    fn new(arena: &Arena, title: &str, subtitle: &str) -> Self {
        let (w, h) = (arena.width(), arena.height());
        let u = w.max(h) / Arena::THESIS_SIDE_MM;
        let (m, top) = (30.0 * u, 150.0 * u);
        let (vw, vh) = (w + 2.0 * m, h + top + m);
        let mut svg = String::new();
        let _ = write!(
            svg,
            r#"<svg xmlns="http://www.w3.org/2000/svg" width="{:.0}" height="{:.0}" viewBox="{} {} {} {}" font-family="sans-serif">"#,
            WIDTH_PX,
            WIDTH_PX * vh / vw,
            -m,
            -top,
            vw,
            vh
        );
        let _ = write!(
            svg,
            r##"<rect x="{}" y="{}" width="{vw}" height="{vh}" fill="white"/><text x="0" y="{}" font-size="{}">{}</text><text x="0" y="{}" font-size="{}" fill="#444">{}</text>"##,
            -m,
            -top,
            -95.0 * u,
            52.0 * u,
            xml_escape(title),
            -35.0 * u,
            38.0 * u,
            xml_escape(subtitle)
        );
        Canvas { w, h, u, svg }
    }

    fn at(&self, x: f64, y: f64) -> (i64, i64) {
        (x.round() as i64, (self.h - y).round() as i64)
    }

    fn arena(&mut self, arena: &Arena) {
        let _ = write!(
            self.svg,
            r##"<g fill="#bbb" stroke="#666" stroke-width="{}">"##,
            3.0 * self.u
        );
        for o in arena.obstacles() {
            match o {
                Obstacle::Box(r) => {
                    let (x, y) = self.at(r.min.x, r.max.y);
                    let _ = write!(
                        self.svg,
                        r#"<rect x="{x}" y="{y}" width="{}" height="{}"/>"#,
                        (r.max.x - r.min.x).round(),
                        (r.max.y - r.min.y).round()
                    );
                }
                Obstacle::Disc(c) => {
                    let (x, y) = self.at(c.centre.x, c.centre.y);
                    let _ = write!(self.svg, r#"<circle cx="{x}" cy="{y}" r="{}"/>"#, c.radius);
                }
            }
        }
        let _ = write!(
            self.svg,
            r##"</g><rect x="0" y="0" width="{}" height="{}" fill="none" stroke="#222" stroke-width="{}"/>"##,
            self.w,
            self.h,
            8.0 * self.u
        );
    }

    fn tracks(&mut self, tracks: &[Vec<[f64; 3]>], width: f64, opacity: f64) {
        let tol = 2.0 * self.u;
        let _ = write!(
            self.svg,
            r#"<g fill="none" stroke-width="{}" stroke-linejoin="round" stroke-linecap="round" opacity="{opacity}">"#,
            width * self.u
        );
        for (i, t) in tracks.iter().enumerate() {
            let pts: Vec<(f64, f64)> = t.iter().map(|p| (p[0], p[1])).collect();
            let kept: Vec<(i64, i64)> = decimate(&pts, tol)
                .into_iter()
                .map(|(x, y)| self.at(x, y))
                .collect();
            let _ = write!(
                self.svg,
                r#"<path stroke="{}" d="{}"/>"#,
                robot_colour(i),
                path_data(&kept)
            );
        }
        self.svg.push_str("</g>");
    }

    /// A body of radius `r` at `p`: hollow and dashed (start) or filled
    /// with a heading line (end).
    fn body(&mut self, i: usize, p: [f64; 3], r: f64, filled: bool) {
        let (x, y) = self.at(p[0], p[1]);
        let colour = robot_colour(i);
        if filled {
            let (hx, hy) = (r * p[2].cos(), -r * p[2].sin());
            let _ = write!(
                self.svg,
                r#"<circle cx="{x}" cy="{y}" r="{r}" fill="{colour}" stroke="black" stroke-width="{}"/><line x1="{x}" y1="{y}" x2="{}" y2="{}" stroke="white" stroke-width="{}"/>"#,
                2.0 * self.u,
                (x as f64 + hx).round(),
                (y as f64 + hy).round(),
                8.0 * self.u
            );
        } else {
            let _ = write!(
                self.svg,
                r#"<circle cx="{x}" cy="{y}" r="{r}" fill="none" stroke="{colour}" stroke-width="{}" stroke-dasharray="{} {}"/>"#,
                6.0 * self.u,
                12.0 * self.u,
                8.0 * self.u
            );
        }
    }

    fn finish(mut self) -> String {
        self.svg.push_str("</svg>\n");
        self.svg
    }
}

fn xml_escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

/// The figure's title: robot count, duration, step and seed.
pub fn title(c: &Config, seed: u64) -> String {
    format!(
        "{} EvoBots, {} s, dt {} ms, seed {seed}",
        c.robots,
        sig(c.seconds, 3),
        c.dt_ms
    )
}

/// The static figure: arena, obstacles, every trajectory in its robot's
/// hue, starts (dashed) and ends (filled, white line = heading), bodies to
/// scale.
pub fn render_static(c: &Config, o: &Output) -> Result<String, rl_core::ParamError> {
    let arena = c.layout.arena()?;
    let mut cv = Canvas::new(
        &arena,
        &title(c, o.seed),
        &format!(
            "{}; dashed: start, filled: end (line = heading)",
            c.layout.describe()
        ),
    );
    cv.arena(&arena);
    cv.tracks(&o.tracks, 5.0, 0.85);
    for (i, t) in o.tracks.iter().enumerate() {
        if let (Some(&s), Some(&e)) = (t.first(), t.last()) {
            cv.body(i, s, o.body_radius_mm, false);
            cv.body(i, e, o.body_radius_mm, true);
        }
    }
    Ok(cv.finish())
}

/// The animated figure: the trajectories faint, each robot's body moving
/// and turning along its path in real time (SMIL `animateTransform`
/// translations and rotations, keyframes evenly spaced in time, at most
/// `c.keyframes` in all), a bar showing the time.
pub fn render_animated(c: &Config, o: &Output) -> Result<String, rl_core::ParamError> {
    let arena = c.layout.arena()?;
    let mut cv = Canvas::new(
        &arena,
        &title(c, o.seed),
        &format!("{}; played in real time", c.layout.describe()),
    );
    cv.arena(&arena);
    cv.tracks(&o.tracks, 3.0, 0.3);
    let samples = o.tracks.first().map_or(0, Vec::len);
    let frames = frame_indices(samples, frame_stride(samples, o.tracks.len(), c.keyframes));
    // Evenly spaced keyframes, so the default timing of `calcMode="linear"`
    // is real time; the run's tail after the last keyframe is not shown.
    let dur = sig(
        frames.last().copied().unwrap_or(0).max(1) as f64 * o.sample_dt_s,
        4,
    );
    let r = o.body_radius_mm;
    for (i, t) in o.tracks.iter().enumerate() {
        let (mut moves, mut turns) = (String::new(), String::new());
        for &k in &frames {
            let Some(p) = t.get(k) else { continue };
            let (x, y) = cv.at(p[0], p[1]);
            let sep = if moves.is_empty() { "" } else { ";" };
            let _ = write!(moves, "{sep}{x},{y}");
            let _ = write!(turns, "{sep}{:.0}", -p[2].to_degrees());
        }
        // The static transforms hold the start pose for viewers without
        // SMIL; the animations replace them while they run.
        let (start, heading) = (
            moves.split(';').next().unwrap_or("0,0").to_string(),
            turns.split(';').next().unwrap_or("0").to_string(),
        );
        let _ = write!(
            cv.svg,
            r#"<g transform="translate({start})"><animateTransform attributeName="transform" type="translate" dur="{dur}s" repeatCount="indefinite" calcMode="linear" values="{moves}"/><g transform="rotate({heading})"><animateTransform attributeName="transform" type="rotate" dur="{dur}s" repeatCount="indefinite" calcMode="linear" values="{turns}"/><circle r="{r}" fill="{}" stroke="black" stroke-width="{}"/><line x2="{r}" stroke="white" stroke-width="{}"/></g></g>"#,
            robot_colour(i),
            2.0 * cv.u,
            8.0 * cv.u
        );
    }
    let _ = write!(
        cv.svg,
        r##"<rect x="0" y="{}" width="0" height="{}" fill="#555"><animate attributeName="width" from="0" to="{}" dur="{dur}s" repeatCount="indefinite"/></rect>"##,
        -20.0 * cv.u,
        10.0 * cv.u,
        cv.w
    );
    Ok(cv.finish())
}

/// The A.swarm target.
#[derive(Debug, Clone, Copy, Default)]
pub struct SwarmPicture;

impl Experiment for SwarmPicture {
    type Cell = Cell;
    type Output = Output;
    type RunError = RunError;

    fn id(&self) -> &'static str {
        ID
    }

    fn title(&self) -> &'static str {
        "swarm picture (issue 12): many EvoBots wandering in one arena, trajectories per robot"
    }

    fn grid(&self, mode: Mode) -> Vec<(String, Cell)> {
        let config = by_mode(mode, Config::quick(), Config::full());
        runs_at("", 1, (), |_| config).collect()
    }

    fn run(&self, cell: &Cell, seed: Seed) -> Result<Output, RunError> {
        run(&cell.config, seed)
    }

    fn section(
        &self,
        _mode: Mode,
        done: &[Done<Self>],
        dir: &Path,
    ) -> Result<ReportSection, Error> {
        let plot_error = |name: &str| {
            let name = name.to_string();
            move |e: rl_core::ParamError| Error::Plot {
                name: name.clone(),
                message: e.to_string(),
            }
        };
        let mut comparison = MdTable::new(
            "The swarm run (the thesis has no such figure: its multi-robot runs, Figs. A.5-A.6, have 2-6 robots).",
            &["quantity", "thesis", "ours"],
        );
        let (mut claims, mut figures, mut files) = (Vec::new(), Vec::new(), Vec::new());
        let mut runs = String::new();
        for (cell, o) in done {
            let c = &cell.config;
            let ch = &o.checks;
            let free_run_mm = f64::from(c.wander.forward_mm_s) * c.seconds;
            let min_path = ch.path_mm.iter().copied().fold(f64::INFINITY, f64::min);
            let min_excursion = ch
                .excursion_mm
                .iter()
                .copied()
                .fold(f64::INFINITY, f64::min);
            let r = o.body_radius_mm;
            let density = c.robots as f64 / (free_area_m2(c).map_err(plot_error("arena"))?);
            runs = format!(
                "1 run: {} robots, {} s at dt {} ms ({} steps), {}",
                c.robots,
                sig(c.seconds, 3),
                c.dt_ms,
                ch.steps,
                c.layout.describe()
            );
            for (q, ours) in [
                (
                    "robots / arena".to_string(),
                    format!("{} / {}", c.robots, c.layout.describe()),
                ),
                (
                    "mean / shortest path per robot (m)".into(),
                    format!(
                        "{} / {} (free running at {} mm/s: {})",
                        sig(mean(ch.path_mm.iter().copied()) / 1000.0, 3),
                        sig(min_path / 1000.0, 3),
                        c.wander.forward_mm_s,
                        sig(free_run_mm / 1000.0, 3)
                    ),
                ),
                (
                    "smallest gap between two bodies (mm)".into(),
                    sig(ch.min_gap_mm, 3),
                ),
                (
                    "pair-steps in contact (gap < 1 mm) / all".into(),
                    format!("{} / {}", ch.contacts, ch.pair_steps),
                ),
                (
                    "robot-steps blocked (wall, obstacle or robot)".into(),
                    format!(
                        "{} ({})",
                        ch.blocked_robot_steps,
                        percent(
                            ch.blocked_robot_steps as f64
                                / (ch.steps * c.robots as u64).max(1) as f64,
                            2
                        )
                    ),
                ),
                ("free 10 cm cells visited".into(), percent(ch.coverage, 3)),
            ] {
                comparison.push(vec![q, "not given".into(), ours]);
            }
            claims.push(Claim::new(
                "issue 12: no two robots overlap after any step (touching is allowed)",
                format!(
                    "at each of the {} steps every pair of bodies (radius {r} mm) is at least 2r - {OVERLAP_TOLERANCE_MM} mm apart, measured pair by pair outside the simulator's grid, and some pairs touch (gap below {CONTACT_MM} mm), so the rule is exercised",
                    ch.steps
                ),
                ch.overlaps == 0 && ch.contacts > 0,
                format!(
                    "{} overlapping pair-steps, {} touching, of {}; smallest gap {} mm",
                    ch.overlaps,
                    ch.contacts,
                    ch.pair_steps,
                    sig(ch.min_gap_mm, 3)
                ),
            ));
            claims.push(Claim::new(
                "the robots stay in the arena: inside the walls and out of the obstacles",
                "at every step every body is in the free space (`Arena::body_is_free`) and, computed separately from its centre, no body reaches past a wall",
                ch.outside == 0 && ch.min_wall_clearance_mm >= 0.0,
                format!(
                    "{} robot-steps outside; smallest wall clearance {} mm",
                    ch.outside,
                    sig(ch.min_wall_clearance_mm, 3)
                ),
            ));
            claims.push(Claim::new(
                "every robot moves (none is stuck for the whole run)",
                format!(
                    "every robot's path is at least {} of free running at {} mm/s ({} m)",
                    percent(MIN_PATH_SHARE, 2),
                    c.wander.forward_mm_s,
                    sig(MIN_PATH_SHARE * free_run_mm / 1000.0, 3),
                ),
                !ch.path_mm.is_empty() && min_path >= MIN_PATH_SHARE * free_run_mm,
                format!(
                    "shortest path {} m (mean {} m); the robot that stayed nearest its start got {} mm from it (a crowd hems robots in: the arena holds about {} robots per square metre)",
                    sig(min_path / 1000.0, 3),
                    sig(mean(ch.path_mm.iter().copied()) / 1000.0, 3),
                    sig(min_excursion, 3),
                    sig(density, 2)
                ),
            ));
            claims.push(Claim::new(
                "the swarm spreads over the arena",
                format!(
                    "the robots' centres enter at least {} of the {COVERAGE_CELL_MM} mm cells a body centre fits in",
                    percent(MIN_COVERAGE, 2)
                ),
                ch.coverage >= MIN_COVERAGE,
                format!("{} of the cells visited", percent(ch.coverage, 3)),
            ));
            claims.push(Claim::new(
                "issue 12: the same seed gives the same swarm for 1 and 2 threads",
                format!(
                    "the run on a 1-thread and on a 2-thread rayon pool give bit-identical recorded poses ({} robots; swarms above 256 robots step in parallel)",
                    c.robots
                ),
                ch.threads_identical,
                if ch.threads_identical {
                    "identical".to_string()
                } else {
                    "the trajectories differ".to_string()
                },
            ));
            let stat = render_static(c, o).map_err(plot_error("swarm.svg"))?;
            write_file(&dir.join("swarm.svg"), stat.as_bytes())?;
            figures.push(FigureRef {
                file: "swarm.svg".into(),
                caption: format!(
                    "{}: each robot's path in its own hue, starts dashed, ends filled (white line = heading), bodies to scale",
                    title(c, o.seed)
                ),
            });
            let anim = render_animated(c, o).map_err(plot_error("swarm_animated.svg"))?;
            write_file(&dir.join("swarm_animated.svg"), anim.as_bytes())?;
            figures.push(FigureRef {
                file: "swarm_animated.svg".into(),
                caption: "the same run animated (SMIL; open in a browser), in real time".into(),
            });
            files.extend(write_series(ID, dir, "tracks", tracks_table(o))?);
            let robots: Vec<f64> = (0..ch.path_mm.len()).map(|i| i as f64).collect();
            files.extend(write_series(
                ID,
                dir,
                "per_robot",
                Table::from_columns(&[
                    ("robot", &robots),
                    ("path_mm", &ch.path_mm),
                    ("excursion_mm", &ch.excursion_mm),
                ]),
            )?);
        }
        Ok(ReportSection {
            id: ID.into(),
            title: Experiment::title(self).into(),
            computed: COMPUTED.into(),
            runs,
            comparison,
            tables: vec![],
            claims,
            figures,
            files,
        })
    }
}

/// The arena's floor without its obstacles' footprints, m² (obstacles are
/// taken not to overlap each other).
fn free_area_m2(c: &Config) -> Result<f64, rl_core::ParamError> {
    let a = c.layout.arena()?;
    let taken: f64 = a
        .obstacles()
        .iter()
        .map(|o| match o {
            Obstacle::Box(r) => (r.max.x - r.min.x) * (r.max.y - r.min.y),
            Obstacle::Disc(d) => std::f64::consts::PI * d.radius * d.radius,
        })
        .sum();
    Ok((a.width() * a.height() - taken) / 1e6)
}

fn tracks_table(o: &Output) -> Result<Table, String> {
    let rows = o.tracks.iter().enumerate().flat_map(|(i, t)| {
        t.iter()
            .enumerate()
            .map(move |(k, p)| vec![i as f64, k as f64 * o.sample_dt_s, p[0], p[1], p[2]])
    });
    Table::from_rows(&["robot", "t_s", "x_mm", "y_mm", "theta_rad"], rows)
}

const COMPUTED: &str = "Simulated EvoBots (`evobot_sim::swarm`, default parameters: the firmware's 50 ms speed loop, encoders, the three front IR sensors at packet times, collisions resolved each step, the firmware's obstacle stop) scattered uniformly over the free space of the arena, each driven every step by a seeded random walk (`Wander`): straight at 100 mm/s for 1-5 s, then a turn in place at 70 mm/s treads for 0.3-1.2 s, away from a side IR sensor reading 200 mm or less or when the centre one reads 280 mm or less (above the firmware's 270 mm obstacle stop; to a random side unless a side sensor sees something) and on until no sensor sees anything that near; 0.5 s backing off when a straight leg is blocked. The run is checked at every step, outside the simulator's own code paths where possible: every pair of bodies for overlap and contact, every body against the walls and obstacles, each robot's path length and largest distance from its start, and which 10 cm cells the robots' centres enter. The run is made twice, on a 1-thread and on a 2-thread rayon pool, and the poses compared bit for bit. The figures are SVG written directly (paths simplified by Ramer-Douglas-Peucker to 2 mm at the 1.8 m scale; the animation keeps at most 8000 keyframes in quick mode, 60,000 in full mode).";

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn hsl_gives_the_primaries_and_greys() {
        assert_eq!(hsl_to_rgb(0.0, 1.0, 0.5), [255, 0, 0]);
        assert_eq!(hsl_to_rgb(120.0, 1.0, 0.5), [0, 255, 0]);
        assert_eq!(hsl_to_rgb(240.0, 1.0, 0.5), [0, 0, 255]);
        assert_eq!(hsl_to_rgb(360.0 + 60.0, 1.0, 0.5), [255, 255, 0]);
        assert_eq!(hsl_to_rgb(77.0, 0.0, 0.5), [128, 128, 128]);
        assert_eq!(hsl_to_rgb(200.0, 0.7, 1.0), [255, 255, 255]);
    }

    #[test]
    fn robot_colours_are_distinct_and_neighbours_far_apart_in_hue() {
        let colours: Vec<String> = (0..300).map(robot_colour).collect();
        let mut unique = colours.clone();
        unique.sort();
        unique.dedup();
        assert_eq!(unique.len(), colours.len());
        assert!(colours.iter().all(|c| c.len() == 7 && c.starts_with('#')));
        // Consecutive robots: hues 0.382 turns apart (the golden angle).
        let hue = |i: usize| (i as f64 * 0.618_033_988_749_895).fract();
        for i in 0..299 {
            let d = (hue(i + 1) - hue(i)).rem_euclid(1.0);
            assert!(d.min(1.0 - d) > 0.38, "{i}");
        }
    }

    #[test]
    fn decimation_drops_collinear_points_and_keeps_corners() {
        let line: Vec<(f64, f64)> = (0..50).map(|k| (k as f64, 2.0 * k as f64)).collect();
        assert_eq!(decimate(&line, 0.1), vec![(0.0, 0.0), (49.0, 98.0)]);
        let corner = [
            (0.0, 0.0),
            (5.0, 0.0),
            (10.0, 0.0),
            (10.0, 5.0),
            (10.0, 10.0),
        ];
        assert_eq!(
            decimate(&corner, 0.5),
            vec![(0.0, 0.0), (10.0, 0.0), (10.0, 10.0)]
        );
        assert_eq!(decimate(&corner[..1], 1.0), vec![(0.0, 0.0)]);
        assert!(decimate(&[], 1.0).is_empty());
        // Standing still (a robot turning in place) collapses too.
        assert_eq!(
            decimate(&[(3.0, 3.0); 5], 1.0),
            vec![(3.0, 3.0), (3.0, 3.0)]
        );
    }

    proptest! {
        #[test]
        fn decimation_stays_within_its_tolerance(
            pts in prop::collection::vec((-1000.0..1000.0f64, -1000.0..1000.0f64), 0..60),
            tol in 0.0..200.0f64,
        ) {
            let kept = decimate(&pts, tol);
            prop_assert_eq!(kept.first(), pts.first());
            prop_assert_eq!(kept.last(), pts.last());
            // Kept points are a subsequence; every dropped point is within
            // `tol` of the segment of kept points around it.
            let mut j = 0;
            let mut idx = Vec::new();
            for (k, p) in pts.iter().enumerate() {
                if j < kept.len() && *p == kept[j] {
                    idx.push(k);
                    j += 1;
                }
            }
            prop_assert_eq!(idx.len(), kept.len());
            for w in idx.windows(2) {
                for k in w[0] + 1..w[1] {
                    prop_assert!(segment_distance(pts[k], pts[w[0]], pts[w[1]]) <= tol + 1e-9);
                }
            }
        }

        #[test]
        fn path_data_reconstructs_its_points(
            pts in prop::collection::vec((-5000i64..5000, -5000i64..5000), 1..40),
        ) {
            let d = path_data(&pts);
            let (head, tail) = d.split_once('l').unwrap_or((d.as_str(), ""));
            let nums = |s: &str| -> Vec<i64> {
                s.replace('-', " -").split_whitespace().map(|n| n.parse().expect("int")).collect()
            };
            let start = nums(head.trim_start_matches('M'));
            prop_assert_eq!(start.clone(), vec![pts[0].0, pts[0].1]);
            let steps = nums(tail);
            let mut at = (start[0], start[1]);
            let mut seen = vec![at];
            for s in steps.chunks(2) {
                at = (at.0 + s[0], at.1 + s[1]);
                seen.push(at);
            }
            let mut expected = pts.clone();
            expected.dedup();
            prop_assert_eq!(seen, expected);
        }
    }

    #[test]
    fn frames_are_evenly_spaced_and_fit_the_budget() {
        assert_eq!(frame_indices(10, 4), vec![0, 4, 8]);
        assert_eq!(frame_indices(0, 3), Vec::<usize>::new());
        assert_eq!(frame_indices(3, 0), vec![0, 1, 2]);
        for (samples, robots, budget) in [
            (301, 24, 8000),
            (1201, 300, 60_000),
            (5, 1, 6000),
            (301, 24, 3000),
        ] {
            let s = frame_stride(samples, robots, budget);
            let frames = frame_indices(samples, s).len();
            assert!(frames * robots <= budget, "{samples} {robots}: {frames}");
            assert!(s == 1 || frame_indices(samples, s - 1).len() * robots > budget);
        }
    }

    #[test]
    fn bad_configurations_are_typed_errors() {
        let q = Config::quick();
        for bad in [
            Config { dt_ms: 0, ..q },
            Config {
                record_every: 0,
                ..q
            },
            Config {
                seconds: f64::NAN,
                ..q
            },
            Config { seconds: -1.0, ..q },
            Config {
                seconds: 1e6,
                record_every: 1,
                ..q
            },
        ] {
            assert!(
                matches!(run(&bad, Seed::root(0)), Err(RunError::Config(_))),
                "{bad:?}"
            );
        }
        // More robots than the arena holds: the swarm says so.
        let crowded = Config {
            robots: 2000,
            seconds: 0.1,
            ..q
        };
        assert!(matches!(
            run(&crowded, Seed::root(0)),
            Err(RunError::Swarm(_))
        ));
    }

    #[test]
    fn pair_gaps_count_overlaps_and_contacts() {
        let c = [
            Vec2::new(0.0, 0.0),
            Vec2::new(120.0, 0.0),
            Vec2::new(0.0, 110.0),
        ];
        let (gap, overlaps, contacts) = pair_gaps(&c, 60.0);
        assert!((gap + 10.0).abs() < 1e-12);
        // (0,1) touches, (0,2) overlaps (and so touches); (1,2) is apart.
        assert_eq!((overlaps, contacts), (1, 2));
        assert_eq!(pair_gaps(&c[..1], 60.0), (f64::INFINITY, 0, 0));
    }

    #[test]
    fn the_walker_avoids_what_it_sees_and_backs_off_when_blocked() {
        let p = WanderParams::default();
        let mut w = Wander::new(p, 2, Seed::root(1));
        // Something on the left: turn right (clockwise).
        assert_eq!(w.command(0, 0.0, [200, -1, -1], false), Some((70, -70)));
        // Turning until the turn ends, even if the view clears.
        assert_eq!(w.command(0, 0.05, [-1, -1, -1], false), Some((70, -70)));
        assert_eq!(w.command(1, 0.0, [-1, -1, 240], false), Some((-70, 70)));
        let Some(Leg::Turn { until_s, .. }) = w.leg(1) else {
            panic!("turning")
        };
        assert!((0.3..=1.2).contains(&until_s));
        // A turn outlasts its time while a sensor still sees something
        // near, and a blocked turn goes on turning.
        let Some(Leg::Turn { until_s: end, .. }) = w.leg(0) else {
            panic!("turning")
        };
        assert_eq!(
            w.command(0, end + 1.0, [-1, 250, -1], true),
            Some((70, -70))
        );
        assert_eq!(
            w.command(0, end + 1.05, [-1, 300, 210], false),
            Some((100, 100))
        );
        // After the turn: straight on.
        assert_eq!(w.command(1, until_s, [-1, -1, -1], false), Some((100, 100)));
        // Blocked: back off for 0.5 s, then turn.
        assert_eq!(w.command(1, 2.0, [-1, -1, -1], true), Some((-100, -100)));
        assert_eq!(w.command(1, 2.4, [-1, -1, -1], false), Some((-100, -100)));
        assert!(matches!(w.command(1, 2.5, [-1, -1, -1], false), Some((a, b)) if a == -b));
        assert_eq!(w.command(2, 0.0, [-1, -1, -1], false), None);
    }

    #[test]
    fn the_quick_run_holds_every_claim_and_draws_both_figures() {
        let c = Config::quick();
        let o = run(&c, Seed::root(1).child(ID)).expect("run");
        let ch = &o.checks;
        println!(
            "min gap {} mm, contacts {}, coverage {}, min path {} mm, blocked {}",
            ch.min_gap_mm,
            ch.contacts,
            ch.coverage,
            ch.path_mm.iter().copied().fold(f64::INFINITY, f64::min),
            ch.blocked_robot_steps
        );
        assert_eq!(ch.steps, c.steps());
        assert_eq!(o.tracks.len(), c.robots);
        assert!(o.tracks.iter().all(|t| t.len() == 1 + 1200 / 2));
        let dir = tempfile::tempdir().expect("tempdir");
        let cell = Cell {
            point: (),
            run: 0,
            config: c,
        };
        let s = SwarmPicture
            .section(Mode::Quick, &[(cell, o.clone())], dir.path())
            .expect("section");
        for claim in &s.claims {
            assert_eq!(
                claim.verdict,
                crate::reproduce::report::Verdict::Held,
                "{}: {}",
                claim.statement,
                claim.evidence
            );
        }
        for f in &s.figures {
            let svg = std::fs::read_to_string(dir.path().join(&f.file)).expect("figure");
            assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
            assert!(svg.len() < 300_000, "{}: {} bytes", f.file, svg.len());
            assert!(svg.contains(&title(&c, o.seed)));
        }
        let anim = render_animated(&c, &o).expect("animated");
        assert_eq!(anim.matches(r#"type="translate""#).count(), c.robots);
        assert_eq!(anim.matches(r#"type="rotate""#).count(), c.robots);
        // Another seed, another swarm.
        let other = run(&c, Seed::root(2)).expect("run");
        assert_ne!(other.tracks, o.tracks);
    }
}
