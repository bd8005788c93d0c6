//! What the two in-process backends ([`crate::sim`] and
//! [`crate::swarm_backend`]) share besides the clock loop of
//! [`crate::clock`]: the packets delivered so far (the newest of each
//! robot, and every one with the robot's true pose when recording), the
//! backend's time and the controller's next tick, and the public accessors
//! and [`Plant`](crate::clock::Plant) methods on them. Each backend adds only its world: how it
//! counts its robots, when its next event is, how it moves to a later time
//! and how it takes a command ([`World`]).

use evobot_control::{Reading, WheelCommand};
use evobot_sim::evobot::kinematics::Pose;

use crate::error::DriveError;

/// The packets, clock and recording flag of an in-process backend.
pub(crate) struct Feed {
    latest: Vec<Option<Reading>>,
    packets: Vec<Vec<(Reading, Pose)>>,
    record: bool,
    /// Backend time, ms.
    pub(crate) now_ms: u64,
    /// When the controller ticks next, ms.
    pub(crate) next_tick_ms: u64,
}

impl Feed {
    /// No packets yet, at time 0, not recording, for `n` robots (at least
    /// one: an empty backend is rejected).
    pub(crate) fn new(n: usize) -> Result<Self, DriveError> {
        if n == 0 {
            return Err(DriveError::RobotCount {
                controller: 0,
                backend: 0,
            });
        }
        Ok(Feed {
            latest: vec![None; n],
            packets: vec![Vec::new(); n],
            record: false,
            now_ms: 0,
            next_tick_ms: 0,
        })
    }

    /// Keeps every packet from now on.
    pub(crate) fn record(&mut self) {
        self.record = true;
    }

    /// Robot `robot`'s packet `r`, sent at the true pose `pose`: the newest
    /// of that robot, and kept with the pose when recording.
    pub(crate) fn deliver(&mut self, robot: usize, r: Reading, pose: Pose) {
        self.latest[robot] = Some(r);
        if self.record {
            self.packets[robot].push((r, pose));
        }
    }

    /// The newest packet of each robot.
    pub(crate) fn latest(&self) -> &[Option<Reading>] {
        &self.latest
    }

    /// Every packet kept, with the true pose at its time, per robot.
    pub(crate) fn packets(&self) -> &[Vec<(Reading, Pose)>] {
        &self.packets
    }
}

/// What an in-process backend adds to its [`Feed`] to be a [`Plant`](crate::clock::Plant) (the
/// methods of the same names there).
pub(crate) trait World {
    /// Number of robots.
    fn robot_count(&self) -> usize;
    /// The world's own next event after the backend's time, ms.
    fn next_event_ms(&self) -> u64;
    /// Moves the world to `t`, setting the backend's time and delivering
    /// the packets due by then.
    fn advance_to(&mut self, t: u64) -> Result<(), DriveError>;
    /// Sends robot `robot` a command.
    fn command(&mut self, robot: usize, c: WheelCommand) -> Result<(), DriveError>;
}

/// The public accessors and the [`Plant`](crate::clock::Plant) of an in-process backend `$ty`
/// with a [`Feed`] in its field `feed` and a [`World`] impl: written once,
/// so both backends answer alike.
macro_rules! in_process_backend {
    ($ty:ident) => {
        impl $ty {
            /// Keeps every packet with the robot's true pose at that time
            /// ([`Self::packets`]).
            pub fn recording(mut self) -> Self {
                self.feed.record();
                self
            }

            /// The newest packet of each robot.
            pub fn latest(&self) -> &[Option<evobot_control::Reading>] {
                self.feed.latest()
            }

            /// Every packet so far with the true pose at its time, per robot
            /// (when [`Self::recording`]).
            pub fn packets(
                &self,
            ) -> &[Vec<(
                evobot_control::Reading,
                evobot_sim::evobot::kinematics::Pose,
            )>] {
                self.feed.packets()
            }

            /// Backend time, ms.
            pub fn now_ms(&self) -> u64 {
                self.feed.now_ms
            }

            /// Runs `controller` until `end_ms` of backend time, calling
            /// `observe` after every tick. It can be called again to go on
            /// with another controller (the robots keep their state).
            pub fn run<C: evobot_control::Controller>(
                &mut self,
                controller: &mut C,
                end_ms: u64,
                observe: impl FnMut(&$ty, &C),
            ) -> Result<(), crate::error::DriveError> {
                crate::clock::drive(self, controller, end_ms, observe)
            }
        }

        impl crate::clock::Plant for $ty {
            fn robots(&self) -> usize {
                crate::backend::World::robot_count(self)
            }

            fn now_ms(&self) -> u64 {
                self.feed.now_ms
            }

            fn next_tick_ms(&self) -> u64 {
                self.feed.next_tick_ms
            }

            fn set_next_tick_ms(&mut self, t: u64) {
                self.feed.next_tick_ms = t;
            }

            fn next_event_ms(&self) -> u64 {
                crate::backend::World::next_event_ms(self)
            }

            fn advance_to(&mut self, t: u64) -> Result<(), crate::error::DriveError> {
                crate::backend::World::advance_to(self, t)
            }

            fn latest(&self) -> &[Option<evobot_control::Reading>] {
                self.feed.latest()
            }

            fn command(
                &mut self,
                robot: usize,
                c: evobot_control::WheelCommand,
            ) -> Result<(), crate::error::DriveError> {
                crate::backend::World::command(self, robot, c)
            }
        }
    };
}

pub(crate) use in_process_backend;
