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
    pub rough: Rect,
    /// The target region.
    pub target: Circle,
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
            rough: Rect::new(0.0, 20.0, 9.0, 30.0),
            target: Circle::new(25.0, 24.0, 3.5),
        }
    }

    /// Whether `p` is inside the world and outside every obstacle.
    pub fn is_free(&self, p: Vec2) -> bool {
        p.x >= 0.0
            && p.y >= 0.0
            && p.x <= self.size
            && p.y <= self.size
            && !self.obstacles.iter().any(|o| o.contains(p))
    }

    /// Whether the straight move from `a` to `b` stays in the world and
    /// clear of every obstacle.
    pub fn move_is_clear(&self, a: Vec2, b: Vec2) -> bool {
        self.is_free(b) && !self.obstacles.iter().any(|o| o.hits_segment(a, b))
    }

    /// Distance from `p` along direction `theta` to the nearest obstacle or
    /// wall (walls are the world's edges).
    pub fn range(&self, p: Vec2, theta: f64) -> f64 {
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
        }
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
        let mut gauss = |scale: f64| -> f64 {
            if sd == 0.0 {
                0.0
            } else {
                // sd > 0 and finite: the constructor checked it.
                Normal::new(0.0, sd * scale).map_or(0.0, |n| n.sample(rng))
            }
        };
        let mut out = [0.0; fe::LEN];
        let seen = [-p.sensor_spread, 0.0, p.sensor_spread].iter().any(|off| {
            // Noise on the reading, 5 % of the sensor's reach.
            let r = self
                .layout
                .range(pos, heading + off)
                .min(p.sensor_range * 2.0);
            r + gauss(p.sensor_range) < p.sensor_range
        });
        out[fe::OBSTACLE] = f64::from(u8::from(seen));
        // Light and roughness: a unit signal in the region, 0 outside, plus
        // noise, thresholded at one half.
        let light = f64::from(u8::from(self.layout.light.contains(pos)));
        out[fe::LIGHT] = f64::from(u8::from(light + gauss(1.0) >= 0.5));
        let rough = f64::from(u8::from(self.layout.rough.contains(pos)));
        out[fe::ROUGH] = f64::from(u8::from(rough + gauss(1.0) >= 0.5));
        // Range to the target, measured with 5 % relative noise.
        let d = pos.distance(self.layout.target.centre);
        out[fe::TARGET] = f64::from(u8::from(
            d * (1.0 + gauss(1.0)) <= self.layout.target.radius,
        ));
        out
    }

    /// A uniformly random free position.
    pub fn random_free<R: Rng + ?Sized>(&self, rng: &mut R) -> Vec2 {
        loop {
            let p = Vec2::new(
                rng.random_range(0.0..self.layout.size),
                rng.random_range(0.0..self.layout.size),
            );
            if self.layout.is_free(p) {
                return p;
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

    /// A uniformly random free position and heading.
    fn reset<R: Rng + ?Sized>(&mut self, rng: &mut R) -> SensorState {
        let pos = self.random_free(rng);
        let heading = direction(rng.random_range(0..8));
        self.place(pos, heading, rng)
    }

    fn step<R: Rng + ?Sized>(&mut self, action: usize, rng: &mut R) -> Result<Step<SensorState>> {
        check_action(action, Self::ACTIONS)?;
        let s = &self.state;
        let (pos, heading, events) = if action == Self::HOLD {
            (s.pos, s.heading, Events::NONE)
        } else {
            let heading = direction(action);
            let target = s.pos.along(
                Vec2::from_angle(heading),
                self.params.speed * self.params.dt,
            );
            if self.layout.move_is_clear(s.pos, target) {
                (target, heading, Events::NONE)
            } else {
                (s.pos, heading, Events::BUMP)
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
        Ok(SensorFeatures { size, bins })
    }

    /// The thesis's 100 bins per axis over 30 units.
    pub fn thesis() -> Self {
        SensorFeatures {
            size: 30.0,
            bins: 100,
        }
    }

    fn bin(&self, v: f64) -> usize {
        ((v / self.size * self.bins as f64).floor().max(0.0) as usize).min(self.bins - 1)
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
