//! The simulated EvoBot (thesis appendix A, ch. 5 experiments): a robot
//! model that behaves like the public firmware, for a virtual robot program
//! to drive.
//!
//! Everything is sans-IO and deterministic: time is passed in, every random
//! draw comes from a generator the caller owns, and the model exposes plain
//! numbers (no wire format; the protocol crate formats them).
//!
//! - [`kinematics`]: eq. A.1, the differential drive, integrated exactly.
//! - [`arena`]: the walled 1.8 m arena of Fig. 5.10, with box and disc
//!   obstacles, collision tests and ray casts.
//! - [`ir`]: the three front IR sensors (+72, 0, -72 degrees) and the
//!   firmware's `IR_mm` conversion (`170 / x`, `-1` at `x <= 0.24`).
//! - [`firmware`]: the 50 ms integral speed loop, motor drivers and scale,
//!   the motor model and the X4 encoders.
//! - [`reckon`]: optical-flow and IMU dead reckoning (`Reckon`).
//! - [`power`]: current and battery voltage.
//! - [`robot`]: [`VirtualEvoBot`], tying them together: commands, time,
//!   collisions and the sensor packet [`Readings`].
//!
//! Units: millimetres, mm/s, radians (degrees where the firmware reports
//! degrees), milliseconds since boot. Pairs are `[left, right]`.
//!
//! ```
//! use evobot_sim::evobot::{EvoBotParams, VirtualEvoBot};
//! use evobot_sim::evobot::arena::Arena;
//! use evobot_sim::evobot::kinematics::Pose;
//! use rl_core::seed::Seed;
//!
//! // Facing a wall 500 mm ahead, driving at it: the firmware's obstacle
//! // stop halts the robot once the centre IR reads 270 mm or less.
//! let pose = Pose::new(1800.0 - 60.0 - 500.0, 900.0, 0.0);
//! let mut bot = VirtualEvoBot::new(EvoBotParams::default(), Arena::thesis(), pose)?;
//! let mut rng = Seed::root(1).rng();
//! bot.set_wheel_speeds(100, 100, 0);
//! for _ in 0..100 {
//!     bot.advance(96, &mut rng);
//!     bot.sample(&mut rng);
//! }
//! assert_eq!(bot.set_points(), [0, 0]);
//! assert!(!bot.is_blocked());
//! # Ok::<(), evobot_sim::evobot::EvoBotError>(())
//! ```

pub mod arena;
pub(crate) mod exact;
pub mod firmware;
pub mod ir;
pub mod kinematics;
pub mod power;
pub mod reckon;
pub mod robot;

pub use robot::{EvoBotParams, ImuReading, ObstacleStop, Readings, VirtualEvoBot};

use rl_core::ParamError;

/// Why a robot could not be built or placed.
///
/// ```
/// use evobot_sim::evobot::{EvoBotError, EvoBotParams, VirtualEvoBot};
/// use evobot_sim::evobot::arena::Arena;
/// use evobot_sim::evobot::kinematics::Pose;
///
/// let e = VirtualEvoBot::new(EvoBotParams::default(), Arena::thesis(), Pose::new(0.0, 0.0, 0.0));
/// assert!(matches!(e, Err(EvoBotError::Blocked { .. })));
/// ```
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EvoBotError {
    /// A constant is NaN, infinite or out of its range.
    #[error(transparent)]
    Param(#[from] ParamError),
    /// A firmware period does not fall on the physics substep grid.
    #[error("{what} of {period_ms} ms is not a multiple of the {substep_ms} ms physics substep")]
    OffGrid {
        /// Which period.
        what: &'static str,
        /// Its value, ms.
        period_ms: u32,
        /// The substep, ms.
        substep_ms: u32,
    },
    /// The body would overlap a wall or an obstacle.
    #[error("a body at ({x_mm}, {y_mm}) mm overlaps a wall or an obstacle")]
    Blocked {
        /// x of the rejected pose, mm.
        x_mm: f64,
        /// y of the rejected pose, mm.
        y_mm: f64,
    },
}
