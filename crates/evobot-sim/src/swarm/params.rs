//! The swarm's constants: the single robot's ([`EvoBotParams`]) plus the
//! sensors and clocks of a swarm member and the world's bounds.

use super::SwarmError;
use super::sensors::{ClockParams, GyroParams, PacketParams};
use crate::evobot::EvoBotParams;
use crate::evobot::ir::{IR_MIN_READING, IR_SCALE_MM};
use rl_core::ParamError;
use serde::{Deserialize, Serialize};

/// When the IR sensors are cast.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum IrSampling {
    /// Only for a robot sending a packet (the firmware reads its IR in
    /// `print_all`; its obstacle stop acts on that reading).
    #[default]
    AtPackets,
    /// Every robot, every step (the readings are kept for
    /// [`Swarm::ir_mm`](super::Swarm::ir_mm); this is what a simulator
    /// that updates every sensor each step, like Enki, does).
    EveryStep,
}

/// How much of the robot model a swarm step runs.
///
/// [`Fidelity::Firmware`] (the default) is the full model of
/// [`crate::evobot`]: every step runs the firmware's 50 ms integral speed
/// loop on the robot's own clock, the motors' exact first-order lag
/// between ticks with a fresh gain draw per tick, tread slip noise, the
/// eq. A.1 arc (two `sin_cos`), the optical flow's pixel counters and the
/// battery drain. Its results are pinned bit for bit by
/// `tests/swarm_golden.rs`.
///
/// [`Fidelity::Lean`] is a kinematic model for large swarms (thousands of
/// robots, where that per-step work costs more than the geometry): it
/// keeps the world (walls, obstacles, exact collisions with no overlap,
/// IR rays that see robots), the public API (poses, encoders, IR,
/// packets, commands) and every reading's noise, and drops what only
/// shapes the motion between readings. See [`LeanParams`] for exactly
/// what changes.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub enum Fidelity {
    /// Today's full firmware and sensor model (bit-identical to the pinned
    /// golden traces).
    #[default]
    Firmware,
    /// The reduced-fidelity kinematic model ([`LeanParams`]).
    Lean(LeanParams),
}

impl Fidelity {
    /// [`Fidelity::Lean`] with [`LeanParams::default`].
    pub fn lean() -> Self {
        Fidelity::Lean(LeanParams::default())
    }

    /// Whether this is [`Fidelity::Lean`].
    pub fn is_lean(&self) -> bool {
        matches!(self, Fidelity::Lean(_))
    }
}

/// The lean model ([`Fidelity::Lean`]): what it keeps and what it drops.
///
/// **Kept, as in [`Fidelity::Firmware`]:** the body and its eq. A.1 arc
/// (up to rounding: see below), robot-robot, wall and obstacle collisions
/// resolved exactly (no overlap ever, bodies stay in the free space), the
/// IR rays against walls, obstacles and other robots with the firmware's
/// `170 / x` conversion and its noise, [`IrSampling`], each robot's clock
/// and its packet times, every packet field with its noise (current,
/// voltage, IMU yaw and displacement, optical flow, gyro), the encoders
/// (X4 counts of the treads' travel), the firmware's obstacle stop, the
/// `w`, `M` (motor scale: it lowers the top speed tracked) and `k`
/// commands and the battery (drained at the settled outputs' current).
/// The `s` command (outputs to 0 until the next loop tick) has no effect:
/// Lean has no loop ticks.
///
/// **Dropped, and why:**
///
/// - *The 50 ms integral speed loop and the motors' exact lag.* Each
///   tread's speed tracks its set-point (clamped to the top speed the
///   motor scale allows) as one first-order lag of time constant
///   [`LeanParams::speed_time_constant_ms`], integrated exactly over the
///   step with one `exp` per world step shared by every robot, instead of
///   the loop's ticks on each robot's clock, the integer arithmetic of
///   `Motorcontroller` and the motors' own lag. The default constant is the
///   closed loop's measured rise time (a test compares the two), so a
///   robot reaches its set-point about as fast; the loop's overshoot,
///   dead-band creep and integer quantisation of the outputs are gone.
///   Motor outputs (the packet's motor fields, [`Swarm::motor_outputs`](super::Swarm::motor_outputs))
///   are the duty the loop would settle at for the set-point.
/// - *Per-step noise.* No motor gain draw per tick, no tread slip noise:
///   a Lean robot's encoders count exactly its treads' travel, and random
///   draws are taken only where a reading is produced (IR casts, packets,
///   queries). A blocked robot's treads still turn (its encoders count)
///   while its body stands: the slippage cue of thesis A.3.1 stays.
/// - *Per-step trigonometry.* The heading is carried as a unit vector and
///   turned each step by a rotation whose sine and cosine are Taylor
///   polynomials of the step's turn (exact to below 1e-17 for turns up to
///   0.25 rad; larger turns, only with long steps, use `sin_cos`); the
///   arc's chord uses `tan(x) / x` as a polynomial; the IR directions are
///   the heading turned by the sensors' fixed angles. `Pose::theta` is
///   still the exact sum of the turns; the vector follows it to rounding.
/// - *Per-step optical flow.* The flow sensors see the body's net motion
///   since the last packet (or `O` query) in one update, in the frame of
///   the span's mid heading, instead of one update per step: the sums
///   differ by the curvature of the path within a span (50-100 ms).
///
/// ```
/// use evobot_sim::swarm::{Fidelity, LeanParams, SwarmParams};
///
/// let p = SwarmParams { fidelity: Fidelity::lean(), ..SwarmParams::default() };
/// p.check()?;
/// let bad = LeanParams { speed_time_constant_ms: -1.0 };
/// assert!(SwarmParams { fidelity: Fidelity::Lean(bad), ..p }.check().is_err());
/// # Ok::<(), evobot_sim::swarm::SwarmError>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LeanParams {
    /// Time constant of each tread's first-order speed tracking, ms; 0 is
    /// ideal tracking (the set-point at once). The default, 100 ms, is the
    /// 63 % rise time of the firmware model's closed speed loop for a
    /// step of the set-point from rest (102-108 ms for 60-150 mm/s with
    /// the default constants, measured in 2 ms steps;
    /// `tests/swarm_lean.rs`'s `lean_tracking_matches_the_speed_loop`
    /// checks it to 20 %).
    pub speed_time_constant_ms: f64,
}

impl Default for LeanParams {
    fn default() -> Self {
        LeanParams {
            speed_time_constant_ms: 100.0,
        }
    }
}

impl LeanParams {
    /// Rejects a negative, NaN or infinite time constant.
    pub fn check(&self) -> Result<(), ParamError> {
        let v = self.speed_time_constant_ms;
        if !v.is_finite() {
            return Err(ParamError::NotFinite {
                name: "lean speed time constant",
                value: v,
            });
        }
        if v < 0.0 {
            return Err(ParamError::OutOfRange {
                name: "lean speed time constant",
                range: "[0, inf)",
                value: v,
            });
        }
        Ok(())
    }
}

/// Who decides when a robot sends its packet.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum PacketSchedule {
    /// The swarm, on each robot's own clock ([`PacketParams`]).
    #[default]
    Own,
    /// Whoever drives the robot, through
    /// [`Swarm::sample`](super::Swarm::sample): a firmware model that keeps
    /// its own packet period (evobot-proto's shared world). The step then
    /// sends no packets and casts IR only with [`IrSampling::EveryStep`].
    OnRequest,
}

/// Every constant of a swarm. [`Default`] is the default EvoBot of
/// [`EvoBotParams::default`] with the swarm sensors' defaults.
///
/// The robot model in a swarm runs one motion arc per world step instead
/// of 1 ms substeps: the motors' first-order response is integrated
/// exactly between speed-loop ticks, the body moves along the eq. A.1 arc
/// of the step's mean ground speeds, and collisions are resolved once per
/// step. `robot.substep_ms` is therefore not used.
///
/// ```
/// use evobot_sim::swarm::SwarmParams;
///
/// let p = SwarmParams::default();
/// p.check()?;
/// assert_eq!(p.robot.body_radius_mm, 60.0);
/// assert!((p.ir_range_mm - 1000.0).abs() < 1e-9);
/// let bad = SwarmParams { ir_range_mm: 100.0, ..p };
/// assert!(bad.check().is_err());
/// # Ok::<(), evobot_sim::swarm::SwarmError>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SwarmParams {
    /// The robot model: body, motors, speed loop, encoders, IR, optical
    /// flow, IMU yaw, power, obstacle stop.
    pub robot: EvoBotParams,
    /// The gyroscope's yaw rate.
    pub gyro: GyroParams,
    /// Per-robot clocks.
    pub clock: ClockParams,
    /// Packet intervals.
    pub packets: PacketParams,
    /// When IR rays are cast.
    pub ir_sampling: IrSampling,
    /// Who sends the packets.
    #[serde(default)]
    pub packet_schedule: PacketSchedule,
    /// How much of the robot model runs ([`Fidelity::Firmware`], the
    /// default, or the reduced [`Fidelity::Lean`]).
    #[serde(default)]
    pub fidelity: Fidelity,
    /// How far an IR ray looks for other robots, walls and obstacles, mm
    /// (1000). A surface further away reads as none. It must be at least
    /// the firmware's largest reading, `170 / 0.24 = 708` mm; at 1000 mm
    /// the noise-free reading is 0.17, 11 standard deviations of the
    /// default noise below the 0.24 cut, so the cut-off changes no reading
    /// one would see.
    pub ir_range_mm: f64,
    /// The longest step accepted, seconds (1).
    pub max_dt_s: f64,
    /// The most robots a swarm may hold (1,000,000): an explicit bound on
    /// memory.
    pub max_robots: usize,
}

impl Default for SwarmParams {
    fn default() -> Self {
        SwarmParams {
            robot: EvoBotParams::default(),
            gyro: GyroParams::default(),
            clock: ClockParams::default(),
            packets: PacketParams::default(),
            ir_sampling: IrSampling::AtPackets,
            packet_schedule: PacketSchedule::Own,
            fidelity: Fidelity::Firmware,
            ir_range_mm: 1000.0,
            max_dt_s: 1.0,
            max_robots: 1_000_000,
        }
    }
}

impl SwarmParams {
    /// The default swarm with every random noise, bias and clock error
    /// removed (quantisation stays).
    ///
    /// ```
    /// use evobot_sim::swarm::SwarmParams;
    ///
    /// let p = SwarmParams::noiseless();
    /// assert_eq!((p.robot.slip_sd, p.gyro.bias_sd_deg_s, p.clock.rate_sd_ppm), (0.0, 0.0, 0.0));
    /// ```
    pub fn noiseless() -> Self {
        SwarmParams {
            robot: EvoBotParams::noiseless(),
            gyro: GyroParams::noiseless(),
            clock: ClockParams::ideal(),
            ..SwarmParams::default()
        }
    }

    /// Checks every constant.
    pub fn check(&self) -> Result<(), SwarmError> {
        self.robot.check()?;
        self.gyro.check()?;
        self.clock.check()?;
        self.packets.check()?;
        if let Fidelity::Lean(lean) = &self.fidelity {
            lean.check()?;
        }
        let min_range = IR_SCALE_MM / IR_MIN_READING;
        if !(self.ir_range_mm.is_finite() && self.ir_range_mm >= min_range) {
            return Err(ParamError::OutOfRange {
                name: "IR range",
                range: "[708.3, inf)",
                value: self.ir_range_mm,
            }
            .into());
        }
        if !(self.max_dt_s.is_finite() && self.max_dt_s > 0.0) {
            return Err(ParamError::OutOfRange {
                name: "max time step",
                range: "(0, inf)",
                value: self.max_dt_s,
            }
            .into());
        }
        if self.max_robots == 0 || self.max_robots > u32::MAX as usize {
            return Err(ParamError::OutOfRange {
                name: "max robots",
                range: "[1, 2^32 - 1]",
                value: self.max_robots as f64,
            }
            .into());
        }
        Ok(())
    }
}
