//! Dead reckoning from the optical-flow sensors and the IMU, as the
//! firmware's `Reckon` class keeps it.
//!
//! **Optical flow** (`Reckon::updateOpticalFlow`). Two ADNS5090 mouse
//! sensors sit side by side under the body, `sensor_distance_mm` apart
//! (`MOUSE_DISTANCE`, 28 mm in `bot00_cal.h`), on the axle line. Each reports
//! whole pixel counts along its own axes (`dx` to the right, `dy` forward);
//! the firmware divides them by its calibration `pxPerMM` and accumulates
//!
//! ```text
//! dx = (dxL + dxR) / 2,  dy = (dyL + dyR) / 2,  dA = (dyR - dyL) / distance
//! yaw += dA / 2;  X += dx cos(yaw) - dy sin(yaw);  Y += dx sin(yaw) + dy cos(yaw);  yaw += dA / 2
//! ```
//!
//! so `X` points to the right of, and `Y` along, the heading at the last
//! reset, and yaw is counter-clockwise. The sensors see the body move over
//! the floor, not the wheels turn: a robot pushing against a wall shows
//! encoder ticks and no flow (thesis A.3.1's slippage cue).
//!
//! **IMU displacement** (`Reckon::updateIMU`). The firmware integrates the
//! forward acceleration twice, with a threshold filter, and adds the
//! forward velocity to *both* `IMU_X` and `IMU_Y`; the public sensor logs
//! indeed show the two fields equal. [`ImuDisplacement::Firmware`] (the
//! default) reports the body's forward travel in both fields;
//! [`ImuDisplacement::BodyFrame`] reports right and forward components of
//! the displacement instead. Either way the fields hold exactly 0 while the
//! motors are idle, as the firmware's velocity reset makes them.
//!
//! **Reset** (`Reckon::reset`, called by the sensor packet `print_all`, the
//! `O` answer and the `?` command): zeroes the flow sums (`flowX`, `flowY`,
//! `flowYaw`, and the per-sensor `flow_dx_L` ... `flow_dy_R`) and the IMU
//! displacement. It leaves the encoder counters (their reset is commented
//! out) and the absolute IMU yaw (the packet prints `imu_data.ypr[0]`, not
//! the offset-corrected `IMU_YAW()`) alone.

use super::exact::floor;
use super::firmware::{LEFT, RIGHT};
use super::kinematics::{Pose, wrap_angle, wrap_degrees};
use rand::Rng;
use rand_distr::{Distribution, StandardNormal};
use rl_core::ParamError;
use serde::{Deserialize, Serialize};

fn gauss<R: Rng + ?Sized>(sd: f64, rng: &mut R) -> f64 {
    if sd > 0.0 {
        let z: f64 = StandardNormal.sample(rng);
        sd * z
    } else {
        0.0
    }
}

fn check_non_negative(name: &'static str, v: f64) -> Result<(), ParamError> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else if v.is_nan() || v.is_infinite() {
        Err(ParamError::NotFinite { name, value: v })
    } else {
        Err(ParamError::OutOfRange {
            name,
            range: "[0, inf)",
            value: v,
        })
    }
}

fn check_positive(name: &'static str, v: f64) -> Result<(), ParamError> {
    check_non_negative(name, v)?;
    if v > 0.0 {
        Ok(())
    } else {
        Err(ParamError::OutOfRange {
            name,
            range: "(0, inf)",
            value: v,
        })
    }
}

/// The optical-flow sensors.
///
/// ```
/// use evobot_sim::evobot::reckon::FlowParams;
///
/// let p = FlowParams::default();
/// assert_eq!((p.px_per_mm, p.sensor_distance_mm), ([10.0, 10.0], 28.0));
/// p.check()?;
/// # Ok::<(), rl_core::ParamError>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FlowParams {
    /// True resolution of the left and right sensors, pixels per mm (10:
    /// `L_MOUSE_PX_PER_MM`, `R_MOUSE_PX_PER_MM` of `bot00_cal.h`). The
    /// firmware's calibration starts equal to it; the `k` command changes
    /// the calibration only, so a mismatch is a calibration error.
    pub px_per_mm: [f64; 2],
    /// True distance between the two sensors, mm (28, `MOUSE_DISTANCE`).
    pub sensor_distance_mm: f64,
    /// Gaussian noise on each reported displacement, mm (0.05), added only
    /// when the sensors saw motion since the last reset.
    pub noise_sd_mm: f64,
    /// Gaussian noise on the reported flow yaw, degrees (0.1), likewise.
    pub yaw_noise_sd_deg: f64,
}

impl Default for FlowParams {
    fn default() -> Self {
        FlowParams {
            px_per_mm: [10.0, 10.0],
            sensor_distance_mm: 28.0,
            noise_sd_mm: 0.05,
            yaw_noise_sd_deg: 0.1,
        }
    }
}

impl FlowParams {
    /// Rejects non-positive resolutions or distance and negative noise.
    pub fn check(&self) -> Result<(), ParamError> {
        check_positive("flow px per mm", self.px_per_mm[LEFT])?;
        check_positive("flow px per mm", self.px_per_mm[RIGHT])?;
        check_positive("flow sensor distance", self.sensor_distance_mm)?;
        check_non_negative("flow noise sd", self.noise_sd_mm)?;
        check_non_negative("flow yaw noise sd", self.yaw_noise_sd_deg)
    }
}

/// What the IMU displacement fields hold.
///
/// ```
/// use evobot_sim::evobot::reckon::{ImuDisplacement, ImuParams};
///
/// assert_eq!(ImuParams::default().displacement, ImuDisplacement::Firmware);
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum ImuDisplacement {
    /// As the firmware: the forward travel in both fields.
    #[default]
    Firmware,
    /// Right (x) and forward (y) components of the displacement since the
    /// last reset, in the body frame at that reset.
    BodyFrame,
}

/// The MPU6050 IMU.
///
/// ```
/// use evobot_sim::evobot::reckon::ImuParams;
///
/// ImuParams::default().check()?;
/// # Ok::<(), rl_core::ParamError>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ImuParams {
    /// Yaw the IMU reports at power-on, degrees (0: the DMP starts from its
    /// own frame; it has no compass).
    pub yaw_at_boot_deg: f64,
    /// Gaussian noise on the yaw, degrees (0.05: the logs show the yaw
    /// steady to 0.1 degree at rest).
    pub yaw_noise_sd_deg: f64,
    /// Gyro drift, degrees per second (0).
    pub yaw_drift_deg_per_s: f64,
    /// What the displacement fields hold.
    pub displacement: ImuDisplacement,
    /// Gaussian noise on the displacement, mm (0.3), added only when a
    /// motor was driven since the last reset.
    pub displacement_noise_sd_mm: f64,
    /// Gaussian noise on each acceleration, m/s^2 (0.05).
    pub acc_noise_sd: f64,
    /// Gaussian noise on pitch and roll, radians (0.002; the floor is flat).
    pub tilt_noise_sd_rad: f64,
}

impl Default for ImuParams {
    fn default() -> Self {
        ImuParams {
            yaw_at_boot_deg: 0.0,
            yaw_noise_sd_deg: 0.05,
            yaw_drift_deg_per_s: 0.0,
            displacement: ImuDisplacement::Firmware,
            displacement_noise_sd_mm: 0.3,
            acc_noise_sd: 0.05,
            tilt_noise_sd_rad: 0.002,
        }
    }
}

impl ImuParams {
    /// Rejects non-finite values and negative noise.
    pub fn check(&self) -> Result<(), ParamError> {
        for (name, v) in [
            ("IMU yaw at boot", self.yaw_at_boot_deg),
            ("IMU yaw drift", self.yaw_drift_deg_per_s),
        ] {
            if !v.is_finite() {
                return Err(ParamError::NotFinite { name, value: v });
            }
        }
        check_non_negative("IMU yaw noise sd", self.yaw_noise_sd_deg)?;
        check_non_negative("IMU displacement noise sd", self.displacement_noise_sd_mm)?;
        check_non_negative("IMU acceleration noise sd", self.acc_noise_sd)?;
        check_non_negative("IMU tilt noise sd", self.tilt_noise_sd_rad)
    }

    /// The IMU yaw reading, degrees in `[-180, 180]`: the yaw at boot plus
    /// `turned_rad` (the body's rotation since boot), plus the drift after
    /// `time_ms` since boot and Gaussian noise from `rng`.
    ///
    /// ```
    /// use evobot_sim::evobot::reckon::ImuParams;
    /// use rl_core::seed::Seed;
    ///
    /// let imu = ImuParams { yaw_noise_sd_deg: 0.0, ..ImuParams::default() };
    /// let yaw = imu.yaw_reading_deg(std::f64::consts::PI, 0, &mut Seed::root(0).rng());
    /// assert!((yaw.abs() - 180.0).abs() < 1e-9);
    /// ```
    pub fn yaw_reading_deg<R: Rng + ?Sized>(
        &self,
        turned_rad: f64,
        time_ms: u64,
        rng: &mut R,
    ) -> f64 {
        let drift = self.yaw_drift_deg_per_s * time_ms as f64 / 1000.0;
        wrap_degrees(
            wrap_degrees(self.yaw_at_boot_deg + turned_rad.to_degrees() + drift)
                + gauss(self.yaw_noise_sd_deg, rng),
        )
    }
}

/// The `O` answer: each flow sensor's displacement (mm, its own axes:
/// `dx` right, `dy` forward) since the last reset. See
/// [`VirtualEvoBot::flow_sensors`](crate::evobot::VirtualEvoBot::flow_sensors).
///
/// ```
/// use evobot_sim::evobot::VirtualEvoBot;
/// use rl_core::seed::Seed;
///
/// let mut bot = VirtualEvoBot::thesis();
/// let o = bot.flow_sensors(&mut Seed::root(0).rng());
/// assert_eq!((o.dx_left_mm, o.dy_right_mm), (0.0, 0.0)); // no motion yet
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FlowSensors {
    /// Left sensor, sideways.
    pub dx_left_mm: f64,
    /// Left sensor, forward.
    pub dy_left_mm: f64,
    /// Right sensor, sideways.
    pub dx_right_mm: f64,
    /// Right sensor, forward.
    pub dy_right_mm: f64,
}

/// The firmware's flow calibration (`pxPerMM` of each sensor and
/// `flowSensorDistance`), set by the `k` command.
///
/// ```
/// use evobot_sim::evobot::kinematics::Pose;
/// use evobot_sim::evobot::reckon::{FlowCalibration, FlowParams, Reckon};
///
/// let r = Reckon::new(&FlowParams::default(), Pose::new(0.0, 0.0, 0.0));
/// assert_eq!(
///     r.calibration(),
///     FlowCalibration { px_per_mm: [10.0, 10.0], sensor_distance_mm: 28.0 }
/// );
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FlowCalibration {
    /// Pixels per mm assumed for the left and right sensors.
    pub px_per_mm: [f64; 2],
    /// Sensor distance assumed, mm.
    pub sensor_distance_mm: f64,
}

/// The dead-reckoning state: the sensor chips' pixel accumulators and the
/// firmware's sums since the last reset.
///
/// ```
/// use evobot_sim::evobot::kinematics::Pose;
/// use evobot_sim::evobot::reckon::{FlowParams, ImuParams, Reckon};
/// use rl_core::seed::Seed;
///
/// let flow = FlowParams { noise_sd_mm: 0.0, yaw_noise_sd_deg: 0.0, ..FlowParams::default() };
/// let mut r = Reckon::new(&flow, Pose::new(0.0, 0.0, 0.0));
/// for _ in 0..100 {
///     r.update(&flow, 0.5, 0.0, 0.0, true); // 50 mm straight ahead
/// }
/// let (dx, dy, dyaw) = r.flow(&flow, &mut Seed::root(0).rng());
/// assert!(dx.abs() < 1e-9 && (dy - 50.0).abs() < 0.11 && dyaw.abs() < 1e-9);
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Reckon {
    calibration: FlowCalibration,
    /// Per sensor `[dx, dy]` physical pixel accumulators (never reset: the
    /// fraction of a pixel stays in the chip).
    px: [[f64; 2]; 2],
    flow_x: f64,
    flow_y: f64,
    flow_yaw: f64,
    per_sensor: [[f64; 2]; 2],
    flow_moved: bool,
    forward_mm: f64,
    driven: bool,
    pose_at_reset: Pose,
}

impl Reckon {
    /// A fresh state for a robot at `pose`, with the firmware's calibration
    /// equal to the sensors' true values.
    pub fn new(flow: &FlowParams, pose: Pose) -> Self {
        Reckon {
            calibration: FlowCalibration {
                px_per_mm: flow.px_per_mm,
                sensor_distance_mm: flow.sensor_distance_mm,
            },
            px: [[0.0; 2]; 2],
            flow_x: 0.0,
            flow_y: 0.0,
            flow_yaw: 0.0,
            per_sensor: [[0.0; 2]; 2],
            flow_moved: false,
            forward_mm: 0.0,
            driven: false,
            pose_at_reset: pose,
        }
    }

    /// The firmware's current flow calibration.
    pub fn calibration(&self) -> FlowCalibration {
        self.calibration
    }

    /// The `k` command: sets the calibration if every value is finite and
    /// positive (the firmware ignores the command otherwise); returns
    /// whether it was applied.
    pub fn set_calibration(&mut self, calibration: FlowCalibration) -> bool {
        let ok = |v: f64| v.is_finite() && v > 0.0;
        if ok(calibration.px_per_mm[LEFT])
            && ok(calibration.px_per_mm[RIGHT])
            && ok(calibration.sensor_distance_mm)
        {
            self.calibration = calibration;
            true
        } else {
            false
        }
    }

    /// `Reckon::reset`: zero the sums; `pose` is where the body is now.
    pub fn reset(&mut self, pose: Pose) {
        self.flow_x = 0.0;
        self.flow_y = 0.0;
        self.flow_yaw = 0.0;
        self.per_sensor = [[0.0; 2]; 2];
        self.flow_moved = false;
        self.forward_mm = 0.0;
        self.driven = false;
        self.pose_at_reset = pose;
    }

    /// One physics step of body motion over the floor: `forward_mm` along
    /// and `left_mm` to the left of the mid-step heading, and a rotation of
    /// `dtheta` radians; `driven` is whether a motor output was non-zero.
    pub fn update(
        &mut self,
        flow: &FlowParams,
        forward_mm: f64,
        left_mm: f64,
        dtheta: f64,
        driven: bool,
    ) {
        self.forward_mm += forward_mm;
        self.driven |= driven;
        // Each sensor's own motion: the body's, plus the rotation's at its
        // lateral offset (the left one moves back when the body turns left).
        let half = flow.sensor_distance_mm / 2.0;
        let motion = [
            [-left_mm, forward_mm - dtheta * half],
            [-left_mm, forward_mm + dtheta * half],
        ];
        let mut counts = [[0.0f64; 2]; 2];
        let mut moved = false;
        for side in [LEFT, RIGHT] {
            for axis in 0..2 {
                let before = self.px[side][axis];
                let after = before + motion[side][axis] * flow.px_per_mm[side];
                self.px[side][axis] = after;
                let c = floor(after) - floor(before);
                counts[side][axis] = if c.is_finite() { c } else { 0.0 };
                moved |= counts[side][axis] != 0.0;
            }
        }
        // `updateOpticalFlow` integrates only when a sensor reports motion.
        if !moved {
            return;
        }
        self.flow_moved = true;
        let cal = self.calibration;
        let mm = |side: usize, axis: usize| counts[side][axis] / cal.px_per_mm[side];
        let dx = (mm(LEFT, 0) + mm(RIGHT, 0)) / 2.0;
        let dy = (mm(LEFT, 1) + mm(RIGHT, 1)) / 2.0;
        let da = (mm(RIGHT, 1) - mm(LEFT, 1)) / cal.sensor_distance_mm;
        self.flow_yaw += da / 2.0;
        let (s, c) = self.flow_yaw.sin_cos();
        self.flow_x += dx * c - dy * s;
        self.flow_y += dx * s + dy * c;
        self.flow_yaw = wrap_angle(self.flow_yaw + da / 2.0);
        for side in [LEFT, RIGHT] {
            for axis in 0..2 {
                self.per_sensor[side][axis] += mm(side, axis);
            }
        }
    }

    /// The packet's flow fields `(flowX mm, flowY mm, flowYaw degrees)`,
    /// with noise when there was motion.
    pub fn flow<R: Rng + ?Sized>(&self, flow: &FlowParams, rng: &mut R) -> (f64, f64, f64) {
        if !self.flow_moved {
            return (0.0, 0.0, 0.0);
        }
        let x = self.flow_x + gauss(flow.noise_sd_mm, rng);
        let y = self.flow_y + gauss(flow.noise_sd_mm, rng);
        let yaw = self.flow_yaw.to_degrees() + gauss(flow.yaw_noise_sd_deg, rng);
        (x, y, yaw)
    }

    /// The `O` answer, with noise when there was motion.
    pub fn sensors<R: Rng + ?Sized>(&self, flow: &FlowParams, rng: &mut R) -> FlowSensors {
        let mut v = self.per_sensor;
        if self.flow_moved {
            for side in &mut v {
                for a in side.iter_mut() {
                    *a += gauss(flow.noise_sd_mm, rng);
                }
            }
        }
        FlowSensors {
            dx_left_mm: v[LEFT][0],
            dy_left_mm: v[LEFT][1],
            dx_right_mm: v[RIGHT][0],
            dy_right_mm: v[RIGHT][1],
        }
    }

    /// The packet's IMU displacement fields `(x, y)` mm for the body now at
    /// `pose`, with noise when a motor was driven.
    pub fn imu_displacement<R: Rng + ?Sized>(
        &self,
        imu: &ImuParams,
        pose: Pose,
        rng: &mut R,
    ) -> (f64, f64) {
        if !self.driven {
            return (0.0, 0.0);
        }
        match imu.displacement {
            ImuDisplacement::Firmware => {
                let d = self.forward_mm + gauss(imu.displacement_noise_sd_mm, rng);
                (d, d)
            }
            ImuDisplacement::BodyFrame => {
                let r = self.pose_at_reset;
                let (s, c) = r.theta.sin_cos();
                let (ex, ey) = (pose.x - r.x, pose.y - r.y);
                let forward = ex * c + ey * s;
                let right = ex * s - ey * c;
                (
                    right + gauss(imu.displacement_noise_sd_mm, rng),
                    forward + gauss(imu.displacement_noise_sd_mm, rng),
                )
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rl_core::seed::Seed;

    fn quiet() -> FlowParams {
        FlowParams {
            noise_sd_mm: 0.0,
            yaw_noise_sd_deg: 0.0,
            ..FlowParams::default()
        }
    }

    #[test]
    fn spin_in_place_gives_flow_yaw_only() {
        let p = quiet();
        let mut r = Reckon::new(&p, Pose::new(0.0, 0.0, 0.0));
        for _ in 0..1000 {
            r.update(&p, 0.0, 0.0, 0.001, true);
        }
        let (x, y, yaw) = r.flow(&p, &mut Seed::root(0).rng());
        // The two sensors' pixels arrive at different steps: a residue of
        // a pixel or so, never a drift.
        assert!(x.abs() < 0.2 && y.abs() < 0.2, "{x} {y}");
        // One pixel of 14 mm lever arm is 0.1 / 14 rad = 0.4 degree.
        assert!((yaw - 1.0f64.to_degrees()).abs() < 0.5, "{yaw}");
        let s = r.sensors(&p, &mut Seed::root(0).rng());
        assert!((s.dy_left_mm + 14.0).abs() <= 0.11 && (s.dy_right_mm - 14.0).abs() <= 0.11);
    }

    #[test]
    fn calibration_errors_bias_the_flow() {
        let p = quiet();
        let mut r = Reckon::new(&p, Pose::new(0.0, 0.0, 0.0));
        assert!(!r.set_calibration(FlowCalibration {
            px_per_mm: [0.0, 10.0],
            sensor_distance_mm: 28.0
        }));
        assert!(r.set_calibration(FlowCalibration {
            px_per_mm: [20.0, 10.0],
            sensor_distance_mm: 28.0
        }));
        for _ in 0..100 {
            r.update(&p, 1.0, 0.0, 0.0, true);
        }
        let s = r.sensors(&p, &mut Seed::root(0).rng());
        assert!((s.dy_left_mm - 50.0).abs() < 0.2 && (s.dy_right_mm - 100.0).abs() < 0.2);
        r.reset(Pose::new(0.0, 0.0, 0.0));
        assert_eq!(r.flow(&p, &mut Seed::root(0).rng()), (0.0, 0.0, 0.0));
    }
}
