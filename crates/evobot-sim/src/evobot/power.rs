//! Battery current (ACS712) and voltage, as the sensor packet reports them.
//!
//! Neither the thesis nor the firmware models the power draw; the firmware
//! only reads it (`ACS712::get_current`, mA, and
//! `voltage_sensor.read() * 3.3 * 1.5`, volts, so at most 4.95 V). We use:
//!
//! - current = idle + `ma_per_percent` x (|duty_L| + |duty_R|) x 100, plus
//!   Gaussian noise. The defaults (155 mA idle, 0.9 mA per percent of duty)
//!   fit the public EvoBot sensor logs: about 155 mA at rest, 217 mA with
//!   both motors at 32-34 %, 280-340 mA spinning at about 95 %;
//! - voltage = a single-cell battery whose open-circuit voltage falls
//!   linearly with the charge drawn, from `full_v` to `empty_v` over
//!   `capacity_mah`, less the sag `current x internal_resistance`, plus
//!   noise, clamped to the ADC's `[0, 4.95]` V. The logs read 4.0-4.07 V.

use rand::Rng;
use rand_distr::{Distribution, StandardNormal};
use rl_core::ParamError;
use serde::{Deserialize, Serialize};

/// The voltage sensor's full scale: `read() * 3.3 * 1.5` at `read() = 1`.
pub const VOLTAGE_FULL_SCALE_V: f64 = 3.3 * 1.5;

/// Current and battery model constants.
///
/// ```
/// use evobot_sim::evobot::power::PowerParams;
///
/// let p = PowerParams::default();
/// assert_eq!(p.current_ma(0.0, 0.0), 155.0);
/// assert!((p.current_ma(0.33, -0.33) - 214.4).abs() < 1e-9);
/// p.check()?;
/// # Ok::<(), rl_core::ParamError>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PowerParams {
    /// Draw with the motors off, mA (155).
    pub idle_ma: f64,
    /// Extra draw per percent of PWM duty, summed over both motors, mA
    /// (0.9).
    pub ma_per_percent: f64,
    /// Gaussian noise on the current reading, mA (4).
    pub current_noise_sd_ma: f64,
    /// Open-circuit voltage of a full battery, V (4.1).
    pub full_v: f64,
    /// Open-circuit voltage once `capacity_mah` is drawn, V (3.5); the
    /// voltage stays there after.
    pub empty_v: f64,
    /// Usable capacity, mAh (500).
    pub capacity_mah: f64,
    /// Internal resistance, ohms (0.1).
    pub internal_resistance_ohm: f64,
    /// Gaussian noise on the voltage reading, V (0.015).
    pub voltage_noise_sd_v: f64,
}

impl Default for PowerParams {
    fn default() -> Self {
        PowerParams {
            idle_ma: 155.0,
            ma_per_percent: 0.9,
            current_noise_sd_ma: 4.0,
            full_v: 4.1,
            empty_v: 3.5,
            capacity_mah: 500.0,
            internal_resistance_ohm: 0.1,
            voltage_noise_sd_v: 0.015,
        }
    }
}

impl PowerParams {
    /// Rejects negative draws, resistance or noise, a non-positive
    /// capacity, `empty_v > full_v`, voltages outside `[0, 4.95]`, and NaN.
    pub fn check(&self) -> Result<(), ParamError> {
        for (name, v) in [
            ("idle current", self.idle_ma),
            ("current per percent", self.ma_per_percent),
            ("current noise sd", self.current_noise_sd_ma),
            ("internal resistance", self.internal_resistance_ohm),
            ("voltage noise sd", self.voltage_noise_sd_v),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(ParamError::OutOfRange {
                    name,
                    range: "[0, inf)",
                    value: v,
                });
            }
        }
        if !(self.capacity_mah.is_finite() && self.capacity_mah > 0.0) {
            return Err(ParamError::OutOfRange {
                name: "battery capacity",
                range: "(0, inf)",
                value: self.capacity_mah,
            });
        }
        if !(self.full_v.is_finite() && (0.0..=VOLTAGE_FULL_SCALE_V).contains(&self.full_v)) {
            return Err(ParamError::OutOfRange {
                name: "full battery voltage",
                range: "[0, 4.95]",
                value: self.full_v,
            });
        }
        if !(self.empty_v.is_finite() && (0.0..=self.full_v).contains(&self.empty_v)) {
            return Err(ParamError::OutOfRange {
                name: "empty battery voltage",
                range: "[0, full voltage]",
                value: self.empty_v,
            });
        }
        Ok(())
    }

    /// The true current (mA) at PWM duties `left`, `right` in `[-1, 1]`.
    pub fn current_ma(&self, left: f64, right: f64) -> f64 {
        self.idle_ma + self.ma_per_percent * 100.0 * (left.abs() + right.abs())
    }
}

/// The charge drawn so far.
///
/// ```
/// use evobot_sim::evobot::power::{Battery, PowerParams};
/// use rl_core::seed::Seed;
///
/// let p = PowerParams { voltage_noise_sd_v: 0.0, ..PowerParams::default() };
/// let mut b = Battery::default();
/// let fresh = b.voltage_v(&p, 0.0, &mut Seed::root(0).rng());
/// b.drain(250.0, 3600.0); // an hour at 250 mA: half the capacity
/// let later = b.voltage_v(&p, 0.0, &mut Seed::root(0).rng());
/// assert!((fresh - 4.1).abs() < 1e-9 && (later - 3.8).abs() < 1e-9);
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Battery {
    used_mah: f64,
}

impl Battery {
    /// Charge drawn, mAh.
    pub fn used_mah(&self) -> f64 {
        self.used_mah
    }

    /// Draws `current_ma` for `dt` seconds.
    pub fn drain(&mut self, current_ma: f64, dt: f64) {
        let q = current_ma * dt / 3600.0;
        if q.is_finite() && q > 0.0 {
            self.used_mah += q;
        }
    }

    /// The voltage reading while `current_ma` flows, with noise from `rng`.
    pub fn voltage_v<R: Rng + ?Sized>(
        &self,
        params: &PowerParams,
        current_ma: f64,
        rng: &mut R,
    ) -> f64 {
        let used = (self.used_mah / params.capacity_mah).min(1.0);
        let open = params.full_v - (params.full_v - params.empty_v) * used;
        let mut v = open - current_ma / 1000.0 * params.internal_resistance_ohm;
        if params.voltage_noise_sd_v > 0.0 {
            let z: f64 = StandardNormal.sample(rng);
            v += params.voltage_noise_sd_v * z;
        }
        if v.is_nan() {
            return 0.0;
        }
        v.clamp(0.0, VOLTAGE_FULL_SCALE_V)
    }
}

/// The current reading (mA) for a true `current_ma`, with noise from `rng`.
///
/// ```
/// use evobot_sim::evobot::power::{read_current_ma, PowerParams};
/// use rl_core::seed::Seed;
///
/// let p = PowerParams { current_noise_sd_ma: 0.0, ..PowerParams::default() };
/// assert_eq!(read_current_ma(&p, 200.0, &mut Seed::root(0).rng()), 200.0);
/// ```
pub fn read_current_ma<R: Rng + ?Sized>(params: &PowerParams, current_ma: f64, rng: &mut R) -> f64 {
    let mut i = current_ma;
    if params.current_noise_sd_ma > 0.0 {
        let z: f64 = StandardNormal.sample(rng);
        i += params.current_noise_sd_ma * z;
    }
    if i.is_finite() { i } else { 0.0 }
}
