//! Many EvoBots in one arena (issue 12; thesis appendix A, section 5.4.2).
//!
//! Each robot is the single robot of [`crate::evobot`]: eq. A.1 kinematics,
//! the firmware's 50 ms integral speed loop and motor drivers, the X4
//! encoders, the three front IR sensors with the firmware's `170 / x`
//! conversion, the optical-flow and IMU dead reckoning, the battery and
//! the obstacle stop. A swarm adds what many robots in one arena need:
//!
//! - robot-robot collisions with no overlap: a blocked robot's treads slip,
//!   so its encoders keep counting while its optical flow sees the body
//!   stand still (the slippage cue of A.3.1);
//! - IR rays that see walls, obstacles *and other robots*;
//! - a gyroscope yaw rate with noise and a per-robot bias, a clock per
//!   robot, and packet times between 50 and 100 ms (A.3.1);
//! - a uniform grid ([`spatial`]) so a step costs O(N);
//! - parallel stepping (rayon) that is bit-for-bit deterministic for any
//!   thread count.
//!
//! **Fidelity.** [`SwarmParams::fidelity`] chooses the robot model:
//! [`Fidelity::Firmware`] (the default) runs all of the above every step;
//! [`Fidelity::Lean`] is a kinematic model for large swarms that keeps the
//! world, the collisions, the IR rays and every reading with its noise,
//! and drops the speed loop's per-step work, the per-step noise and the
//! per-step trigonometry ([`LeanParams`] lists exactly what changes).
//!
//! Modules: [`params`] (constants), [`sensors`] (gyro, clocks, packets,
//! the per-robot reading [`SwarmReading`]), [`spatial`] (the grid), [`contact`] (how far a
//! blocked body moves),
//! `bot` (one member's state), `resolve` (the collision phase, in
//! parallel groups), [`world`] ([`Swarm`] and its step),
//! [`scenario`] (the benchmark's arena and its reactive controller),
//! [`error`].
//!
//! ```
//! use evobot_sim::evobot::arena::Arena;
//! use evobot_sim::swarm::{Swarm, SwarmParams};
//! use rl_core::seed::Seed;
//!
//! let mut s = Swarm::new(SwarmParams::default(), Arena::new(3000.0, 3000.0)?, Seed::root(7))?;
//! s.scatter(50, &mut Seed::root(7).child("place").rng())?;
//! for i in 0..s.len() {
//!     s.set_wheel_speeds(i, 80, 100)?;
//! }
//! for _ in 0..40 {
//!     s.step(0.05)?; // the firmware's 50 ms loop
//! }
//! assert!((s.time_s() - 2.0).abs() < 1e-9);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

mod bot;
pub mod contact;
pub mod error;
pub mod params;
mod resolve;
pub mod scenario;
pub mod sensors;
pub mod spatial;
pub mod world;

pub use error::SwarmError;
pub use params::{Fidelity, IrSampling, LeanParams, PacketSchedule, SwarmParams};
/// The seed [`Swarm::new`] takes, re-exported for crates that build swarms
/// without depending on rl-core themselves (evobot-proto's shared world).
pub use rl_core::seed::Seed;
pub use sensors::{Clock, ClockParams, GyroParams, PacketParams, SwarmReading};
pub use world::Swarm;
