//! The in-process backend: simulated EvoBots (`evobot_sim::evobot`), each
//! in its own arena (the single-robot model has no robot-robot contact),
//! a sensor packet from each robot every 50-100 ms (uniform, seeded:
//! section A.3.1's variable sampling time), and the controller ticking on
//! the backend's clock. Time is simulated, so a minute of driving takes
//! milliseconds, and the same seed gives the same run bit for bit.
//!
//! ```
//! use evobot_control::controller::PerRobot;
//! use evobot_control::WheelCommand;
//! use evobot_drive::SimBackend;
//! use evobot_sim::evobot::VirtualEvoBot;
//!
//! let mut sim = SimBackend::new(vec![VirtualEvoBot::thesis()], 7).unwrap();
//! // Drive straight at 100 mm/s for 2 s.
//! let go = WheelCommand { left_mm_s: 100, right_mm_s: 100, stop_after_ms: 0 };
//! let mut c = PerRobot::new(1, 70, |_, _| Some(go)).unwrap();
//! let x0 = sim.robots()[0].pose().x;
//! sim.run(&mut c, 2000, |_, _| {}).unwrap();
//! let moved = sim.robots()[0].pose().x - x0;
//! assert!((moved - 200.0).abs() < 30.0, "{moved}");
//! ```

use evobot_control::{Reading, WheelCommand};
use evobot_sim::evobot::{Readings, VirtualEvoBot};
use rand::RngExt;
use rl_core::seed::{RlRng, Seed};

use crate::backend::{Feed, World, in_process_backend};
use crate::error::DriveError;

/// A simulated packet as a controller sees it (the fields of the wire's
/// sensor packet).
pub fn reading(r: &Readings) -> Reading {
    Reading {
        time_ms: r.time_ms,
        seq: None,
        encoder: [r.encoder_left, r.encoder_right],
        flow_mm: [r.flow_dx_mm, r.flow_dy_mm],
        flow_yaw_deg: r.flow_dyaw_deg,
        yaw_deg: r.yaw_deg,
        ir_mm: r.ir_mm(),
    }
}

/// Simulated robots, their packet schedule and the clock.
pub struct SimBackend {
    bots: Vec<VirtualEvoBot>,
    feed: Feed,
    interval_ms: (u64, u64),
    noise: RlRng,
    schedule: RlRng,
    next_packet_ms: Vec<u64>,
}

impl SimBackend {
    /// Robots booted at time 0; `seed` drives the sensor noise and the
    /// packet times (separate streams). Packets come every 50-100 ms.
    pub fn new(bots: Vec<VirtualEvoBot>, seed: u64) -> Result<Self, DriveError> {
        let n = bots.len();
        let feed = Feed::new(n)?;
        let root = Seed::root(seed);
        let mut schedule = root.child("packet schedule").rng();
        let next_packet_ms = (0..n).map(|_| schedule.random_range(0..50)).collect();
        Ok(SimBackend {
            bots,
            feed,
            interval_ms: (50, 100),
            noise: root.child("sensor noise").rng(),
            schedule,
            next_packet_ms,
        })
    }

    /// Packet intervals drawn uniformly from `lo..=hi` ms (`1 <= lo <= hi`).
    pub fn with_intervals(mut self, lo: u64, hi: u64) -> Result<Self, DriveError> {
        if lo == 0 || lo > hi {
            return Err(DriveError::Timing("packet intervals need 1 <= lo <= hi"));
        }
        self.interval_ms = (lo, hi);
        Ok(self)
    }

    /// The robots.
    pub fn robots(&self) -> &[VirtualEvoBot] {
        &self.bots
    }

    /// The robots, to change their world (slip, obstacles) between runs.
    pub fn robots_mut(&mut self) -> &mut [VirtualEvoBot] {
        &mut self.bots
    }
}

in_process_backend!(SimBackend);

impl World for SimBackend {
    fn robot_count(&self) -> usize {
        self.bots.len()
    }

    fn next_event_ms(&self) -> u64 {
        self.next_packet_ms
            .iter()
            .copied()
            .min()
            .unwrap_or(u64::MAX)
    }

    fn advance_to(&mut self, t: u64) -> Result<(), DriveError> {
        for b in &mut self.bots {
            b.advance_to(t, &mut self.noise);
        }
        self.feed.now_ms = t;
        for i in 0..self.bots.len() {
            if self.next_packet_ms[i] == t {
                let r = reading(&self.bots[i].sample(&mut self.noise));
                self.feed.deliver(i, r, self.bots[i].pose());
                let (lo, hi) = self.interval_ms;
                self.next_packet_ms[i] = t + self.schedule.random_range(lo..=hi);
            }
        }
        Ok(())
    }

    fn command(&mut self, robot: usize, c: WheelCommand) -> Result<(), DriveError> {
        if let Some(b) = self.bots.get_mut(robot) {
            b.set_wheel_speeds(c.left_mm_s, c.right_mm_s, c.stop_after_ms);
        }
        Ok(())
    }
}
