//! The in-process backend for many robots in **one** arena
//! (`evobot_sim::swarm`): robots collide with each other (a blocked
//! robot's treads slip, so its encoders count on while its optical flow
//! sees it stand still) and their IR rays see each other. Each robot sends
//! a packet every 50-100 ms on its own clock, as the swarm draws them
//! ([`evobot_sim::swarm::PacketParams`]); the controller ticks on the
//! backend's clock through the same loop as [`crate::SimBackend`]. The
//! swarm is stepped every `step_ms` (and at every tick and stop timer in
//! between), so a packet leaves at the first step boundary after it is due.
//!
//! The firmware's one-shot stop timer (`w<L>;<R>;<ms>;`,
//! [`evobot_control::WheelCommand::stop_after_ms`]) is kept here, since a
//! swarm robot has none: a command with a timer arms it, one without leaves
//! a running timer armed, and when it runs out the robot stops.
//!
//! ```
//! use evobot_control::controller::PerRobot;
//! use evobot_control::WheelCommand;
//! use evobot_drive::SwarmBackend;
//! use evobot_sim::evobot::arena::Arena;
//! use evobot_sim::evobot::kinematics::Pose;
//! use evobot_sim::swarm::{Swarm, SwarmParams};
//! use rl_core::seed::Seed;
//!
//! let mut swarm = Swarm::new(SwarmParams::default(), Arena::thesis(), Seed::root(3))?;
//! swarm.add_robot(Pose::new(400.0, 900.0, 0.0))?;
//! swarm.add_robot(Pose::new(1400.0, 900.0, std::f64::consts::PI))?;
//! let mut sim = SwarmBackend::new(swarm, 10)?;
//! // Both drive at each other at 100 mm/s: they meet, and the bodies
//! // (60 mm in radius) touch but never overlap.
//! let go = WheelCommand { left_mm_s: 100, right_mm_s: 100, stop_after_ms: 300 };
//! let mut c = PerRobot::new(2, 100, |_, _| Some(go))?;
//! sim.run(&mut c, 6000, |_, _| {})?;
//! let (a, b) = (sim.swarm().pose(0)?, sim.swarm().pose(1)?);
//! let gap = (b.x - a.x).hypot(b.y - a.y);
//! assert!(gap >= 120.0 - 1e-6 && gap < 121.0, "{gap}");
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use evobot_control::WheelCommand;
use evobot_sim::swarm::Swarm;

use crate::backend::{Feed, World, in_process_backend};
use crate::error::DriveError;
use crate::sim::reading;

/// Longest simulation step, ms (the swarm accepts up to its `max_dt_s`;
/// the firmware's speed loop runs every 50 ms).
pub const MAX_STEP_MS: u64 = 50;

/// One swarm in one arena, its packets and the clock.
pub struct SwarmBackend {
    swarm: Swarm,
    step_ms: u64,
    feed: Feed,
    stop_at_ms: Vec<Option<u64>>,
}

impl SwarmBackend {
    /// Drives the robots of `swarm` (at least one), stepping it every
    /// `step_ms` (1 to [`MAX_STEP_MS`]; 10 gives packet times within
    /// 10 ms of the swarm's draws). The backend's clock starts at 0; the
    /// swarm should be fresh (its own time at 0).
    pub fn new(swarm: Swarm, step_ms: u64) -> Result<Self, DriveError> {
        let n = swarm.len();
        let feed = Feed::new(n)?;
        if step_ms == 0 || step_ms > MAX_STEP_MS {
            return Err(DriveError::Timing("a swarm step must be 1-50 ms"));
        }
        Ok(SwarmBackend {
            swarm,
            step_ms,
            feed,
            stop_at_ms: vec![None; n],
        })
    }

    /// The swarm (true poses, blocked flags, IR readings).
    pub fn swarm(&self) -> &Swarm {
        &self.swarm
    }
}

in_process_backend!(SwarmBackend);

impl World for SwarmBackend {
    fn robot_count(&self) -> usize {
        self.swarm.len()
    }

    fn next_event_ms(&self) -> u64 {
        let now = self.feed.now_ms;
        self.stop_at_ms
            .iter()
            .flatten()
            .copied()
            .fold(now + self.step_ms, u64::min)
            .max(now + 1)
    }

    fn advance_to(&mut self, t: u64) -> Result<(), DriveError> {
        if t <= self.feed.now_ms {
            return Ok(());
        }
        // At most `step_ms` (and so at most MAX_STEP_MS) per step: the
        // loop never asks for more than the next event.
        let dt_s = (t - self.feed.now_ms) as f64 / 1000.0;
        self.swarm.step(dt_s)?;
        self.feed.now_ms = t;
        for p in self.swarm.packets() {
            self.feed
                .deliver(p.robot, reading(&p.readings), self.swarm.poses()[p.robot]);
        }
        for (i, s) in self.stop_at_ms.iter_mut().enumerate() {
            if s.is_some_and(|d| t >= d) {
                *s = None;
                self.swarm.stop(i)?;
            }
        }
        Ok(())
    }

    fn command(&mut self, robot: usize, c: WheelCommand) -> Result<(), DriveError> {
        self.swarm
            .set_wheel_speeds(robot, c.left_mm_s, c.right_mm_s)?;
        if c.stop_after_ms > 0 {
            self.stop_at_ms[robot] = Some(self.feed.now_ms + u64::from(c.stop_after_ms));
        }
        Ok(())
    }
}
