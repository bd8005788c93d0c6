//! The ch. 3 continuous world (thesis section 3.3, Fig. 3.1-3.3).
//!
//! A 30 x 30 plane with obstacles set out like Sutton's puddle world (to
//! reach the target the agent must first move away from it), a region lit by
//! a light, a region of rough floor and a target region. The agent has three
//! range sensors 72 degrees apart that see obstacles (and the outer walls)
//! within 1 unit, a light sensor and an IMU that senses roughness; every
//! sensor has 5 % Gaussian noise. Nine actions: the eight compass moves at
//! 8 units/s for 200 ms (1.6 units) and hold.
//!
//! The thesis gives the sizes, sensors, speeds and features but not the
//! coordinates of the regions; [`Layout::thesis`] is our layout, chosen so
//! the seven kinds of place of Fig. 3.3 exist (free floor, obstacle, light,
//! rough, rough + obstacle, target, target + obstacle). docs/thesis-map.md
//! lists every choice.
//!
//! The author's published chapter-3 world (`GKthom/Identification-and-off-
//! policy-learning-of-multiple-tasks`, `parameters.m`, `transition.m`,
//! `sense_world.m` and the sensor files) is a configuration of this world,
//! not a fork: [`SensorWorldConfig::author`]. Every difference is a field of
//! [`Layout`], [`SensorParams`] or [`SensorFeatures`] whose default is the
//! thesis's reading and which is serialised only when it differs from it.

use crate::geometry::{Circle, Rect, Vec2};
use rand::{Rng, RngExt};
use rand_distr::{Distribution, Normal};
use rl_core::env::{Environment, EpisodeStatus, Events, Step, check_action};
use rl_core::features::{ActiveFeatures, FeatureMap};
use rl_core::{ParamError, Result};
use serde::{Deserialize, Serialize};

/// Index of each environment feature in F_e.
pub mod fe {
    /// An obstacle (or wall) within range of any of the three range sensors.
    pub const OBSTACLE: usize = 0;
    /// Light sensed.
    pub const LIGHT: usize = 1;
    /// Rough floor sensed by the IMU.
    pub const ROUGH: usize = 2;
    /// Within the target region.
    pub const TARGET: usize = 3;
    /// Number of environment features.
    pub const LEN: usize = 4;
}

/// Where things are.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Layout {
    /// Side of the square world.
    pub size: f64,
    /// Obstacles: the agent cannot enter them; range sensors see them.
    pub obstacles: Vec<Rect>,
    /// The lit region.
    pub light: Circle,
    /// The rough region.
    pub rough: Region,
    /// The target region.
    pub target: Circle,
    /// What blocks the agent and what the range sensors see: the
    /// `obstacles` and the world's edges (the thesis's reading), or the
    /// published code's grid of wall cells.
    #[serde(default, skip_serializing_if = "is_default")]
    pub walls: Walls,
    /// Whether the light, rough and target regions include their edges.
    #[serde(default, skip_serializing_if = "is_default")]
    pub edges: Edges,
}

fn is_default<T: Default + PartialEq>(v: &T) -> bool {
    *v == T::default()
}

/// A region of the floor: the rough floor is a square in our layout and a
/// disc in the published one.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Region {
    /// An axis-aligned rectangle.
    Rect(Rect),
    /// A disc.
    Disc(Circle),
}

impl Region {
    /// Whether `p` lies inside or on the region's edge.
    pub fn contains(&self, p: Vec2) -> bool {
        match self {
            Region::Rect(r) => r.contains(p),
            Region::Disc(c) => c.contains(p),
        }
    }

    /// Whether `p` lies inside the region, its edge excluded (a disc:
    /// distance to the centre `< radius`, as `LDR_sense.m` line 3).
    pub fn contains_open(&self, p: Vec2) -> bool {
        match self {
            Region::Rect(r) => p.x > r.min.x && p.x < r.max.x && p.y > r.min.y && p.y < r.max.y,
            Region::Disc(c) => p.distance(c.centre) < c.radius,
        }
    }
}

/// Whether a region includes its edge.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum Edges {
    /// Our reading: a point on the edge is inside.
    #[default]
    Closed,
    /// The published code: `norm(pos - centre) < tol` (`LDR_sense.m`
    /// line 3, `IMU.m` line 3, `check_pos.m` line 12).
    Open,
}

/// A block of wall cells, 1-based and inclusive: the cells `(i, j)` with
/// `x[0] <= i <= x[1]` and `y[0] <= j <= y[1]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct CellBlock {
    /// First and last column.
    pub x: [u32; 2],
    /// First and last row.
    pub y: [u32; 2],
}

/// What blocks the agent.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub enum Walls {
    /// Our reading: the layout's `obstacles` and the world's edges
    /// `[0, size]`; a move is blocked if its segment meets an obstacle; the
    /// range sensors measure the distance along a ray.
    #[default]
    Rects,
    /// The published grid (`parameters.m` lines 41-47): a position `p` is
    /// blocked if `p.x >= side`, `p.x < 1`, `p.y >= side`, `p.y < 1` or the
    /// cell `(round(p.x), round(p.y))` (rounded half away from zero, as
    /// MATLAB's `round`) is a wall (`transition.m` line 100). Only the
    /// destination of a move is tested, so a 1.6-unit move can jump a
    /// one-cell wall.
    Cells {
        /// Cells per side (the world is `side x side`).
        side: u32,
        /// The wall cells.
        blocks: Vec<CellBlock>,
    },
}

impl Layout {
    /// Our layout of Fig. 3.2 (the thesis gives none):
    /// an L-shaped barrier (a bar from (6, 12) to (20, 14) and a post from
    /// (18, 14) to (20, 24)) between the lower half and the target, which is
    /// a disc of radius 3.5 around (25, 24) whose top edge touches a short
    /// bar from (22, 27.2) to (27, 28.2); the light is a disc of radius 4
    /// around (7, 6), away from every wall; the rough floor is the top-left
    /// corner square from (0, 20) to (9, 30), touching two walls.
    pub fn thesis() -> Self {
        Layout {
            size: 30.0,
            obstacles: vec![
                Rect::new(6.0, 12.0, 20.0, 14.0),
                Rect::new(18.0, 14.0, 20.0, 24.0),
                Rect::new(22.0, 27.2, 27.0, 28.2),
            ],
            light: Circle::new(7.0, 6.0, 4.0),
            rough: Region::Rect(Rect::new(0.0, 20.0, 9.0, 30.0)),
            target: Circle::new(25.0, 24.0, 3.5),
            walls: Walls::Rects,
            edges: Edges::Closed,
        }
    }

    /// The published layout (`parameters.m` lines 3-4, 20-24, 41-47): a
    /// 30 x 30 grid of cells with walls on its border and an L (the cells
    /// x = 13, y = 1..15 and y = 15, x = 5..13); the light, the rough floor
    /// and the target are open discs of radius 3 (`tol`) around (20, 12),
    /// (3, 25) and (28, 28).
    ///
    /// ```
    /// use evobot_sim::geometry::Vec2;
    /// use evobot_sim::sensor_world::Layout;
    /// let l = Layout::author();
    /// assert!(l.is_free(Vec2::new(10.0, 10.0)));
    /// assert!(!l.is_free(Vec2::new(13.4, 3.0))); // the L's upright
    /// assert!(!l.is_free(Vec2::new(1.4, 3.0))); // the border wall
    /// ```
    pub fn author() -> Self {
        let block = |x0, x1, y0, y1| CellBlock {
            x: [x0, x1],
            y: [y0, y1],
        };
        Layout {
            size: 30.0,
            obstacles: Vec::new(),
            light: Circle::new(20.0, 12.0, 3.0),
            rough: Region::Disc(Circle::new(3.0, 25.0, 3.0)),
            target: Circle::new(28.0, 28.0, 3.0),
            walls: Walls::Cells {
                side: 30,
                blocks: vec![
                    block(1, 30, 1, 1),
                    block(1, 30, 30, 30),
                    block(1, 1, 1, 30),
                    block(30, 30, 1, 30),
                    block(13, 13, 1, 15),
                    block(5, 13, 15, 15),
                ],
            },
            edges: Edges::Open,
        }
    }

    /// Whether `p` is inside the world and outside every obstacle.
    pub fn is_free(&self, p: Vec2) -> bool {
        match &self.walls {
            Walls::Rects => {
                p.x >= 0.0
                    && p.y >= 0.0
                    && p.x <= self.size
                    && p.y <= self.size
                    && !self.obstacles.iter().any(|o| o.contains(p))
            }
            Walls::Cells { side, .. } => {
                let n = f64::from(*side);
                p.x >= 1.0 && p.y >= 1.0 && p.x < n && p.y < n && !self.is_wall_cell(p)
            }
        }
    }

    /// Whether the cell of `p`, `(round(p.x), round(p.y))`, is a wall cell
    /// of a [`Walls::Cells`] grid (always `false` for [`Walls::Rects`]).
    pub fn is_wall_cell(&self, p: Vec2) -> bool {
        let Walls::Cells { blocks, .. } = &self.walls else {
            return false;
        };
        let (i, j) = (p.x.round(), p.y.round());
        blocks.iter().any(|b| {
            i >= f64::from(b.x[0])
                && i <= f64::from(b.x[1])
                && j >= f64::from(b.y[0])
                && j <= f64::from(b.y[1])
        })
    }

    /// Whether the straight move from `a` to `b` stays in the world and
    /// clear of every obstacle (on a [`Walls::Cells`] grid only the
    /// destination is tested).
    pub fn move_is_clear(&self, a: Vec2, b: Vec2) -> bool {
        match self.walls {
            Walls::Rects => self.is_free(b) && !self.obstacles.iter().any(|o| o.hits_segment(a, b)),
            Walls::Cells { .. } => self.is_free(b),
        }
    }

    /// The obstacles as rectangles, for drawing: the `obstacles`, or each
    /// block of wall cells as the square `[i - 0.5, i + 0.5]` of its cells.
    pub fn outlines(&self) -> Vec<Rect> {
        match &self.walls {
            Walls::Rects => self.obstacles.clone(),
            Walls::Cells { blocks, .. } => blocks
                .iter()
                .map(|b| {
                    Rect::new(
                        f64::from(b.x[0]) - 0.5,
                        f64::from(b.y[0]) - 0.5,
                        f64::from(b.x[1]) + 0.5,
                        f64::from(b.y[1]) + 0.5,
                    )
                })
                .collect(),
        }
    }

    /// Whether `p` lies in `region` under the layout's [`Edges`].
    fn within(&self, region: Region, p: Vec2) -> bool {
        match self.edges {
            Edges::Closed => region.contains(p),
            Edges::Open => region.contains_open(p),
        }
    }

    /// Distance from `p` along direction `theta` to the nearest obstacle or
    /// wall (walls are the world's edges; on a [`Walls::Cells`] grid the
    /// wall cells' squares, see [`outlines`](Self::outlines)).
    pub fn range(&self, p: Vec2, theta: f64) -> f64 {
        if let Walls::Cells { .. } = self.walls {
            let d = Vec2::from_angle(theta);
            return self
                .outlines()
                .iter()
                .filter_map(|o| o.ray_hit(p, d))
                .fold(f64::INFINITY, f64::min)
                .max(0.0);
        }
        let d = Vec2::from_angle(theta);
        let mut best = f64::INFINITY;
        // The walls, as the inside of the world's square.
        for (o, dir, hi) in [(p.x, d.x, self.size), (p.y, d.y, self.size)] {
            if dir > 0.0 {
                best = best.min((hi - o) / dir);
            } else if dir < 0.0 {
                best = best.min(-o / dir);
            }
        }
        for o in &self.obstacles {
            if let Some(t) = o.ray_hit(p, d) {
                best = best.min(t);
            }
        }
        best.max(0.0)
    }
}

/// Sensor and motion constants of section 3.3.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SensorParams {
    /// Speed of a move, units per second (8).
    pub speed: f64,
    /// Duration of one action, seconds (0.2).
    pub dt: f64,
    /// Range-sensor reach, units (1).
    pub sensor_range: f64,
    /// Angle of the side range sensors from the heading, radians (72 deg).
    pub sensor_spread: f64,
    /// Relative standard deviation of the Gaussian sensor noise (0.05).
    pub noise: f64,
    /// How a move is realised.
    #[serde(default, skip_serializing_if = "is_default")]
    pub motion: Motion,
    /// What a blocked move does.
    #[serde(default, skip_serializing_if = "is_default")]
    pub blocked: Blocked,
    /// How the three range sensors sense obstacles.
    #[serde(default, skip_serializing_if = "is_default")]
    pub probes: Probes,
    /// How the light sensor and the IMU sense their regions.
    #[serde(default, skip_serializing_if = "is_default")]
    pub regions: RegionSensing,
    /// How being in the target region is sensed.
    #[serde(default, skip_serializing_if = "is_default")]
    pub target: TargetSensing,
    /// Where [`Environment::reset`] puts the agent.
    #[serde(default, skip_serializing_if = "is_default")]
    pub starts: Starts,
}

/// How a move is realised.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub enum Motion {
    /// Our reading: every move travels `speed * dt` (1.6 units) along its
    /// heading, diagonals included, without noise.
    #[default]
    Exact,
    /// The published `transition.m` (lines 3-96): with probability
    /// `success` the intended displacement, `speed * dt` on each moved axis
    /// (a diagonal travels 1.6 on both axes); otherwise a short slip: with
    /// `u = 1/k - 1/2`, `k` uniform in 1..=100 (line 5), each moved axis
    /// travels `speed * dt * u` in its direction and each unmoved axis `u`
    /// (hold: `u` on both). The heading becomes the action's direction.
    Published {
        /// Probability that the intended move happens (`tran_prob`, 0.8,
        /// `parameters.m` line 32).
        success: f64,
    },
}

/// What a blocked move does.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum Blocked {
    /// Our reading: the agent stays, turned to the move's heading, with
    /// [`Events::BUMP`] (the bump penalty).
    #[default]
    Bump,
    /// The published code: the whole state, heading included, stays as it
    /// was (`transition.m` lines 100-102; `Q_lambda.m` lines 30-32), so the
    /// bump penalty of `Q_lambda.m` line 42 never fires.
    Stay,
}

/// How the range sensors sense obstacles.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub enum Probes {
    /// Our reading: the distance along a ray to the nearest obstacle or
    /// edge, with Gaussian noise of `noise * sensor_range`, compared with
    /// `sensor_range`.
    #[default]
    Rays,
    /// The published `range_sensor.m`: one point at `sensor_range` along
    /// each sensor's direction; a point outside the grid (a coordinate
    /// `>= side` or `<= 1`) reads 1 with probability `outside`, otherwise
    /// the point reads 1 iff its cell is a wall cell (noiselessly).
    Points {
        /// Probability that a point outside the grid reads 1 (0.95).
        outside: f64,
    },
}

/// How the light sensor and the IMU sense their regions.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub enum RegionSensing {
    /// Our reading: a unit signal inside the region plus Gaussian noise of
    /// standard deviation `noise`, thresholded at one half.
    #[default]
    Gaussian,
    /// The published `LDR_sense.m` and `IMU.m` (lines 3-8): inside the
    /// region the sensor reads 1 with probability `on`, else 0; outside
    /// always 0 (dropout noise).
    Dropout {
        /// Probability of reading 1 inside the region (0.95).
        on: f64,
    },
}

/// How being in the target region is sensed.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum TargetSensing {
    /// Our reading: the range to the target's centre with relative
    /// Gaussian noise `noise`, compared with the radius.
    #[default]
    RelativeGaussian,
    /// The published `check_pos.m` (line 12): noiseless.
    Exact,
}

/// Where an episode starts.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum Starts {
    /// Our reading: a uniformly random free position, heading one of the
    /// eight move directions.
    #[default]
    Uniform,
    /// The published `parameters.m` (lines 38, 49-51): integer coordinates
    /// uniform in `1..=size`, redrawn while not free, and a heading uniform
    /// in [0, 360) degrees.
    Lattice,
}

impl SensorParams {
    /// The thesis's values.
    pub fn thesis() -> Self {
        SensorParams {
            speed: 8.0,
            dt: 0.2,
            sensor_range: 1.0,
            sensor_spread: 72f64.to_radians(),
            noise: 0.05,
            motion: Motion::Exact,
            blocked: Blocked::Bump,
            probes: Probes::Rays,
            regions: RegionSensing::Gaussian,
            target: TargetSensing::RelativeGaussian,
            starts: Starts::Uniform,
        }
    }

    /// The published values: the thesis's speeds, reach and angles
    /// (`transition.m` lines 3-4, `range_sensor.m` lines 5-6), transition
    /// probability 0.8 with short slips, blocked moves that stay without a
    /// bump, point probes, dropout noise of 0.95 on the light and rough
    /// sensors and on probes outside the grid, a noiseless target test and
    /// lattice starts.
    pub fn author() -> Self {
        SensorParams {
            motion: Motion::Published { success: 0.8 },
            blocked: Blocked::Stay,
            probes: Probes::Points { outside: 0.95 },
            regions: RegionSensing::Dropout { on: 0.95 },
            target: TargetSensing::Exact,
            starts: Starts::Lattice,
            ..Self::thesis()
        }
    }
}

/// The whole ch. 3 world as configuration data: layout, sensors and motion,
/// features. [`SensorWorldConfig::thesis`] is the default.
///
/// ```
/// use evobot_sim::sensor_world::SensorWorldConfig;
/// let author = SensorWorldConfig::author();
/// assert!(!author.is_thesis());
/// let (world, features) = author.build()?;
/// assert_eq!(world.layout().size, 30.0);
/// # let _ = features;
/// # Ok::<(), rl_core::RlError>(())
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SensorWorldConfig {
    /// Where things are.
    pub layout: Layout,
    /// Sensors and motion.
    pub params: SensorParams,
    /// The feature vector.
    pub features: SensorFeatures,
}

impl Default for SensorWorldConfig {
    fn default() -> Self {
        Self::thesis()
    }
}

impl SensorWorldConfig {
    /// Our reading of section 3.3.
    pub fn thesis() -> Self {
        SensorWorldConfig {
            layout: Layout::thesis(),
            params: SensorParams::thesis(),
            features: SensorFeatures::thesis(),
        }
    }

    /// The published world: [`Layout::author`], [`SensorParams::author`],
    /// [`SensorFeatures::author`].
    pub fn author() -> Self {
        SensorWorldConfig {
            layout: Layout::author(),
            params: SensorParams::author(),
            features: SensorFeatures::author(),
        }
    }

    /// Whether this is the thesis's reading.
    pub fn is_thesis(&self) -> bool {
        *self == Self::thesis()
    }

    /// The world and its features, checked.
    pub fn build(&self) -> Result<(SensorWorld, SensorFeatures)> {
        Ok((
            SensorWorld::new(self.layout.clone(), self.params)?,
            self.features,
        ))
    }
}

/// The agent's state: position, heading, and the environment features it
/// sensed there (F_e, each 0 or 1).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SensorState {
    /// Position.
    pub pos: Vec2,
    /// Heading, radians: the direction of the last attempted move.
    pub heading: f64,
    /// The environment feature vector sensed in this state.
    pub fe: [f64; fe::LEN],
}

/// The ch. 3 world as an [`Environment`]. It never ends an episode by
/// itself: tasks decide their goals, a time limit truncates.
///
/// ```
/// use evobot_sim::sensor_world::{SensorWorld, fe};
/// use rl_core::prelude::*;
///
/// let mut world = SensorWorld::thesis();
/// let mut rng = Seed::root(1).rng();
/// let s = world.reset(&mut rng);
/// assert!(world.layout().is_free(s.pos));
/// let step = world.step(SensorWorld::HOLD, &mut rng)?;
/// assert_eq!(step.state.pos, s.pos);
/// assert_eq!(step.state.fe.len(), fe::LEN);
/// # Ok::<(), rl_core::RlError>(())
/// ```
#[derive(Debug, Clone)]
pub struct SensorWorld {
    layout: Layout,
    params: SensorParams,
    state: SensorState,
}

/// The eight move directions, counter-clockwise from east, in radians.
fn direction(action: usize) -> f64 {
    action as f64 * std::f64::consts::FRAC_PI_4
}

/// The published displacement's sign on each axis (`transition.m`: the
/// diagonals move on both axes), `(0, 0)` for hold.
fn axis_signs(action: usize) -> (f64, f64) {
    const SIGNS: [(f64, f64); 9] = [
        (1.0, 0.0),
        (1.0, 1.0),
        (0.0, 1.0),
        (-1.0, 1.0),
        (-1.0, 0.0),
        (-1.0, -1.0),
        (0.0, -1.0),
        (1.0, -1.0),
        (0.0, 0.0),
    ];
    SIGNS.get(action).copied().unwrap_or((0.0, 0.0))
}

impl SensorWorld {
    /// Number of actions: 8 moves and hold.
    pub const ACTIONS: usize = 9;
    /// The hold action.
    pub const HOLD: usize = 8;

    /// The world with our layout and the thesis's constants.
    pub fn thesis() -> Self {
        Self::new(Layout::thesis(), SensorParams::thesis()).expect("the thesis layout is valid")
    }

    /// A world with `layout` and `params`; rejects non-positive sizes,
    /// speeds, steps or ranges and negative noise.
    pub fn new(layout: Layout, params: SensorParams) -> Result<Self> {
        for (name, v) in [
            ("world size", layout.size),
            ("speed", params.speed),
            ("dt", params.dt),
            ("sensor range", params.sensor_range),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(ParamError::OutOfRange {
                    name,
                    range: "(0, inf)",
                    value: v,
                }
                .into());
            }
        }
        if !(params.noise.is_finite() && params.noise >= 0.0) {
            return Err(ParamError::OutOfRange {
                name: "sensor noise",
                range: "[0, inf)",
                value: params.noise,
            }
            .into());
        }
        let mut probabilities = Vec::new();
        if let Motion::Published { success } = params.motion {
            probabilities.push(("transition probability", success));
        }
        if let Probes::Points { outside } = params.probes {
            probabilities.push(("probe reading outside the grid", outside));
        }
        if let RegionSensing::Dropout { on } = params.regions {
            probabilities.push(("region sensor reading", on));
        }
        for (name, p) in probabilities {
            rl_core::params::Probability::new(p).map_err(|_| ParamError::OutOfRange {
                name,
                range: "[0, 1]",
                value: p,
            })?;
        }
        if let Walls::Cells { side, blocks } = &layout.walls {
            if f64::from(*side) != layout.size {
                return Err(ParamError::OutOfRange {
                    name: "wall grid side (must equal the world size)",
                    range: "{size}",
                    value: f64::from(*side),
                }
                .into());
            }
            for b in blocks {
                for [lo, hi] in [b.x, b.y] {
                    if lo < 1 || lo > hi || hi > *side {
                        return Err(ParamError::OutOfRange {
                            name: "wall cell block (1-based, first <= last <= side)",
                            range: "[1, side]",
                            value: f64::from(if lo < 1 || lo > hi { lo } else { hi }),
                        }
                        .into());
                    }
                }
            }
        }
        let centre = Vec2::new(layout.size / 2.0, layout.size / 2.0);
        Ok(SensorWorld {
            state: SensorState {
                pos: centre,
                heading: 0.0,
                fe: [0.0; fe::LEN],
            },
            layout,
            params,
        })
    }

    /// The layout.
    pub fn layout(&self) -> &Layout {
        &self.layout
    }

    /// The sensor and motion constants.
    pub fn params(&self) -> &SensorParams {
        &self.params
    }

    /// What the sensors report at `pos` facing `heading`, with noise drawn
    /// from `rng` (pass `noise = false` for the noiseless truth).
    pub fn sense<R: Rng + ?Sized>(
        &self,
        pos: Vec2,
        heading: f64,
        noise: bool,
        rng: &mut R,
    ) -> [f64; fe::LEN] {
        let p = &self.params;
        let sd = if noise { p.noise } else { 0.0 };
        let gauss = |scale: f64, rng: &mut R| -> f64 {
            if sd == 0.0 {
                0.0
            } else {
                // sd > 0 and finite: the constructor checked it.
                Normal::new(0.0, sd * scale).map_or(0.0, |n| n.sample(rng))
            }
        };
        let mut out = [0.0; fe::LEN];
        let l = &self.layout;
        let offsets = [-p.sensor_spread, 0.0, p.sensor_spread];
        let seen = match p.probes {
            Probes::Rays => offsets.iter().any(|off| {
                // Noise on the reading, 5 % of the sensor's reach.
                let r = l.range(pos, heading + off).min(p.sensor_range * 2.0);
                r + gauss(p.sensor_range, rng) < p.sensor_range
            }),
            // Every probe is read (each may draw), as `range_sensor.m` does.
            Probes::Points { outside } => offsets
                .iter()
                .map(|off| {
                    let q = pos.along(Vec2::from_angle(heading + off), p.sensor_range);
                    if q.x >= l.size || q.x <= 1.0 || q.y >= l.size || q.y <= 1.0 {
                        !noise || rng.random_bool(outside)
                    } else {
                        l.is_wall_cell(q)
                    }
                })
                .fold(false, |a, b| a | b),
        };
        out[fe::OBSTACLE] = f64::from(u8::from(seen));
        let light_in = l.within(Region::Disc(l.light), pos);
        let rough_in = l.within(l.rough, pos);
        match p.regions {
            RegionSensing::Gaussian => {
                // Light and roughness: a unit signal in the region, 0
                // outside, plus noise, thresholded at one half.
                let light = f64::from(u8::from(light_in));
                out[fe::LIGHT] = f64::from(u8::from(light + gauss(1.0, rng) >= 0.5));
                let rough = f64::from(u8::from(rough_in));
                out[fe::ROUGH] = f64::from(u8::from(rough + gauss(1.0, rng) >= 0.5));
            }
            RegionSensing::Dropout { on } => {
                let mut read = |inside: bool| {
                    let hit = inside && (!noise || rng.random_bool(on));
                    f64::from(u8::from(hit))
                };
                out[fe::LIGHT] = read(light_in);
                out[fe::ROUGH] = read(rough_in);
            }
        }
        out[fe::TARGET] = match p.target {
            TargetSensing::RelativeGaussian => {
                // Range to the target, measured with 5 % relative noise.
                let d = pos.distance(l.target.centre);
                let measured = d * (1.0 + gauss(1.0, rng));
                f64::from(u8::from(match l.edges {
                    Edges::Closed => measured <= l.target.radius,
                    Edges::Open => measured < l.target.radius,
                }))
            }
            TargetSensing::Exact => f64::from(u8::from(l.within(Region::Disc(l.target), pos))),
        };
        out
    }

    /// A uniformly random free position ([`Starts::Uniform`]), or a random
    /// free lattice point ([`Starts::Lattice`]).
    pub fn random_free<R: Rng + ?Sized>(&self, rng: &mut R) -> Vec2 {
        let size = self.layout.size;
        // Checked positive by the constructor; at least one lattice point.
        let n = (size.floor() as u32).max(1);
        loop {
            let p = match self.params.starts {
                Starts::Uniform => {
                    Vec2::new(rng.random_range(0.0..size), rng.random_range(0.0..size))
                }
                Starts::Lattice => Vec2::new(
                    f64::from(rng.random_range(1..=n)),
                    f64::from(rng.random_range(1..=n)),
                ),
            };
            if self.layout.is_free(p) {
                return p;
            }
        }
    }

    /// Where a move with `action` from `pos` is meant to end, with the
    /// published slip drawn from `rng` ([`Motion::Published`]).
    fn destination<R: Rng + ?Sized>(&self, pos: Vec2, action: usize, rng: &mut R) -> Vec2 {
        let step = self.params.speed * self.params.dt;
        match self.params.motion {
            Motion::Exact => pos.along(Vec2::from_angle(direction(action)), step),
            Motion::Published { success } => {
                // `noise=((0.5-(-0.5))/randi(100))-0.5`, drawn every call.
                let u = 1.0 / f64::from(rng.random_range(1..=100u32)) - 0.5;
                let (dx, dy) = axis_signs(action);
                if rng.random_bool(success) {
                    Vec2::new(pos.x + dx * step, pos.y + dy * step)
                } else {
                    let slip = |d: f64| if d == 0.0 { u } else { d * step * u };
                    Vec2::new(pos.x + slip(dx), pos.y + slip(dy))
                }
            }
        }
    }

    /// Places the agent at `pos` facing `heading` and senses there.
    pub fn place<R: Rng + ?Sized>(&mut self, pos: Vec2, heading: f64, rng: &mut R) -> SensorState {
        let fe = self.sense(pos, heading, true, rng);
        self.state = SensorState { pos, heading, fe };
        self.state.clone()
    }
}

impl Environment for SensorWorld {
    type State = SensorState;

    fn num_actions(&self) -> usize {
        Self::ACTIONS
    }

    fn state(&self) -> &SensorState {
        &self.state
    }

    /// A random free position ([`Starts`]) and heading.
    fn reset<R: Rng + ?Sized>(&mut self, rng: &mut R) -> SensorState {
        let pos = self.random_free(rng);
        let heading = match self.params.starts {
            Starts::Uniform => direction(rng.random_range(0..8)),
            Starts::Lattice => rng.random_range(0.0..std::f64::consts::TAU),
        };
        self.place(pos, heading, rng)
    }

    fn step<R: Rng + ?Sized>(&mut self, action: usize, rng: &mut R) -> Result<Step<SensorState>> {
        check_action(action, Self::ACTIONS)?;
        let (pos0, heading0) = (self.state.pos, self.state.heading);
        let exact_hold = action == Self::HOLD && self.params.motion == Motion::Exact;
        let (pos, heading, events) = if exact_hold {
            (pos0, heading0, Events::NONE)
        } else {
            let heading = if action == Self::HOLD {
                heading0
            } else {
                direction(action)
            };
            let target = self.destination(pos0, action, rng);
            match (self.layout.move_is_clear(pos0, target), self.params.blocked) {
                (true, _) => (target, heading, Events::NONE),
                (false, Blocked::Bump) => (pos0, heading, Events::BUMP),
                (false, Blocked::Stay) => (pos0, heading0, Events::NONE),
            }
        };
        let state = self.place(pos, heading, rng);
        Ok(Step {
            state,
            events,
            status: EpisodeStatus::Running,
        })
    }
}

/// The full feature vector F = F_a + F_e of section 3.3.1: 100 one-hot bins
/// per axis (F_a, 200 features) followed by the 4 binary environment
/// features (F_e), 204 in all. Active: one x bin, one y bin, and each
/// environment feature that is on.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SensorFeatures {
    size: f64,
    bins: usize,
    #[serde(default, skip_serializing_if = "is_default")]
    binning: Binning,
}

/// How a coordinate is mapped to its bin.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum Binning {
    /// Our reading of section 3.3.1: `bins` equal bins over `[0, size]`
    /// (0.3 units each for 100 bins over 30).
    #[default]
    Equal,
    /// The published `sense_world.m` (lines 11-16): the 1-based bin
    /// `round(x)` of `bins`, i.e. unit bins centred on the integers; in the
    /// 30 x 30 world only 30 of each axis's 100 bins are ever active.
    Rounded,
}

impl SensorFeatures {
    /// `bins` per axis over a world of side `size`.
    pub fn new(size: f64, bins: usize) -> Result<Self> {
        rl_core::params::nonzero("bins", bins)?;
        if !(size.is_finite() && size > 0.0) {
            return Err(ParamError::OutOfRange {
                name: "world size",
                range: "(0, inf)",
                value: size,
            }
            .into());
        }
        Ok(SensorFeatures {
            size,
            bins,
            binning: Binning::Equal,
        })
    }

    /// The same features with `binning`.
    pub fn with_binning(mut self, binning: Binning) -> Self {
        self.binning = binning;
        self
    }

    /// The thesis's 100 bins per axis over 30 units.
    pub fn thesis() -> Self {
        SensorFeatures {
            size: 30.0,
            bins: 100,
            binning: Binning::Equal,
        }
    }

    /// The published features: 100 bins per axis, unit bins `round(x)`
    /// ([`Binning::Rounded`]); 204 features as ours.
    ///
    /// ```
    /// use evobot_sim::geometry::Vec2;
    /// use evobot_sim::sensor_world::{SensorFeatures, SensorState};
    /// use rl_core::features::FeatureMap;
    /// let s = SensorState { pos: Vec2::new(2.5, 29.4), heading: 0.0, fe: [0.0; 4] };
    /// // round(2.5) = 3 and round(29.4) = 29, 1-based.
    /// assert_eq!(SensorFeatures::author().features(&s)?.indices(), &[2, 128]);
    /// # Ok::<(), rl_core::RlError>(())
    /// ```
    pub fn author() -> Self {
        Self::thesis().with_binning(Binning::Rounded)
    }

    fn bin(&self, v: f64) -> usize {
        match self.binning {
            Binning::Equal => {
                ((v / self.size * self.bins as f64).floor().max(0.0) as usize).min(self.bins - 1)
            }
            Binning::Rounded => ((v.round() - 1.0).max(0.0) as usize).min(self.bins - 1),
        }
    }
}

impl FeatureMap<SensorState> for SensorFeatures {
    fn dim(&self) -> usize {
        2 * self.bins + fe::LEN
    }

    fn write(&self, s: &SensorState, out: &mut ActiveFeatures) -> Result<()> {
        out.expect_dim(FeatureMap::<SensorState>::dim(self))?;
        if !(s.pos.x.is_finite() && s.pos.y.is_finite()) {
            return Err(rl_core::RlError::NonFinite {
                what: "position",
                value: if s.pos.x.is_finite() {
                    s.pos.y
                } else {
                    s.pos.x
                },
            });
        }
        out.clear();
        out.push(self.bin(s.pos.x))?;
        out.push(self.bins + self.bin(s.pos.y))?;
        for (j, &v) in s.fe.iter().enumerate() {
            if v >= 0.5 {
                out.push(2 * self.bins + j)?;
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rl_core::seed::Seed;
    use std::collections::BTreeSet;

    fn author() -> SensorWorld {
        SensorWorldConfig::author().build().unwrap().0
    }

    fn with_params(f: impl FnOnce(&mut SensorParams)) -> SensorWorld {
        let mut p = SensorParams::author();
        f(&mut p);
        SensorWorld::new(Layout::author(), p).unwrap()
    }

    #[test]
    fn thesis_config_serialises_without_the_author_fields() {
        let json = serde_json::to_string(&SensorParams::thesis()).unwrap();
        for key in ["motion", "blocked", "probes", "regions", "target", "starts"] {
            assert!(!json.contains(key), "{key} written for the thesis's params");
        }
        let json = serde_json::to_string(&Layout::thesis()).unwrap();
        assert!(!json.contains("walls") && !json.contains("edges"));
        assert!(SensorWorldConfig::default().is_thesis());
        let author = SensorWorldConfig::author();
        let back: SensorWorldConfig =
            serde_json::from_str(&serde_json::to_string(&author).unwrap()).unwrap();
        assert_eq!(back, author);
    }

    #[test]
    fn published_moves_are_1_6_per_axis_blocked_moves_stay_and_walls_can_be_jumped() {
        let mut w = with_params(|p| p.motion = Motion::Published { success: 1.0 });
        let mut rng = Seed::root(1).rng();
        w.place(Vec2::new(5.0, 5.0), 0.3, &mut rng);
        let s = w.step(1, &mut rng).unwrap(); // north-east
        assert_eq!(s.state.pos, Vec2::new(6.6, 6.6));
        assert!((s.state.heading - std::f64::consts::FRAC_PI_4).abs() < 1e-12);
        // Into the border wall: the whole state stays, no bump.
        w.place(Vec2::new(28.9, 5.0), 1.0, &mut rng);
        let s = w.step(0, &mut rng).unwrap();
        assert_eq!((s.state.pos, s.state.heading), (Vec2::new(28.9, 5.0), 1.0));
        assert!(s.events.is_empty());
        // Over the one-cell L: 11.9 (cell 12) to 13.5 (cell 14).
        w.place(Vec2::new(11.9, 5.0), 0.0, &mut rng);
        let s = w.step(0, &mut rng).unwrap();
        assert!((s.state.pos.x - 13.5).abs() < 1e-12, "{:?}", s.state.pos);
    }

    #[test]
    fn failed_moves_slip_by_the_published_noise() {
        let mut w = with_params(|p| p.motion = Motion::Published { success: 0.0 });
        let mut rng = Seed::root(2).rng();
        for _ in 0..200 {
            w.place(Vec2::new(15.0, 20.0), 0.0, &mut rng);
            let s = w.step(0, &mut rng).unwrap(); // east
            let (dx, dy) = (s.state.pos.x - 15.0, s.state.pos.y - 20.0);
            // dx = 1.6 u and dy = u with u = 1/k - 1/2.
            assert!((dx - 1.6 * dy).abs() < 1e-9, "{dx} {dy}");
            assert!(dy > -0.5 && dy <= 0.5);
            let k = 1.0 / (dy + 0.5);
            assert!((k - k.round()).abs() < 1e-6 && (1.0..=100.0).contains(&k.round()));
        }
        // Hold slips by u on both axes.
        w.place(Vec2::new(15.0, 20.0), 0.0, &mut rng);
        let s = w.step(SensorWorld::HOLD, &mut rng).unwrap();
        assert_eq!(s.state.pos.x - 15.0, s.state.pos.y - 20.0);
    }

    #[test]
    fn light_and_rough_drop_out_and_probes_outside_the_grid_are_noisy() {
        let w = author();
        let mut rng = Seed::root(3).rng();
        let n = 4000;
        let (mut light, mut rough, mut wall) = (0, 0, 0);
        for _ in 0..n {
            light += w.sense(Vec2::new(20.0, 12.0), 0.0, true, &mut rng)[fe::LIGHT] as u32;
            rough += w.sense(Vec2::new(3.0, 26.0), 0.0, true, &mut rng)[fe::ROUGH] as u32;
            // Facing west at x = 2: the centre probe at x = 1 is outside
            // the grid (read 1 with probability 0.95), the side probes at
            // x = 2 + cos(180 -+ 72 deg) = 1.69 see the free cell 2.
            let f = w.sense(Vec2::new(2.0, 10.0), std::f64::consts::PI, true, &mut rng);
            wall += f[fe::OBSTACLE] as u32;
        }
        for (name, c) in [("light", light), ("rough", rough), ("probe", wall)] {
            let p = f64::from(c) / f64::from(n);
            assert!((p - 0.95).abs() < 0.015, "{name} {p}");
        }
        // Outside a disc nothing is read; exactly on its edge neither.
        let f = w.sense(Vec2::new(23.0, 12.0), 0.0, true, &mut rng);
        assert_eq!(f[fe::LIGHT], 0.0);
        // The target test is noiseless and open.
        assert_eq!(
            w.sense(Vec2::new(26.0, 27.0), 0.0, true, &mut rng)[fe::TARGET],
            1.0
        );
        assert_eq!(
            w.sense(Vec2::new(25.0, 28.0), 0.0, true, &mut rng)[fe::TARGET],
            0.0
        );
        // Inside the grid, a probe reads its cell without noise.
        let f = w.sense(Vec2::new(12.2, 5.0), 0.0, true, &mut rng); // probe at 13.2
        assert_eq!(f[fe::OBSTACLE], 1.0);
        let f = w.sense(Vec2::new(10.0, 5.0), 0.0, true, &mut rng);
        assert_eq!(f[fe::OBSTACLE], 0.0);
    }

    #[test]
    fn lattice_starts_are_free_integer_cells() {
        let mut w = author();
        let mut rng = Seed::root(4).rng();
        let mut seen = BTreeSet::new();
        for _ in 0..5000 {
            let s = w.reset(&mut rng);
            assert_eq!(s.pos.x, s.pos.x.round());
            assert_eq!(s.pos.y, s.pos.y.round());
            assert!(w.layout().is_free(s.pos));
            assert!((0.0..std::f64::consts::TAU).contains(&s.heading));
            seen.insert((s.pos.x as u32, s.pos.y as u32));
        }
        // 28 x 28 inner cells minus the L's 14 + 8 inner cells: 762.
        assert!(seen.len() > 740 && seen.len() <= 762, "{}", seen.len());
        assert!(
            seen.iter()
                .all(|&(x, y)| (2..=29).contains(&x) && (2..=29).contains(&y))
        );
    }

    #[test]
    fn bad_configurations_are_typed_errors() {
        let bad_params: Vec<SensorParams> = vec![
            SensorParams {
                motion: Motion::Published { success: 1.5 },
                ..SensorParams::author()
            },
            SensorParams {
                regions: RegionSensing::Dropout { on: f64::NAN },
                ..SensorParams::author()
            },
            SensorParams {
                probes: Probes::Points { outside: -0.1 },
                ..SensorParams::author()
            },
        ];
        for p in bad_params {
            assert!(SensorWorld::new(Layout::author(), p).is_err(), "{p:?}");
        }
        let mut l = Layout::author();
        if let Walls::Cells { blocks, .. } = &mut l.walls {
            blocks.push(CellBlock {
                x: [3, 31],
                y: [1, 1],
            });
        }
        assert!(SensorWorld::new(l, SensorParams::author()).is_err());
        let l = Layout {
            size: 20.0,
            ..Layout::author()
        };
        assert!(SensorWorld::new(l, SensorParams::author()).is_err());
    }
}
