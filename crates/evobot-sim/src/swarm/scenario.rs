//! The throughput scenario of issue 12: a square arena at the density of
//! Enki's anchor run (1000 robots in 6 m x 6 m) with one post in the
//! middle, robots scattered from a seed, and [`IrReflex`], a reactive
//! controller that turns away from whatever its IR sees.
//!
//! One definition serves the criterion benchmark (`benches/swarm.rs`), the
//! profiled example (`examples/swarm_lean.rs`) and the golden traces
//! (`tests/swarm_golden.rs`, `tests/swarm_lean.rs`), so that a change to
//! the scenario shows up in the golden digests; `benches/enki_peer.py`
//! builds the same arena sizes and robot counts in Enki.
//!
//! ```
//! use evobot_sim::swarm::scenario::{self, IrReflex};
//! use evobot_sim::swarm::SwarmParams;
//!
//! let mut s = scenario::open_arena_swarm(SwarmParams::default(), 100, 12)?;
//! assert_eq!(s.len(), 100);
//! let reflex = IrReflex::default();
//! for _ in 0..20 {
//!     reflex.command(&mut s)?;
//!     s.step(0.05)?; // the firmware's 50 ms loop
//! }
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use crate::evobot::arena::{Arena, Obstacle};
use crate::geometry::Circle;
use crate::swarm::{Swarm, SwarmError, SwarmParams};
use rl_core::seed::Seed;

/// Enki's anchor: 1000 robots in a 6 m x 6 m arena.
const ANCHOR_SIDE_MM: f64 = 6000.0;
const ANCHOR_ROBOTS: f64 = 1000.0;
/// The smallest arena: the thesis's 1.8 m x 1.8 m (Fig. 5.10).
const MIN_SIDE_MM: f64 = 1800.0;
/// The post in the middle (so that obstacles are on too).
const POST_RADIUS_MM: f64 = 100.0;

/// The arena side (mm) for `robots` robots: 6 m for 1000, the same
/// density for other counts (`6 m sqrt(N / 1000)`), at least 1.8 m.
pub fn side_mm(robots: usize) -> f64 {
    (ANCHOR_SIDE_MM * (robots as f64 / ANCHOR_ROBOTS).sqrt()).max(MIN_SIDE_MM)
}

/// The square arena of [`side_mm`] with a disc post of 100 mm radius in
/// its middle.
pub fn open_arena(robots: usize) -> Result<Arena, SwarmError> {
    let side = side_mm(robots);
    Ok(
        Arena::new(side, side)?.with_obstacle(Obstacle::Disc(Circle::new(
            side / 2.0,
            side / 2.0,
            POST_RADIUS_MM,
        )))?,
    )
}

/// A swarm of `robots` robots on [`open_arena`], the world seeded by
/// `Seed::root(seed)` and the robots scattered by its `"place"` child.
/// The benchmark and the golden traces use seed 12.
pub fn open_arena_swarm(
    params: SwarmParams,
    robots: usize,
    seed: u64,
) -> Result<Swarm, SwarmError> {
    let mut s = Swarm::new(params, open_arena(robots)?, Seed::root(seed))?;
    s.scatter(robots, &mut Seed::root(seed).child("place").rng())?;
    Ok(s)
}

/// A reactive controller: spin away from anything the IR sees within
/// `near_mm`, otherwise drive a gentle curve (even robots to the right,
/// odd ones to the left, so the swarm mixes). It reads only
/// [`Swarm::ir_mm`], the robot's last IR reading (0 where a sensor sees
/// nothing), as a robot's own firmware would.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct IrReflex {
    /// A reading in `1..=near_mm` (mm) counts as an obstacle.
    pub near_mm: i32,
    /// The tread speed (mm/s) of a spin on the spot.
    pub spin_mm_s: i32,
    /// The outer and inner tread speeds (mm/s) of the cruising curve.
    pub cruise_mm_s: (i32, i32),
}

impl Default for IrReflex {
    /// The benchmark's controller: 300 mm, spins at 60 mm/s, cruises at
    /// 100/90 mm/s.
    fn default() -> Self {
        IrReflex {
            near_mm: 300,
            spin_mm_s: 60,
            cruise_mm_s: (100, 90),
        }
    }
}

impl IrReflex {
    /// The `(left, right)` tread speeds of robot `robot` for the IR
    /// reading `[left, centre, right]`: an obstacle at the left or centre
    /// spins right, at the right only spins left.
    pub fn speeds(&self, robot: usize, [l, c, r]: [i32; 3]) -> (i32, i32) {
        let near = |v: i32| v > 0 && v <= self.near_mm;
        let (spin, (fast, slow)) = (self.spin_mm_s, self.cruise_mm_s);
        if near(l) || near(c) {
            (spin, -spin)
        } else if near(r) {
            (-spin, spin)
        } else if robot % 2 == 0 {
            (fast, slow)
        } else {
            (slow, fast)
        }
    }

    /// Sets every robot's tread speeds from its last IR reading.
    pub fn command(&self, s: &mut Swarm) -> Result<(), SwarmError> {
        for i in 0..s.len() {
            let (a, b) = self.speeds(i, s.ir_mm(i)?);
            s.set_wheel_speeds(i, a, b)?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_arena_keeps_the_anchor_density_and_the_thesis_minimum() {
        assert_eq!(side_mm(1000), 6000.0);
        assert!((side_mm(10_000) - 6000.0 * 10f64.sqrt()).abs() < 1e-9);
        assert_eq!(side_mm(1), 1800.0);
        assert_eq!(side_mm(0), 1800.0);
    }

    #[test]
    fn the_reflex_turns_away_from_what_it_sees() {
        let r = IrReflex::default();
        assert_eq!(r.speeds(0, [0, 0, 0]), (100, 90));
        assert_eq!(r.speeds(1, [0, 0, 0]), (90, 100));
        assert_eq!(r.speeds(0, [250, 0, 0]), (60, -60));
        assert_eq!(r.speeds(3, [0, 300, 0]), (60, -60));
        assert_eq!(r.speeds(0, [0, 0, 120]), (-60, 60));
        // Beyond `near_mm` is not an obstacle; nor is 0 (nothing seen).
        assert_eq!(r.speeds(0, [301, 400, 301]), (100, 90));
    }

    #[test]
    fn a_scattered_swarm_has_every_robot_in_the_free_space() {
        let s = open_arena_swarm(SwarmParams::default(), 200, 3).unwrap();
        assert_eq!(s.len(), 200);
        let r = s.params().robot.body_radius_mm;
        for p in s.poses() {
            assert!(
                s.arena()
                    .body_is_free(crate::geometry::Vec2::new(p.x, p.y), r)
            );
        }
    }
}
