//! The firmware's motor side: the 50 ms integral speed loop, the motor
//! drivers with their scale, a first-order motor model and the X4 wheel
//! encoders.
//!
//! The speed loop follows `Motorcontroller` in the firmware's `main.cpp`
//! (an `RtosTimer` every `time_int = 50` ms), including its integer
//! arithmetic:
//!
//! 1. measured wheel travel `mm = counts / 10.6`;
//! 2. `error = (int)(set_point - (mm - previous_mm) * 20)` (mm/s; `20` is
//!    `time_factor = 1000 / time_int`), truncated toward zero;
//! 3. `u = (int)(u + 0.4 error)`, truncated, clamped to `[-100, 100]`;
//! 4. if the error has been exactly 0 for 30 ticks in a row, `u = 0` (the
//!    firmware's `Last_Error_* == 30` reset, which zeroes the output of a
//!    wheel at rest; with a noise-free motor it can also fire while
//!    cruising at a speed the encoder quantisation measures exactly);
//! 5. the motor driver gets `u` (`*motors.Left = Linput`); the packet's
//!    motor field is that value (`TB6612::getSpeed`).
//!
//! The driver (`TB6612::speed`) applies PWM duty `scale * u / 100`; the `M`
//! command sets `|scale|` to a percentage. The motor itself is not in the
//! firmware: we model it as a dead band (static friction) followed by a
//! linear gain to at most 180 mm/s at full duty (thesis A.2: "speed ranged
//! from -180 to 180 mm/s") and a first-order lag, integrated exactly. The
//! defaults reproduce a public sensor log of a real EvoBot (set-point
//! 50 mm/s: outputs 33, 37, 35, 33, 32 over the first ticks, then about 32,
//! and 48-50 mm/s measured); see docs/thesis-map.md.

use rl_core::ParamError;
use serde::{Deserialize, Serialize};

/// Index of the left wheel in `[left, right]` pairs.
pub const LEFT: usize = 0;
/// Index of the right wheel in `[left, right]` pairs.
pub const RIGHT: usize = 1;
/// The speed loop's output limit (`Linput` is clamped to +-100).
pub const OUTPUT_LIMIT: i32 = 100;

fn non_negative(name: &'static str, v: f64) -> Result<(), ParamError> {
    if !v.is_finite() {
        return Err(ParamError::NotFinite { name, value: v });
    }
    if v < 0.0 {
        return Err(ParamError::OutOfRange {
            name,
            range: "[0, inf)",
            value: v,
        });
    }
    Ok(())
}

fn positive(name: &'static str, v: f64) -> Result<(), ParamError> {
    non_negative(name, v)?;
    if v == 0.0 {
        return Err(ParamError::OutOfRange {
            name,
            range: "(0, inf)",
            value: v,
        });
    }
    Ok(())
}

/// One DC gear motor driving a tread, seen from the wheel's surface.
///
/// ```
/// use evobot_sim::evobot::firmware::MotorParams;
///
/// let m = MotorParams::default();
/// assert_eq!(m.steady_speed(1.0), 180.0);
/// assert_eq!(m.steady_speed(-1.0), -180.0);
/// assert_eq!(m.steady_speed(0.05), 0.0); // inside the dead band
/// m.check()?;
/// # Ok::<(), rl_core::ParamError>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MotorParams {
    /// Surface speed at full duty, mm/s (180, thesis A.2).
    pub max_speed_mm_s: f64,
    /// Duty below which the motor does not turn, in `[0, 1)` (0.07: fits
    /// the real robot's output of about 32 for 48 mm/s; the log also shows
    /// outputs of -3..-5 leaving the wheels still).
    pub deadband: f64,
    /// Time constant of the first-order speed response, ms (20: reproduces
    /// the log's start-up sequence of outputs; 0 makes the motor follow its
    /// duty instantly).
    pub time_constant_ms: f64,
    /// Relative standard deviation of the motor's gain, redrawn at each
    /// speed-loop tick: load and friction changes of the tread (0.02).
    pub gain_noise_sd: f64,
}

impl Default for MotorParams {
    fn default() -> Self {
        MotorParams {
            max_speed_mm_s: 180.0,
            deadband: 0.07,
            time_constant_ms: 20.0,
            gain_noise_sd: 0.02,
        }
    }
}

impl MotorParams {
    /// Rejects a non-positive top speed, a dead band outside `[0, 1)`, a
    /// negative time constant or noise, and NaN anywhere.
    pub fn check(&self) -> Result<(), ParamError> {
        positive("motor max speed", self.max_speed_mm_s)?;
        non_negative("motor time constant", self.time_constant_ms)?;
        non_negative("motor gain noise sd", self.gain_noise_sd)?;
        if !(self.deadband.is_finite() && (0.0..1.0).contains(&self.deadband)) {
            return Err(ParamError::OutOfRange {
                name: "motor dead band",
                range: "[0, 1)",
                value: self.deadband,
            });
        }
        Ok(())
    }

    /// The lag's decay `exp(-dt / tau)` over `dt` seconds (0 without a
    /// lag, where [`Motor::advance`] does not use it).
    #[inline]
    pub(crate) fn decay(&self, dt: f64) -> f64 {
        let tau = self.time_constant_ms / 1000.0;
        if tau <= 0.0 { 0.0 } else { (-dt / tau).exp() }
    }

    /// The speed (mm/s) the motor settles at under PWM `duty` in
    /// `[-1, 1]` (clamped), with unit gain.
    pub fn steady_speed(&self, duty: f64) -> f64 {
        let d = duty.clamp(-1.0, 1.0);
        let e = (d.abs() - self.deadband).max(0.0) / (1.0 - self.deadband);
        if e == 0.0 {
            0.0
        } else {
            self.max_speed_mm_s * e * d.signum()
        }
    }
}

/// The state of one motor: its surface speed and current gain.
///
/// ```
/// use evobot_sim::evobot::firmware::{Motor, MotorParams};
///
/// let p = MotorParams { time_constant_ms: 0.0, ..MotorParams::default() };
/// let mut m = Motor::default();
/// let travel = m.advance(&p, 1.0, 0.5); // full duty for half a second
/// assert_eq!(travel, 90.0);
/// assert_eq!(m.speed_mm_s(), 180.0);
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Motor {
    speed: f64,
    gain: f64,
}

impl Default for Motor {
    fn default() -> Self {
        Motor {
            speed: 0.0,
            gain: 1.0,
        }
    }
}

impl Motor {
    /// Surface speed of the tread, mm/s.
    pub fn speed_mm_s(&self) -> f64 {
        self.speed
    }

    /// The current gain (1 without noise).
    pub fn gain(&self) -> f64 {
        self.gain
    }

    /// Sets the gain (the speed loop's tick redraws it).
    pub fn set_gain(&mut self, gain: f64) {
        self.gain = if gain.is_finite() { gain.max(0.0) } else { 1.0 };
    }

    /// Runs the motor at `duty` for `dt` seconds and returns the distance
    /// its surface travelled (mm), by the exact solution of the first-order
    /// lag `v' = (v_inf - v) / tau`.
    pub fn advance(&mut self, params: &MotorParams, duty: f64, dt: f64) -> f64 {
        self.advance_decayed(params, duty, dt, params.decay(dt))
    }

    /// [`Motor::advance`] given `decay = params.decay(dt)` (two motors
    /// with the same time constant share one `exp` per interval).
    #[inline]
    pub(crate) fn advance_decayed(
        &mut self,
        params: &MotorParams,
        duty: f64,
        dt: f64,
        decay: f64,
    ) -> f64 {
        let target = params.steady_speed(duty) * self.gain;
        let tau = params.time_constant_ms / 1000.0;
        if tau <= 0.0 {
            self.speed = target;
            return target * dt;
        }
        let travel = target * dt + (self.speed - target) * tau * (1.0 - decay);
        self.speed = target + (self.speed - target) * decay;
        travel
    }
}

/// The speed loop's constants (`main.cpp`).
///
/// ```
/// use evobot_sim::evobot::firmware::SpeedLoopParams;
///
/// let p = SpeedLoopParams::default();
/// assert_eq!((p.period_ms, p.ki, p.zero_error_reset_ticks), (50, 0.4, 30));
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SpeedLoopParams {
    /// Tick period, ms (`time_int = 50`).
    pub period_ms: u32,
    /// Integral gain per tick (`0.4`).
    pub ki: f64,
    /// Consecutive zero-error ticks after which the output is zeroed (30;
    /// 0 disables the reset).
    pub zero_error_reset_ticks: u32,
}

impl Default for SpeedLoopParams {
    fn default() -> Self {
        SpeedLoopParams {
            period_ms: 50,
            ki: 0.4,
            zero_error_reset_ticks: 30,
        }
    }
}

impl SpeedLoopParams {
    /// Rejects a zero period and a negative or NaN gain.
    pub fn check(&self) -> Result<(), ParamError> {
        if self.period_ms == 0 {
            return Err(ParamError::Zero {
                name: "speed loop period",
            });
        }
        non_negative("speed loop ki", self.ki)
    }
}

/// The firmware's `Motorcontroller` state for both wheels, with the motor
/// drivers' scale. Pairs are `[left, right]`.
///
/// ```
/// use evobot_sim::evobot::firmware::{SpeedLoop, SpeedLoopParams};
///
/// let mut s = SpeedLoop::default();
/// s.move_motors(100, 100);
/// // First tick, wheels still at rest: u = 0.4 * 100.
/// s.tick([0, 0], 10.6, &SpeedLoopParams::default());
/// assert_eq!(s.outputs(), [40, 40]);
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SpeedLoop {
    set_points: [i32; 2],
    integrators: [i32; 2],
    outputs: [i32; 2],
    previous_mm: [f64; 2],
    zero_error_ticks: [u32; 2],
    scale: [f64; 2],
}

impl Default for SpeedLoop {
    fn default() -> Self {
        SpeedLoop {
            set_points: [0; 2],
            integrators: [0; 2],
            outputs: [0; 2],
            previous_mm: [0.0; 2],
            zero_error_ticks: [0; 2],
            // bot00_cal.h: L_MOTOR_SCALE = R_MOTOR_SCALE = 1.
            scale: [1.0; 2],
        }
    }
}

impl SpeedLoop {
    /// Wheel speed set-points, mm/s (`Lpulse_input`, `Rpulse_input`).
    pub fn set_points(&self) -> [i32; 2] {
        self.set_points
    }

    /// Integrator states (`Linput`, `Rinput`).
    pub fn integrators(&self) -> [i32; 2] {
        self.integrators
    }

    /// What the drivers were last given: the packet's motor fields.
    pub fn outputs(&self) -> [i32; 2] {
        self.outputs
    }

    /// The drivers' scale magnitudes, in `(0, 1]`.
    pub fn scale(&self) -> [f64; 2] {
        self.scale
    }

    /// PWM duty in `[-1, 1]` of wheel `side` (`TB6612::speed`: `scale * u /
    /// 100`, and the PWM cannot exceed 100 %).
    pub fn duty(&self, side: usize) -> f64 {
        (self.scale[side] * f64::from(self.outputs[side]) / 100.0).clamp(-1.0, 1.0)
    }

    /// The set-point half of the firmware's `moveMotors`: new set-points,
    /// integrators and outputs untouched (the loop ramps to them).
    pub fn move_motors(&mut self, left: i32, right: i32) {
        self.set_points = [left, right];
    }

    /// The firmware's `stopMotors` (the one-shot timer's callback): outputs,
    /// set-points and integrators to 0.
    pub fn stop_motors(&mut self) {
        self.set_points = [0; 2];
        self.integrators = [0; 2];
        self.outputs = [0; 2];
    }

    /// What the `s` command does (`*motors.Right = 0; *motors.Left = 0;`):
    /// only the drivers' outputs go to 0. Set-points and integrators stay,
    /// so the next tick drives the motors again.
    pub fn zero_outputs(&mut self) {
        self.outputs = [0; 2];
    }

    /// The `M` command: scale magnitudes to `left_pct` and `right_pct`
    /// percent. Like the firmware, values outside `1..=100` leave both
    /// unchanged; returns whether they were applied.
    pub fn set_scale(&mut self, left_pct: i32, right_pct: i32) -> bool {
        let ok = |p: i32| (1..=100).contains(&p);
        if ok(left_pct) && ok(right_pct) {
            self.scale = [f64::from(left_pct) / 100.0, f64::from(right_pct) / 100.0];
            true
        } else {
            false
        }
    }

    /// One tick of `Motorcontroller`, given the encoders' cumulative counts
    /// `[left, right]` and the firmware's counts per millimetre (10.6).
    pub fn tick(&mut self, counts: [i32; 2], counts_per_mm: f64, params: &SpeedLoopParams) {
        // `time_factor = 1000 / time_int`: integer division, as in main.cpp.
        let time_factor = f64::from(1000 / params.period_ms);
        for side in [LEFT, RIGHT] {
            let mm = f64::from(counts[side]) / counts_per_mm;
            let change = mm - self.previous_mm[side];
            self.previous_mm[side] = mm;
            // `int Error = (float)...`: truncation toward zero (`as` also
            // saturates, and maps NaN to 0).
            let error = (f64::from(self.set_points[side]) - change * time_factor) as i32;
            let u = (f64::from(self.integrators[side]) + f64::from(error) * params.ki) as i32;
            let mut u = u.clamp(-OUTPUT_LIMIT, OUTPUT_LIMIT);
            if error == 0 {
                self.zero_error_ticks[side] = self.zero_error_ticks[side].saturating_add(1);
            } else {
                self.zero_error_ticks[side] = 0;
            }
            if params.zero_error_reset_ticks > 0
                && self.zero_error_ticks[side] == params.zero_error_reset_ticks
            {
                u = 0;
            }
            self.integrators[side] = u;
            self.outputs[side] = u;
        }
    }
}

/// The X4 quadrature count for a wheel whose surface has travelled
/// `travel_mm` (cumulative, signed) at `counts_per_mm`: the floor, wrapped
/// to `i32` like the firmware's `int` counter.
///
/// ```
/// use evobot_sim::evobot::firmware::encoder_counts;
///
/// assert_eq!(encoder_counts(100.0, 10.6), 1060);
/// assert_eq!(encoder_counts(-0.01, 10.6), -1);
/// ```
pub fn encoder_counts(travel_mm: f64, counts_per_mm: f64) -> i32 {
    let c = super::exact::floor(travel_mm * counts_per_mm);
    if c.is_finite() {
        // Wrap like a 32-bit counter (the i64 holds any count a finite run
        // can reach; the final cast keeps the low 32 bits).
        (c as i64) as i32
    } else {
        0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn integer_arithmetic_matches_the_firmware() {
        let p = SpeedLoopParams::default();
        let mut s = SpeedLoop::default();
        s.move_motors(50, -50);
        s.tick([0, 0], 10.6, &p);
        assert_eq!(s.outputs(), [20, -20]);
        // 21 counts = 1.98 mm in 50 ms = 39.6 mm/s: error (int)10.4 = 10,
        // u = 20 + 4.
        s.tick([21, -21], 10.6, &p);
        assert_eq!(s.outputs(), [24, -24]);
        // Error +2 adds 0.8, truncated away; error -2 subtracts 0.8 -> 1.
        let mut s = SpeedLoop {
            integrators: [50, 50],
            set_points: [2, -2],
            ..SpeedLoop::default()
        };
        s.tick([0, 0], 10.6, &p);
        assert_eq!(s.outputs(), [50, 49]);
    }

    #[test]
    fn outputs_clamp_and_zero_error_resets() {
        let p = SpeedLoopParams::default();
        let mut s = SpeedLoop::default();
        s.move_motors(10_000, -10_000);
        s.tick([0, 0], 10.6, &p);
        assert_eq!(s.outputs(), [100, -100]);
        // Zero error for 30 ticks zeroes the output.
        let mut s = SpeedLoop {
            integrators: [5, -5],
            ..SpeedLoop::default()
        };
        for k in 1..=30 {
            s.tick([0, 0], 10.6, &p);
            let expect = if k < 30 { [5, -5] } else { [0, 0] };
            assert_eq!(s.outputs(), expect, "tick {k}");
        }
    }

    #[test]
    fn scale_and_stop_commands() {
        let mut s = SpeedLoop::default();
        assert!(!s.set_scale(0, 50));
        assert!(!s.set_scale(50, 101));
        assert!(s.set_scale(50, 100));
        s.outputs = [80, 80];
        assert_eq!(s.duty(LEFT), 0.4);
        assert_eq!(s.duty(RIGHT), 0.8);
        s.set_points = [10, 10];
        s.integrators = [80, 80];
        s.zero_outputs();
        assert_eq!((s.outputs(), s.integrators()), ([0, 0], [80, 80]));
        s.stop_motors();
        assert_eq!(
            (s.outputs(), s.integrators(), s.set_points()),
            ([0, 0], [0, 0], [0, 0])
        );
    }

    #[test]
    fn first_order_motor_travel_is_exact() {
        let p = MotorParams {
            deadband: 0.0,
            ..MotorParams::default()
        };
        let mut m = Motor::default();
        let travel = m.advance(&p, 0.5, 0.02);
        // 90 mm/s target, tau = 20 ms: v = 90 (1 - e^-1).
        let e = (-1.0f64).exp();
        assert!((m.speed_mm_s() - 90.0 * (1.0 - e)).abs() < 1e-9);
        assert!((travel - 90.0 * 0.02 * e).abs() < 1e-9);
    }
}
