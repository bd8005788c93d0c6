//! The three front IR range sensors (Sharp GP2Y0A02YK0F, thesis Table A.2).
//!
//! Chapter 5 and the firmware use three sensors on the front of the body at
//! +72, 0 and -72 degrees from the heading (left, centre, right; the
//! appendix's pentagon has five, but the firmware's `print_all` reads only
//! these three and its `I` answer sends 0 for the two rear ones).
//!
//! The firmware turns the ADC's normalised reading `x` (0..1 of 3.3 V) into
//! millimetres with `IR_mm`: `-1` when `x <= 0.24`, else `170 / x`
//! truncated to an integer, so readings lie in `170..=708` or are `-1`.
//! The simulated sensor inverts that: a surface `d` mm from the sensor gives
//! `x = 170 / d` (the firmware's own calibration taken as the truth), capped
//! at the ADC's full scale 1, plus Gaussian noise on `x`, clamped to the
//! ADC's `[0, 1]`. Closer than [`IrParams::near_fold_mm`] the real sensor's
//! output falls again (the Sharp curve peaks near 15 cm); we model that
//! fall as linear to 0 at contact, so a surface touching the sensor reads
//! `-1` as on the robot.

use super::arena::Arena;
use super::kinematics::Pose;
use crate::geometry::Vec2;
use rand::Rng;
use rand_distr::{Distribution, StandardNormal};
use rl_core::ParamError;
use serde::{Deserialize, Serialize};

/// The firmware's conversion constant: distance = `IR_SCALE_MM / x` mm.
pub const IR_SCALE_MM: f64 = 170.0;
/// Normalised readings at or below this mean "nothing in range" (`-1`).
pub const IR_MIN_READING: f64 = 0.24;
/// The firmware's "nothing in range" value.
pub const IR_NONE: i32 = -1;
/// The largest distance the firmware can report: `170 / 0.24` truncated.
pub const IR_MAX_MM: i32 = 708;

/// The firmware's `IR_mm`: normalised reading `x` to millimetres, `-1` for
/// `x <= 0.24` (and for NaN).
///
/// ```
/// use evobot_sim::evobot::ir::ir_mm;
///
/// assert_eq!(ir_mm(0.5), 340);
/// assert_eq!(ir_mm(0.24), -1);
/// assert_eq!(ir_mm(0.2400001), 708);
/// assert_eq!(ir_mm(0.0), -1);
/// ```
pub fn ir_mm(x: f64) -> i32 {
    if x > IR_MIN_READING {
        // `int IR_mm(float)` returns `170 / x` converted to int: truncation.
        (IR_SCALE_MM / x) as i32
    } else {
        IR_NONE
    }
}

/// Where the IR sensors sit and how noisy they are.
///
/// ```
/// use evobot_sim::evobot::ir::IrParams;
///
/// let p = IrParams::default();
/// assert_eq!(p.angles_deg, [72.0, 0.0, -72.0]);
/// p.check(60.0)?;
/// # Ok::<(), rl_core::ParamError>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct IrParams {
    /// Direction of the left, centre and right sensors from the heading,
    /// degrees counter-clockwise (ch. 5 and the firmware: 72, 0, -72).
    pub angles_deg: [f64; 3],
    /// Distance of each sensor from the body centre, mm (60: on the shell
    /// of our 60 mm body; not given in the thesis).
    pub mount_radius_mm: f64,
    /// Standard deviation of the Gaussian noise on the normalised reading
    /// (0.006: matches the +-15 mm scatter at 600 mm of the public EvoBot
    /// sensor logs).
    pub noise_sd: f64,
    /// Distance below which the sensor's output falls again, mm (150: the
    /// GP2Y0A02YK0F's peak; 0 disables the fall).
    pub near_fold_mm: f64,
}

impl Default for IrParams {
    fn default() -> Self {
        IrParams {
            angles_deg: [72.0, 0.0, -72.0],
            mount_radius_mm: 60.0,
            noise_sd: 0.006,
            near_fold_mm: 150.0,
        }
    }
}

impl IrParams {
    /// Checks the parameters for a body of `body_radius_mm`: finite angles,
    /// a mount radius in `[0, body_radius_mm]` (a sensor outside the body
    /// could sit inside a wall), non-negative noise and fold distance.
    pub fn check(&self, body_radius_mm: f64) -> Result<(), ParamError> {
        for a in self.angles_deg {
            if !a.is_finite() {
                return Err(ParamError::NotFinite {
                    name: "IR angle",
                    value: a,
                });
            }
        }
        let r = self.mount_radius_mm;
        if !(r.is_finite() && (0.0..=body_radius_mm).contains(&r)) {
            return Err(ParamError::OutOfRange {
                name: "IR mount radius",
                range: "[0, body radius]",
                value: r,
            });
        }
        for (name, v) in [
            ("IR noise sd", self.noise_sd),
            ("IR near fold distance", self.near_fold_mm),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(ParamError::OutOfRange {
                    name,
                    range: "[0, inf)",
                    value: v,
                });
            }
        }
        Ok(())
    }

    /// The noise-free normalised reading for a surface `d` mm away:
    /// `min(170 / d, 1)`, falling linearly to 0 below the fold distance.
    ///
    /// ```
    /// use evobot_sim::evobot::ir::IrParams;
    ///
    /// let p = IrParams::default();
    /// assert_eq!(p.normalised(340.0), 0.5);
    /// assert_eq!(p.normalised(f64::INFINITY), 0.0);
    /// assert_eq!(p.normalised(0.0), 0.0);
    /// ```
    pub fn normalised(&self, d: f64) -> f64 {
        let far = |d: f64| {
            if d > 0.0 {
                (IR_SCALE_MM / d).min(1.0)
            } else {
                1.0
            }
        };
        let x = if d >= self.near_fold_mm {
            far(d)
        } else {
            far(self.near_fold_mm) * d.max(0.0) / self.near_fold_mm
        };
        if x.is_nan() { 0.0 } else { x }
    }

    /// One firmware reading (mm or `-1`) for a surface `d` mm away, with
    /// noise from `rng` (none drawn when `noise_sd` is 0).
    ///
    /// ```
    /// use evobot_sim::evobot::ir::IrParams;
    /// use rl_core::seed::Seed;
    ///
    /// let p = IrParams { noise_sd: 0.0, ..IrParams::default() };
    /// let mut rng = Seed::root(0).rng();
    /// assert_eq!(p.read(340.0, &mut rng), 340);
    /// assert_eq!(p.read(900.0, &mut rng), -1);
    /// ```
    pub fn read<R: Rng + ?Sized>(&self, d: f64, rng: &mut R) -> i32 {
        let z = self.draw_noise(rng);
        self.read_noisy(d, z)
    }

    /// The standard normal draw one [`IrParams::read`] takes (none, and
    /// 0, when `noise_sd` is 0).
    #[inline]
    pub(crate) fn draw_noise<R: Rng + ?Sized>(&self, rng: &mut R) -> f64 {
        if self.noise_sd > 0.0 {
            StandardNormal.sample(rng)
        } else {
            0.0
        }
    }

    /// [`IrParams::read`] with its draw `z` ([`IrParams::draw_noise`])
    /// already taken: the same reading, bit for bit.
    #[inline]
    pub(crate) fn read_noisy(&self, d: f64, z: f64) -> i32 {
        let mut x = self.normalised(d);
        if self.noise_sd > 0.0 {
            x += self.noise_sd * z;
        }
        // The ADC cannot read outside [0, 1] of its reference.
        ir_mm(x.clamp(0.0, 1.0))
    }

    /// A distance (mm) at and beyond which the reading with draw `z` is
    /// surely `-1` (nothing in range), or infinity if there is none: a
    /// ray cast need not look further, since any surface beyond, or none
    /// at all, gives the same reading.
    ///
    /// The reading is `-1` when `170 / d + noise_sd z <= 0.24`, that is
    /// for `d >= 170 / (0.24 - noise_sd z)` (beyond the fold distance,
    /// where `170 / d` holds); the bound is pushed out by a relative
    /// `1e-9` (and `1e-9` mm), far above the rounding of the reading's own
    /// arithmetic (`1e-16` relative), so that a reading at the bound, or
    /// beyond it, is `-1` whatever the rounding (tests below).
    pub(crate) fn blind_beyond(&self, z: f64) -> f64 {
        let noise = if self.noise_sd > 0.0 {
            self.noise_sd * z
        } else {
            0.0
        };
        let room = IR_MIN_READING - noise;
        // (NaN noise, or noise that can lift any surface above the cut:
        // no bound.)
        if room.is_nan() || room <= 1e-6 {
            return f64::INFINITY;
        }
        let d = IR_SCALE_MM / room * (1.0 + 1e-9) + 1e-9;
        if d >= self.near_fold_mm && d.is_finite() {
            d
        } else {
            f64::INFINITY
        }
    }

    /// The true distances (mm) from the left, centre and right sensors to
    /// the nearest wall or obstacle, for the body at `pose`.
    ///
    /// ```
    /// use evobot_sim::evobot::arena::Arena;
    /// use evobot_sim::evobot::ir::IrParams;
    /// use evobot_sim::evobot::kinematics::Pose;
    ///
    /// let d = IrParams::default().distances(&Arena::thesis(), Pose::new(900.0, 900.0, 0.0));
    /// assert!((d[1] - 840.0).abs() < 1e-9); // 900 mm to the wall, less the 60 mm mount
    /// ```
    pub fn distances(&self, arena: &Arena, pose: Pose) -> [f64; 3] {
        let centre = Vec2::new(pose.x, pose.y);
        self.angles_deg.map(|a| {
            let dir = pose.theta + a.to_radians();
            let origin = centre.along(Vec2::from_angle(dir), self.mount_radius_mm);
            arena.cast(origin, dir)
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rl_core::seed::Seed;

    #[test]
    fn readings_follow_170_over_x_and_cut_at_708() {
        let p = IrParams {
            noise_sd: 0.0,
            ..IrParams::default()
        };
        let mut rng = Seed::root(1).rng();
        for d in [170.0, 200.0, 270.0, 500.0, 700.0, 708.0] {
            let r = p.read(d, &mut rng);
            assert!((f64::from(r) - d).abs() <= 1.0, "{d} -> {r}");
        }
        assert_eq!(p.read(709.0, &mut rng), -1);
        assert_eq!(p.read(5000.0, &mut rng), -1);
        // Nearer than the fold the reading grows again, then vanishes.
        assert!(p.read(100.0, &mut rng) > 170);
        assert_eq!(p.read(10.0, &mut rng), -1);
    }

    #[test]
    fn blind_distance_is_where_readings_vanish() {
        let p = IrParams::default();
        let mut rng = Seed::root(3).rng();
        for _ in 0..2000 {
            let z = p.draw_noise(&mut rng);
            let d = p.blind_beyond(z);
            assert!(d > 600.0 && d < 900.0, "{d}");
            assert_eq!(p.read_noisy(d, z), IR_NONE);
            assert_eq!(p.read_noisy(f64::INFINITY, z), IR_NONE);
            // Just short of the bound (by more than its margin) the
            // surface is seen: the bound is tight.
            assert_ne!(p.read_noisy(d * (1.0 - 1e-6), z), IR_NONE);
        }
        // Noise-free: the firmware's own cut, 170 / 0.24 mm.
        let quiet = IrParams { noise_sd: 0.0, ..p };
        assert!((quiet.blind_beyond(0.0) - 170.0 / 0.24).abs() < 1e-5);
        // Noise so large that any surface may read: no bound.
        assert_eq!(p.blind_beyond(40.0), f64::INFINITY);
    }

    proptest::proptest! {
        /// Beyond the blind distance every surface (and none) reads `-1`,
        /// and a reading split into its draw and its conversion is the
        /// reading.
        #[test]
        fn nothing_is_seen_beyond_the_blind_distance(
            z in -8.0f64..8.0,
            extra in 0.0f64..5000.0,
            d in 0.0f64..2000.0,
            sd in 0.0f64..0.05,
            seed in 0u64..1000,
        ) {
            let p = IrParams { noise_sd: sd, ..IrParams::default() };
            let b = p.blind_beyond(z);
            if b.is_finite() {
                proptest::prop_assert_eq!(p.read_noisy(b + extra, z), IR_NONE);
            }
            let mut r1 = Seed::root(seed).rng();
            let mut r2 = r1.clone();
            let zz = p.draw_noise(&mut r2);
            proptest::prop_assert_eq!(p.read(d, &mut r1), p.read_noisy(d, zz));
        }
    }

    #[test]
    fn noisy_readings_stay_legal() {
        let p = IrParams {
            noise_sd: 0.5,
            ..IrParams::default()
        };
        let mut rng = Seed::root(2).rng();
        for i in 0..2000 {
            let r = p.read(f64::from(i), &mut rng);
            assert!(r == -1 || (170..=708).contains(&r), "{r}");
        }
    }
}
