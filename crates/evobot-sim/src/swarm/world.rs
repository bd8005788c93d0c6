//! [`Swarm`]: many EvoBots in one arena.
//!
//! One [`Swarm::step`] of `dt` seconds:
//!
//! 1. **propose** (parallel): every robot runs its motors and firmware
//!    speed loop over the step and proposes the arc its treads drive
//!    ([`Fidelity::Lean`]: its treads track their set-points and the
//!    heading vector turns, see [`LeanParams`](super::LeanParams));
//! 2. **screen** (parallel): a robot whose arc end overlaps no wall, no
//!    obstacle, and neither the start nor the end of any other robot's arc
//!    is *free* and moves to its arc end;
//! 3. **resolve** (in robot order): every other robot reaches its arc end
//!    if that is now clear, or else moves along the arc's chord to its
//!    first contact with the walls or every other robot's *current* body
//!    (closed form, [`contact`](super::contact); bisection when an
//!    obstacle objects), keeping its rotation: it is blocked and its
//!    treads slip. Groups of robots too far apart to touch this step run
//!    in parallel with the serial loop's answer (`resolve`);
//! 4. **sense** (parallel): the optical flow sees each body's real motion;
//!    robots whose packet is due cast their IR rays (walls, obstacles and
//!    other robots) and send a packet.
//!
//! **No overlap, ever.** A robot's start pose never overlaps any other
//! body's current pose: free robots' ends were screened against every
//! start, and each resolved robot was checked against the bodies that were
//! current when its turn came. So staying put is always free, and
//! by induction no two bodies overlap after any step (touching is allowed).
//!
//! **Determinism.** Every random draw comes from the robot's own stream
//! (`seed.child("swarm robot").index(i)`), the parallel parts compute
//! each robot's result from the step's start alone, and the resolution
//! gives the serial index-order loop's answer whatever the threads, so
//! the same seed gives the same trajectories bit for bit on any number of
//! threads (rayon's pool; tested for 1 and 2). Swarms of at most 256
//! robots step on the calling thread (the pool's hand-over costs more);
//! larger ones hand the whole step to the pool as one job, not each phase.
//! IR rays stop at the distance beyond which the reading, for the noise
//! already drawn, is `-1` whatever lies there (`IrParams::blind_beyond`):
//! the readings are the same, bit for bit.
//!
//! **Cost.** One uniform grid (rebuilt each step, O(N)) serves the screen,
//! the resolution and the IR rays, so a step costs O(N) for a bounded
//! density.

use super::SwarmError;
use super::bot::{Bot, LeanStep, Proposal};
use super::params::{Fidelity, IrSampling, PacketSchedule, SwarmParams};
use super::resolve::{Resolver, Scene};
use super::sensors::SwarmReading;
use super::spatial::Grid;
use crate::evobot::ImuReading;
use crate::evobot::arena::{Arena, Obstacle};
use crate::evobot::kinematics::{Pose, wrap_angle};
use crate::evobot::power::read_current_ma;
use crate::evobot::reckon::{FlowCalibration, FlowSensors};
use crate::geometry::Vec2;
use rand::{Rng, RngExt};
use rayon::prelude::*;
use rl_core::seed::Seed;
use std::f64::consts::TAU;

/// Robots per rayon task.
const MIN_PER_TASK: usize = 128;
/// Swarms up to this size step on the calling thread: handing so few
/// robots to rayon's pool costs more than stepping them (the results are
/// the same either way, each robot's part depending on the step's start
/// alone).
const SEQUENTIAL_MAX: usize = 2 * MIN_PER_TASK;

/// Many simulated EvoBots in one arena (see the module docs for a step).
///
/// ```
/// use evobot_sim::evobot::arena::Arena;
/// use evobot_sim::evobot::kinematics::Pose;
/// use evobot_sim::swarm::{Swarm, SwarmParams};
/// use rl_core::seed::Seed;
///
/// let mut s = Swarm::new(SwarmParams::default(), Arena::thesis(), Seed::root(1))?;
/// // Two robots driving head on: they stop touching, their encoders still count.
/// s.add_robot(Pose::new(700.0, 900.0, 0.0))?;
/// s.add_robot(Pose::new(1100.0, 900.0, std::f64::consts::PI))?;
/// s.set_wheel_speeds(0, 100, 100)?;
/// s.set_wheel_speeds(1, 100, 100)?;
/// for _ in 0..100 {
///     s.step(0.05)?;
///     // The firmware's obstacle stop would halt them: keep pushing.
///     s.set_wheel_speeds(0, 100, 100)?;
///     s.set_wheel_speeds(1, 100, 100)?;
/// }
/// let (a, b) = (s.pose(0)?, s.pose(1)?);
/// let gap = ((a.x - b.x).powi(2) + (a.y - b.y).powi(2)).sqrt();
/// assert!(gap >= 120.0 && gap < 125.0);
/// assert!(s.is_blocked(0)? && s.is_blocked(1)?);
/// # Ok::<(), evobot_sim::swarm::SwarmError>(())
/// ```
#[derive(Debug, Clone)]
pub struct Swarm {
    params: SwarmParams,
    arena: Arena,
    seed: Seed,
    time_ms: f64,
    poses: Vec<Pose>,
    centres: Vec<Vec2>,
    bots: Vec<Bot>,
    grid: Grid,
    grid_fresh: bool,
    /// The obstacles' bounding boxes, for [`FreeSpace`].
    free_space: FreeSpace,
    resolver: Resolver,
    proposals: Vec<Proposal>,
    free: Vec<bool>,
    packets: Vec<SwarmReading>,
    spare_centres: Vec<Vec2>,
    spare_poses: Vec<Pose>,
    /// `(cos, sin)` of the IR sensors' angles, for [`Fidelity::Lean`]'s
    /// ray directions (the heading vector turned by them).
    ir_turns: [Vec2; 3],
}

/// [`Arena::body_is_free`] with a shortcut: a body clear of every
/// obstacle's bounding box (by a margin far above the rounding of the exact
/// test) is free if it is inside the walls, and the exact test runs only
/// near an obstacle. The answer is the exact test's in every case.
#[derive(Debug, Clone)]
pub(crate) struct FreeSpace {
    width: f64,
    height: f64,
    /// `[min x, min y, max x, max y]` of each obstacle.
    boxes: Vec<[f64; 4]>,
}

impl FreeSpace {
    fn new(arena: &Arena) -> Self {
        let boxes = arena
            .obstacles()
            .iter()
            .map(|o| match o {
                Obstacle::Box(r) => [r.min.x, r.min.y, r.max.x, r.max.y],
                Obstacle::Disc(c) => [
                    c.centre.x - c.radius,
                    c.centre.y - c.radius,
                    c.centre.x + c.radius,
                    c.centre.y + c.radius,
                ],
            })
            .collect();
        FreeSpace {
            width: arena.width(),
            height: arena.height(),
            boxes,
        }
    }

    #[inline]
    pub(crate) fn body_is_free(&self, arena: &Arena, c: Vec2, r: f64) -> bool {
        // The walls, as `Arena::body_is_free` tests them.
        if !(c.x - r >= 0.0 && c.y - r >= 0.0 && c.x + r <= self.width && c.y + r <= self.height) {
            return false;
        }
        // Further than `m > r` from a box is further than `r` from what it
        // holds; `hypot`'s rounding (1e-16 relative) is far below 1e-6 mm.
        let m = r * (1.0 + 1e-9) + 1e-6;
        let clear = self
            .boxes
            .iter()
            .all(|b| c.x < b[0] - m || c.y < b[1] - m || c.x > b[2] + m || c.y > b[3] + m);
        clear || arena.body_is_free(c, r)
    }
}

#[inline]
fn centre(p: Pose) -> Vec2 {
    Vec2::new(p.x, p.y)
}

#[inline]
fn dist2(a: Vec2, b: Vec2) -> f64 {
    let (dx, dy) = (a.x - b.x, a.y - b.y);
    dx * dx + dy * dy
}

impl Swarm {
    /// An arena with no robots yet; robot `i`'s noise comes from
    /// `seed.child("swarm robot").index(i)`.
    pub fn new(params: SwarmParams, arena: Arena, seed: Seed) -> Result<Self, SwarmError> {
        params.check()?;
        let free_space = FreeSpace::new(&arena);
        Ok(Swarm {
            params,
            arena,
            seed,
            time_ms: 0.0,
            poses: Vec::new(),
            centres: Vec::new(),
            bots: Vec::new(),
            grid: Grid::default(),
            grid_fresh: false,
            free_space,
            resolver: Resolver::default(),
            proposals: Vec::new(),
            free: Vec::new(),
            packets: Vec::new(),
            spare_centres: Vec::new(),
            spare_poses: Vec::new(),
            ir_turns: each3(|k| Vec2::from_angle(params.robot.ir.angles_deg[k].to_radians())),
        })
    }

    /// A swarm with the same constants and arena, no robots, time 0, and
    /// robot noise from `seed` (cannot fail: both were checked).
    ///
    /// ```
    /// use evobot_sim::evobot::arena::Arena;
    /// use evobot_sim::evobot::kinematics::Pose;
    /// use evobot_sim::swarm::{Swarm, SwarmParams};
    /// use rl_core::seed::Seed;
    ///
    /// let mut s = Swarm::new(SwarmParams::default(), Arena::thesis(), Seed::root(0))?;
    /// s.add_robot(Pose::new(900.0, 900.0, 0.0))?;
    /// let fresh = s.empty_like(Seed::root(1));
    /// assert!(fresh.is_empty() && fresh.arena() == s.arena());
    /// # Ok::<(), evobot_sim::swarm::SwarmError>(())
    /// ```
    pub fn empty_like(&self, seed: Seed) -> Swarm {
        Swarm {
            params: self.params,
            arena: self.arena.clone(),
            seed,
            time_ms: 0.0,
            poses: Vec::new(),
            centres: Vec::new(),
            bots: Vec::new(),
            grid: Grid::default(),
            grid_fresh: false,
            free_space: self.free_space.clone(),
            resolver: Resolver::default(),
            proposals: Vec::new(),
            free: Vec::new(),
            packets: Vec::new(),
            spare_centres: Vec::new(),
            spare_poses: Vec::new(),
            ir_turns: self.ir_turns,
        }
    }

    /// The constants.
    pub fn params(&self) -> &SwarmParams {
        &self.params
    }

    /// The arena.
    pub fn arena(&self) -> &Arena {
        &self.arena
    }

    /// Number of robots.
    pub fn len(&self) -> usize {
        self.bots.len()
    }

    /// Whether the arena holds no robot.
    pub fn is_empty(&self) -> bool {
        self.bots.is_empty()
    }

    /// World time, seconds.
    pub fn time_s(&self) -> f64 {
        self.time_ms / 1000.0
    }

    /// Every robot's true pose (ground truth), in robot order.
    pub fn poses(&self) -> &[Pose] {
        &self.poses
    }

    fn index(&self, robot: usize) -> Result<usize, SwarmError> {
        if robot < self.bots.len() {
            Ok(robot)
        } else {
            Err(SwarmError::NoSuchRobot {
                robot,
                len: self.bots.len(),
            })
        }
    }

    /// Robot `robot`'s true pose.
    pub fn pose(&self, robot: usize) -> Result<Pose, SwarmError> {
        Ok(self.poses[self.index(robot)?])
    }

    /// Whether robot `robot` could not follow its arc in the last step
    /// (a wall, an obstacle or another robot was in the way).
    pub fn is_blocked(&self, robot: usize) -> Result<bool, SwarmError> {
        Ok(self.bots[self.index(robot)?].blocked)
    }

    /// Robot `robot`'s encoder counts `[left, right]` (cumulative, X4).
    pub fn encoder_counts(&self, robot: usize) -> Result<[i32; 2], SwarmError> {
        Ok(self.bots[self.index(robot)?].encoder_counts(&self.params))
    }

    /// Robot `robot`'s true cumulative tread travel `[left, right]`, mm.
    pub fn wheel_travel_mm(&self, robot: usize) -> Result<[f64; 2], SwarmError> {
        Ok(self.bots[self.index(robot)?].wheel_travel_mm)
    }

    /// Robot `robot`'s motor outputs `[left, right]`, -100..=100.
    pub fn motor_outputs(&self, robot: usize) -> Result<[i32; 2], SwarmError> {
        Ok(self.bots[self.index(robot)?].outputs(&self.params))
    }

    /// Robot `robot`'s charge drawn from its battery, mAh.
    pub fn used_mah(&self, robot: usize) -> Result<f64, SwarmError> {
        Ok(self.bots[self.index(robot)?].battery.used_mah())
    }

    /// Robot `robot`'s latest IR readings `[left, centre, right]` (mm or
    /// -1), from its last packet or, with [`IrSampling::EveryStep`], the
    /// last step.
    pub fn ir_mm(&self, robot: usize) -> Result<[i32; 3], SwarmError> {
        Ok(self.bots[self.index(robot)?].ir)
    }

    /// The packets sent during the last step, in robot order (at most one
    /// per robot: the buffer is bounded by the swarm's size).
    pub fn packets(&self) -> &[SwarmReading] {
        &self.packets
    }

    /// The spatial index's cell side (mm) and cells along x and y.
    pub fn grid_shape(&self) -> (f64, usize, usize) {
        let (nx, ny) = self.grid.dims();
        (self.grid.cell(), nx, ny)
    }

    fn check_place(&self, robot: usize, pose: Pose) -> Result<(), SwarmError> {
        for (what, v) in [("x", pose.x), ("y", pose.y), ("heading", pose.theta)] {
            if !v.is_finite() {
                return Err(SwarmError::NotFinite {
                    robot,
                    what,
                    value: v,
                });
            }
        }
        let r = self.params.robot.body_radius_mm;
        if !self.arena.body_is_free(centre(pose), r) {
            return Err(SwarmError::OutsideArena {
                robot,
                x_mm: pose.x,
                y_mm: pose.y,
            });
        }
        Ok(())
    }

    /// Adds a robot booting now at `pose`; returns its index. Rejects a
    /// non-finite pose, a body outside the walls or in an obstacle, one
    /// overlapping another robot, and a full swarm. This checks against
    /// every robot (O(N)); [`Swarm::scatter`] places many at once.
    pub fn add_robot(&mut self, pose: Pose) -> Result<usize, SwarmError> {
        let i = self.bots.len();
        if i >= self.params.max_robots {
            return Err(SwarmError::Full {
                max: self.params.max_robots,
            });
        }
        self.check_place(i, pose)?;
        let two_r = 2.0 * self.params.robot.body_radius_mm;
        let c = centre(pose);
        if let Some((b, d2)) = self
            .centres
            .iter()
            .map(|&o| dist2(o, c))
            .enumerate()
            .find(|&(_, d2)| d2 < two_r * two_r)
        {
            return Err(SwarmError::Overlap {
                a: i,
                b,
                distance_mm: d2.sqrt(),
                needed_mm: two_r,
            });
        }
        self.push(pose);
        Ok(i)
    }

    fn push(&mut self, pose: Pose) {
        let i = self.bots.len() as u64;
        let rng = self.seed.child("swarm robot").index(i).rng();
        self.bots
            .push(Bot::new(&self.params, pose, self.time_ms, rng));
        self.poses.push(pose);
        self.centres.push(centre(pose));
        self.proposals.push(Proposal::default());
        self.free.push(false);
        self.grid_fresh = false;
    }

    /// Adds `n` robots at uniformly random free poses (headings uniform),
    /// drawn from `rng`, with at most `1000 n + 1000` attempts; if the
    /// arena is too crowded the robots placed so far stay and
    /// [`SwarmError::Crowded`] says how many.
    ///
    /// ```
    /// use evobot_sim::evobot::arena::Arena;
    /// use evobot_sim::swarm::{Swarm, SwarmParams};
    /// use rl_core::seed::Seed;
    ///
    /// let mut s = Swarm::new(SwarmParams::default(), Arena::new(6000.0, 6000.0)?, Seed::root(0))?;
    /// s.scatter(1000, &mut Seed::root(0).child("place").rng())?;
    /// assert_eq!(s.len(), 1000);
    /// # Ok::<(), Box<dyn std::error::Error>>(())
    /// ```
    pub fn scatter<R: Rng + ?Sized>(&mut self, n: usize, rng: &mut R) -> Result<(), SwarmError> {
        let start = self.bots.len();
        if n > self.params.max_robots.saturating_sub(start) {
            return Err(SwarmError::Full {
                max: self.params.max_robots,
            });
        }
        let r = self.params.robot.body_radius_mm;
        let (w, h) = (self.arena.width(), self.arena.height());
        let two_r = 2.0 * r;
        // A placement grid over every robot there will be: cells of at
        // least 2r, so the 3 x 3 block around a point holds every body it
        // could overlap.
        let mut grid = Grid::default();
        let mut placed = self.centres.clone();
        grid.rebuild(&placed, w, h, two_r);
        let mut pending: Vec<Vec2> = Vec::new();
        let max_attempts = 1000 * n as u64 + 1000;
        let mut attempts = 0u64;
        while placed.len() < start + n {
            if attempts >= max_attempts {
                return Err(SwarmError::Crowded {
                    placed: placed.len() - start,
                    wanted: n,
                    attempts,
                });
            }
            attempts += 1;
            let c = Vec2::new(
                r + rng.random::<f64>() * (w - two_r).max(0.0),
                r + rng.random::<f64>() * (h - two_r).max(0.0),
            );
            let theta = rng.random::<f64>() * TAU;
            if !self.arena.body_is_free(c, r) {
                continue;
            }
            let mut clear = true;
            grid.for_each_near(c, |j| clear &= dist2(placed[j], c) >= two_r * two_r);
            clear &= pending.iter().all(|&p| dist2(p, c) >= two_r * two_r);
            if !clear {
                continue;
            }
            placed.push(c);
            pending.push(c);
            self.push(Pose::new(c.x, c.y, theta));
            // Keep the linear scan of pending placements short.
            if pending.len() >= 32 {
                grid.rebuild(&placed, w, h, two_r);
                pending.clear();
            }
        }
        Ok(())
    }

    /// The `w` command for robot `robot`: wheel set-points in mm/s
    /// (`moveMotors`, no stop timer). Like the firmware, values are not
    /// clamped: the speed loop's output saturates.
    pub fn set_wheel_speeds(
        &mut self,
        robot: usize,
        left_mm_s: i32,
        right_mm_s: i32,
    ) -> Result<(), SwarmError> {
        let i = self.index(robot)?;
        self.bots[i].speed_loop.move_motors(left_mm_s, right_mm_s);
        Ok(())
    }

    /// [`Swarm::set_wheel_speeds`] from real-valued speeds, rounded to the
    /// firmware's whole mm/s. Rejects NaN, infinite and absurd (beyond
    /// +-10^6 mm/s) speeds.
    ///
    /// ```
    /// use evobot_sim::evobot::kinematics::Pose;
    /// use evobot_sim::evobot::arena::Arena;
    /// use evobot_sim::swarm::{Swarm, SwarmError, SwarmParams};
    /// use rl_core::seed::Seed;
    ///
    /// let mut s = Swarm::new(SwarmParams::default(), Arena::thesis(), Seed::root(0))?;
    /// s.add_robot(Pose::new(900.0, 900.0, 0.0))?;
    /// assert!(s.drive(0, 49.6, -50.0).is_ok());
    /// assert!(matches!(s.drive(0, f64::NAN, 0.0), Err(SwarmError::NotFinite { .. })));
    /// assert!(matches!(s.drive(3, 0.0, 0.0), Err(SwarmError::NoSuchRobot { .. })));
    /// # Ok::<(), SwarmError>(())
    /// ```
    pub fn drive(
        &mut self,
        robot: usize,
        left_mm_s: f64,
        right_mm_s: f64,
    ) -> Result<(), SwarmError> {
        let i = self.index(robot)?;
        for v in [left_mm_s, right_mm_s] {
            if !(v.is_finite() && v.abs() <= 1e6) {
                return Err(SwarmError::NotFinite {
                    robot: i,
                    what: "wheel speed (finite, within +-10^6 mm/s)",
                    value: v,
                });
            }
        }
        self.set_wheel_speeds(i, left_mm_s.round() as i32, right_mm_s.round() as i32)
    }

    /// A full stop of robot `robot` (`stopMotors`).
    pub fn stop(&mut self, robot: usize) -> Result<(), SwarmError> {
        let i = self.index(robot)?;
        self.bots[i].speed_loop.stop_motors();
        Ok(())
    }

    // ---- one robot's firmware commands and reads, between steps (for a
    // firmware model driving a swarm member, e.g. evobot-proto's shared
    // world; they draw from the robot's own stream) ----

    /// The legacy `s` command: motor outputs to 0, set-points and
    /// integrators kept (the next speed-loop tick drives again). With
    /// [`Fidelity::Lean`], which has no loop ticks, it has no effect.
    pub fn zero_outputs(&mut self, robot: usize) -> Result<(), SwarmError> {
        let i = self.index(robot)?;
        self.bots[i].speed_loop.zero_outputs();
        Ok(())
    }

    /// The `M` command (motor scale, percent); whether it was applied
    /// (`1..=100` on both sides, as the firmware checks).
    pub fn set_motor_scale(
        &mut self,
        robot: usize,
        left_pct: i32,
        right_pct: i32,
    ) -> Result<bool, SwarmError> {
        let i = self.index(robot)?;
        Ok(self.bots[i].speed_loop.set_scale(left_pct, right_pct))
    }

    /// The `k` command (optical-flow calibration); whether it was applied.
    pub fn set_flow_calibration(
        &mut self,
        robot: usize,
        calibration: FlowCalibration,
    ) -> Result<bool, SwarmError> {
        let i = self.index(robot)?;
        // Lean: the motion so far is counted at the old calibration.
        self.bots[i].flush_flow(&self.params, self.poses[i]);
        Ok(self.bots[i].reckon.set_calibration(calibration))
    }

    /// The `?` command's `reckon.reset()`: flow and IMU displacement sums
    /// to 0 (encoders and yaw are not reset).
    pub fn reset_odometry(&mut self, robot: usize) -> Result<(), SwarmError> {
        let i = self.index(robot)?;
        let pose = self.poses[i];
        self.bots[i].flush_flow(&self.params, pose);
        self.bots[i].reckon.reset(pose);
        Ok(())
    }

    /// Casts robot `robot`'s IR rays now and reads them (noise drawn).
    fn read_ir_now(&mut self, i: usize) {
        if !self.grid_fresh {
            // No step yet: a grid for the bodies as they stand (cells of at
            // least a body's diameter, as the ray cast needs).
            let two_r = 2.0 * self.params.robot.body_radius_mm;
            self.grid.rebuild(
                &self.centres,
                self.arena.width(),
                self.arena.height(),
                two_r * (1.0 + 1e-9) + 1e-9,
            );
            self.grid_fresh = true;
        }
        let (p, arena, grid, centres, pose) = (
            &self.params,
            &self.arena,
            &self.grid,
            &self.centres,
            self.poses[i],
        );
        let dirs = ir_dirs(p, &self.ir_turns, pose, &self.bots[i]);
        self.bots[i].read_ir(p, |blind| {
            ir_distances(p, arena, grid, centres, i, pose, &dirs, blind)
        });
    }

    /// Robot `robot`'s sensor packet now, as the firmware's `print_all`
    /// would send it: IR cast now, flow and IMU displacement since its
    /// last packet (then reset), the obstacle stop's check. Its `time_ms`
    /// is the robot's clock. For [`PacketSchedule::OnRequest`].
    ///
    /// ```
    /// use evobot_sim::evobot::arena::Arena;
    /// use evobot_sim::evobot::kinematics::Pose;
    /// use evobot_sim::swarm::{PacketSchedule, Swarm, SwarmParams};
    /// use rl_core::seed::Seed;
    ///
    /// let params = SwarmParams { packet_schedule: PacketSchedule::OnRequest, ..SwarmParams::default() };
    /// let mut s = Swarm::new(params, Arena::thesis(), Seed::root(2))?;
    /// s.add_robot(Pose::new(900.0, 900.0, 0.0))?;
    /// s.add_robot(Pose::new(1200.0, 900.0, 0.0))?;
    /// s.set_wheel_speeds(0, 100, 100)?;
    /// for _ in 0..20 {
    ///     s.step(0.05)?;
    /// }
    /// assert!(s.packets().is_empty()); // nothing sent on its own
    /// let p = s.sample(0)?;
    /// assert!(p.readings.flow_dy_mm > 50.0); // about 1 s at 100 mm/s
    /// assert!(p.readings.ir_centre_mm > 0); // robot 1 ahead, ~180 mm
    /// assert_eq!(s.sample(0)?.readings.flow_dy_mm, 0.0); // reset
    /// # Ok::<(), evobot_sim::swarm::SwarmError>(())
    /// ```
    pub fn sample(&mut self, robot: usize) -> Result<SwarmReading, SwarmError> {
        let i = self.index(robot)?;
        self.read_ir_now(i);
        let (p, pose, t) = (self.params, self.poses[i], self.time_ms);
        let b = &mut self.bots[i];
        b.packet(&p, i, pose, t);
        b.packet.take().ok_or(SwarmError::NoSuchRobot {
            robot,
            len: self.bots.len(),
        })
    }

    /// The `I` answer: the three front IR readings cast now, then the two
    /// rear sensors the firmware does not read (`-1`).
    pub fn ir_all(&mut self, robot: usize) -> Result<[i32; 5], SwarmError> {
        let i = self.index(robot)?;
        self.read_ir_now(i);
        let [l, c, r] = self.bots[i].ir;
        let none = crate::evobot::ir::IR_NONE;
        Ok([l, c, r, none, none])
    }

    /// The `Y` answer: the IMU yaw, degrees in `[-180, 180]`.
    pub fn yaw_deg(&mut self, robot: usize) -> Result<f64, SwarmError> {
        let i = self.index(robot)?;
        let (imu, theta) = (self.params.robot.imu, self.poses[i].theta);
        let b = &mut self.bots[i];
        let local = b.clock.local_ms(self.time_ms).max(0.0).floor() as u64;
        Ok(imu.yaw_reading_deg(theta - b.boot_theta, local, &mut b.rng))
    }

    /// The `O` answer (each flow sensor's displacement since the last
    /// reset); then the dead reckoning is reset, as by the firmware.
    pub fn flow_sensors(&mut self, robot: usize) -> Result<FlowSensors, SwarmError> {
        let i = self.index(robot)?;
        let (flow, pose) = (self.params.robot.flow, self.poses[i]);
        let b = &mut self.bots[i];
        b.flush_flow(&self.params, pose);
        let s = b.reckon.sensors(&flow, &mut b.rng);
        b.reckon.reset(pose);
        Ok(s)
    }

    /// The `c` answer: battery current, mA.
    pub fn current_ma(&mut self, robot: usize) -> Result<f64, SwarmError> {
        let i = self.index(robot)?;
        let power = self.params.robot.power;
        let b = &mut self.bots[i];
        let [left, right] = b.duty(&self.params);
        let current = power.current_ma(left, right);
        Ok(read_current_ma(&power, current, &mut b.rng))
    }

    /// The `i` answer: accelerations and yaw, pitch, roll. The swarm does
    /// not model the body's acceleration (one motion arc per step): the
    /// accelerations are the sensor's noise around 0.
    pub fn imu(&mut self, robot: usize) -> Result<ImuReading, SwarmError> {
        let yaw = wrap_angle(self.yaw_deg(robot)?.to_radians());
        let imu = self.params.robot.imu;
        let rng = &mut self.bots[robot].rng;
        let mut g = |sd: f64| super::sensors::gauss(sd, rng);
        Ok(ImuReading {
            acc: [
                g(imu.acc_noise_sd),
                g(imu.acc_noise_sd),
                g(imu.acc_noise_sd),
            ],
            ypr_rad: [yaw, g(imu.tilt_noise_sd_rad), g(imu.tilt_noise_sd_rad)],
        })
    }

    /// Lets `dt_s` seconds pass (see the module docs). Rejects a step
    /// that is not in `(0, max_dt_s]` and an arena with no robots.
    pub fn step(&mut self, dt_s: f64) -> Result<(), SwarmError> {
        let max_s = self.params.max_dt_s;
        if !(dt_s > 0.0 && dt_s <= max_s) {
            return Err(SwarmError::BadTimeStep { dt_s, max_s });
        }
        if self.bots.is_empty() {
            return Err(SwarmError::NoRobots);
        }
        let sequential = self.bots.len() <= SEQUENTIAL_MAX;
        if sequential {
            self.advance(dt_s, true)
        } else {
            // The whole step as one job of the pool: called from outside
            // it, each parallel phase would otherwise be handed over (and
            // waited for) on its own, a sleep and a wake-up per phase.
            rayon::scope(|_| self.advance(dt_s, false))
        }
    }

    /// [`Swarm::step`] after its checks; `sequential` keeps every phase on
    /// the calling thread.
    fn advance(&mut self, dt_s: f64, sequential: bool) -> Result<(), SwarmError> {
        let p = self.params;
        let t0 = self.time_ms;
        let dt_ms = dt_s * 1000.0;
        let t1 = t0 + dt_ms;
        let r = p.robot.body_radius_mm;
        let two_r2 = (2.0 * r) * (2.0 * r);

        // 1. Propose.
        let lean = p.fidelity.is_lean();
        let lean_step = LeanStep::new(&p, dt_s);
        let propose = |((b, &pose), out): ((&mut Bot, &Pose), &mut Proposal)| {
            *out = if lean {
                b.propose_lean(&p, pose, &lean_step)
            } else {
                b.propose(&p, pose, t0, dt_ms)
            }
        };
        if sequential {
            self.bots
                .iter_mut()
                .zip(self.poses.iter())
                .zip(self.proposals.iter_mut())
                .for_each(propose);
        } else {
            self.bots
                .par_iter_mut()
                .zip(self.poses.par_iter())
                .zip(self.proposals.par_iter_mut())
                .with_min_len(MIN_PER_TASK)
                .for_each(propose);
        }
        let reach = self
            .proposals
            .iter()
            .map(|q| q.reach_mm)
            .fold(0.0f64, f64::max);
        if !reach.is_finite() {
            // Only a motor model gone wrong gets here (the constants are
            // checked and set-points are integers). The motors have run
            // but no body has moved: the step is refused, not half-applied
            // to the poses.
            let i = self
                .proposals
                .iter()
                .position(|q| !q.reach_mm.is_finite())
                .unwrap_or(0);
            return Err(SwarmError::NotFinite {
                robot: i,
                what: "proposed motion",
                value: reach,
            });
        }
        // Two robots interact during the step only if their starts are
        // within 2r + 2 reach: the grid's 3 x 3 blocks must cover that.
        // (A hair more, so that no rounding of a cell index can put a
        // disc two cells from a point it touches.)
        let interact = (2.0 * r + 2.0 * reach) * (1.0 + 1e-9) + 1e-9;
        if !self.grid_fresh || self.grid.cell() < interact {
            self.grid.rebuild(
                &self.centres,
                self.arena.width(),
                self.arena.height(),
                interact,
            );
        }

        // 2. Screen.
        {
            let (grid, centres, proposals, arena, space) = (
                &self.grid,
                &self.centres,
                &self.proposals,
                &self.arena,
                &self.free_space,
            );
            let screen = |(i, f): (usize, &mut bool)| {
                let q = centre(proposals[i].target);
                let mut ok = space.body_is_free(arena, q, r);
                if ok {
                    grid.for_each_near(centres[i], |j| {
                        if j != i {
                            ok &= dist2(q, centres[j]) >= two_r2
                                && dist2(q, centre(proposals[j].target)) >= two_r2;
                        }
                    });
                }
                *f = ok;
            };
            if sequential {
                self.free.iter_mut().enumerate().for_each(screen);
            } else {
                self.free
                    .par_iter_mut()
                    .enumerate()
                    .with_min_len(MIN_PER_TASK)
                    .for_each(screen);
            }
        }

        // 3. Resolve: `current` holds every body as it stands.
        // (Buffers kept from the last step: no allocation per step.)
        let mut current = std::mem::take(&mut self.spare_centres);
        current.clear();
        current.extend(
            self.centres
                .iter()
                .zip(&self.proposals)
                .zip(&self.free)
                .map(|((&c, q), &f)| if f { centre(q.target) } else { c }),
        );
        let mut new_poses = std::mem::take(&mut self.spare_poses);
        new_poses.clear();
        new_poses.extend(
            self.poses
                .iter()
                .zip(&self.proposals)
                .zip(&self.free)
                .map(|((&old, q), &f)| if f { q.target } else { old }),
        );
        {
            let scene = Scene {
                arena: &self.arena,
                space: &self.free_space,
                grid: &self.grid,
                starts: &self.centres,
                poses: &self.poses,
                proposals: &self.proposals,
                radius: r,
                interact2: interact * interact,
            };
            self.resolver.resolve(
                &scene,
                &mut current,
                &mut new_poses,
                &mut self.free,
                sequential,
            );
        }

        // 4. Sense.
        self.spare_centres = std::mem::replace(&mut self.centres, current);
        self.grid.rebuild(
            &self.centres,
            self.arena.width(),
            self.arena.height(),
            interact,
        );
        self.grid_fresh = true;
        self.spare_poses = std::mem::replace(&mut self.poses, new_poses);
        let old_poses = &self.spare_poses;
        {
            let (grid, centres, poses, arena, free, turns) = (
                &self.grid,
                &self.centres,
                &self.poses,
                &self.arena,
                &self.free,
                &self.ir_turns,
            );
            let sense = |(i, b): (usize, &mut Bot)| {
                if lean {
                    b.commit_lean(old_poses[i], poses[i], !free[i]);
                } else {
                    b.commit(&p, old_poses[i], poses[i], !free[i]);
                }
                let due = p.packet_schedule == PacketSchedule::Own && b.packet_due(t1);
                if due || p.ir_sampling == IrSampling::EveryStep {
                    let dirs = ir_dirs(&p, turns, poses[i], b);
                    b.read_ir(&p, |blind| {
                        ir_distances(&p, arena, grid, centres, i, poses[i], &dirs, blind)
                    });
                }
                b.packet = None;
                if due {
                    b.packet(&p, i, poses[i], t1);
                }
            };
            if sequential {
                self.bots.iter_mut().enumerate().for_each(sense);
            } else {
                self.bots
                    .par_iter_mut()
                    .enumerate()
                    .with_min_len(MIN_PER_TASK)
                    .for_each(sense);
            }
        }
        self.packets.clear();
        self.packets
            .extend(self.bots.iter().filter_map(|b| b.packet));
        self.time_ms = t1;
        Ok(())
    }
}

/// True distances (mm) from robot `i`'s left, centre and right IR sensors
/// to the nearest wall, obstacle or other robot (infinite beyond the IR
/// range), where they are nearer than the rays' `blind` distances; a ray
/// that meets nothing nearer returns a distance at or beyond its blind
/// one, which reads as the truth would (`Bot::read_ir`).
///
/// Walls and obstacles are cheap and cast in full; the blind distance
/// only shortens the walk through the grid (the rays' costly part).
///
/// Walls and obstacles are cast from each sensor's mount point exactly as
/// the single robot does ([`IrParams::distances`](crate::evobot::ir::IrParams::distances)).
/// Other robots are cast from the body's centre, all three rays at once
/// ([`Grid::cast_fan`]), less the mount radius: the stretch from the centre
/// to the mount point lies inside the robot's own body, which no other
/// body overlaps, so the first robot hit is the same.
#[allow(clippy::too_many_arguments)]
fn ir_distances(
    p: &SwarmParams,
    arena: &Arena,
    grid: &Grid,
    centres: &[Vec2],
    i: usize,
    pose: Pose,
    dirs: &[Vec2; 3],
    blind: [f64; 3],
) -> [f64; 3] {
    let ir = &p.robot.ir;
    let c = centre(pose);
    let r = p.robot.body_radius_mm;
    let m = ir.mount_radius_mm;
    let walls = each3(|k| {
        arena
            .cast_along(c.along(dirs[k], m), dirs[k])
            .min(p.ir_range_mm)
    });
    let reach = each3(|k| walls[k].min(blind[k]) + m);
    let robots = grid.cast_fan(centres, r, c, dirs, i, reach);
    each3(|k| {
        let t = (robots[k] - m).max(0.0).min(walls[k]);
        if t >= p.ir_range_mm { f64::INFINITY } else { t }
    })
}

/// The directions of a robot's three IR rays: the firmware model turns
/// the pose's heading by each sensor's angle (`sin_cos` of the sum);
/// [`Fidelity::Lean`] turns the heading vector by the angles' fixed
/// `(cos, sin)` in `turns` (no trigonometry).
#[inline]
fn ir_dirs(p: &SwarmParams, turns: &[Vec2; 3], pose: Pose, b: &Bot) -> [Vec2; 3] {
    match p.fidelity {
        Fidelity::Firmware => {
            let a = p.robot.ir.angles_deg;
            each3(|k| Vec2::from_angle(pose.theta + a[k].to_radians()))
        }
        Fidelity::Lean(_) => {
            let h = b.lean.heading;
            each3(|k| {
                let t = turns[k];
                Vec2::new(h.x * t.x - h.y * t.y, h.y * t.x + h.x * t.y)
            })
        }
    }
}

/// `[f(0), f(1), f(2)]`, inlined (`[T; 3]::map` goes through `try_map`,
/// which the compiler leaves as calls on this hot path).
#[inline(always)]
pub(crate) fn each3<T>(mut f: impl FnMut(usize) -> T) -> [T; 3] {
    [f(0), f(1), f(2)]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::{Circle, Rect};
    use rand::RngExt;

    /// The collision phase in parallel groups gives, bit for bit, what the
    /// plain serial loop in robot order gives (all robots in one group),
    /// in a crowd pushing around a box and a disc.
    #[test]
    fn grouped_resolution_equals_the_serial_loop() {
        let mut params = SwarmParams::default();
        params.robot.obstacle_stop.enabled = false;
        let arena = Arena::new(3000.0, 3000.0)
            .and_then(|a| a.with_obstacle(Obstacle::Box(Rect::new(900.0, 900.0, 1300.0, 1900.0))))
            .and_then(|a| a.with_obstacle(Obstacle::Disc(Circle::new(2200.0, 2200.0, 80.0))))
            .expect("arena");
        let mut a = Swarm::new(params, arena, Seed::root(5)).expect("swarm");
        // 45 % of the floor, more than the 256 robots stepped on the
        // calling thread: the groups run in rayon's pool.
        a.scatter(350, &mut Seed::root(5).child("place").rng())
            .expect("placement");
        let mut b = a.clone();
        b.resolver.single_group = true;
        let mut rng = Seed::root(5).child("commands").rng();
        let mut blocked = 0;
        for step in 0..60 {
            for i in 0..a.len() {
                if (step + i) % 4 == 0 {
                    let (l, r) = (rng.random_range(-250..=250), rng.random_range(-250..=250));
                    a.set_wheel_speeds(i, l, r).expect("robot");
                    b.set_wheel_speeds(i, l, r).expect("robot");
                }
            }
            a.step(0.05).expect("step");
            b.step(0.05).expect("step");
            assert_eq!(a.poses(), b.poses(), "step {step}");
            assert_eq!(a.packets(), b.packets(), "step {step}");
            blocked += (0..a.len()).filter(|&i| a.bots[i].blocked).count();
        }
        // The crowd did push: many robots were blocked.
        assert!(blocked > 1000, "{blocked} blocked robot-steps");
    }

    /// Lean turns its heading vector by polynomials (no `sin_cos`) while
    /// the pose's `theta` adds the turns; the two drift apart only by
    /// rounding. Measured here over 20,000 steps (1000 s) of a robot that
    /// keeps changing its turn, small turns only (the polynomial path),
    /// both spin directions: the vector's angle stays within 1e-12 rad of
    /// `theta` (measured 1.4e-13 on x86-64) and its length within 1e-14 of
    /// 1 (measured 2.2e-16, the Newton step's doing). Even growing
    /// linearly, 1e6 steps would stay under 1e-10 rad, far below the IR
    /// noise, so the vector is not re-synced from `theta`.
    #[test]
    fn the_lean_heading_vector_stays_on_theta() {
        let mut p = SwarmParams::noiseless();
        p.fidelity = crate::swarm::Fidelity::lean();
        p.robot.obstacle_stop.enabled = false;
        let mut s = Swarm::new(p, Arena::new(20_000.0, 20_000.0).unwrap(), Seed::root(2)).unwrap();
        s.add_robot(Pose::new(10_000.0, 10_000.0, 0.4)).unwrap();
        let mut rng = Seed::root(2).child("commands").rng();
        let mut worst = (0.0f64, 0.0f64);
        for step in 0..20_000 {
            if step % 25 == 0 {
                // Mostly curves, sometimes spins: |turn| per step is at
                // most 2 * 150 mm/s * 0.05 s / wheelbase, inside the
                // polynomials' range.
                let l = rng.random_range(-150..=150);
                let r = rng.random_range(-150..=150);
                s.set_wheel_speeds(0, l, r).unwrap();
            }
            s.step(0.05).unwrap();
            // (At a wall the body stops but still turns: a disc.)
            let pose = s.pose(0).unwrap();
            let h = s.bots[0].lean.heading;
            let angle = h.y.atan2(h.x);
            let diff = (angle - pose.theta + std::f64::consts::PI)
                .rem_euclid(std::f64::consts::TAU)
                - std::f64::consts::PI;
            worst.0 = worst.0.max(diff.abs());
            worst.1 = worst.1.max((h.x.hypot(h.y) - 1.0).abs());
        }
        assert!(worst.0 < 1e-12, "heading drift {:e} rad", worst.0);
        assert!(worst.1 < 1e-14, "heading length off by {:e}", worst.1);
    }
}
