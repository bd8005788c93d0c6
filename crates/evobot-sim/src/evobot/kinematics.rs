//! Differential-drive kinematics of thesis eq. A.1, integrated exactly.
//!
//! Eq. A.1 with `v1` the right and `v2` the left wheel velocity and `l` the
//! distance between the wheels:
//!
//! ```text
//! x' = (v1 + v2) / 2 cos(theta)
//! y' = (v1 + v2) / 2 sin(theta)
//! theta' = (v1 - v2) / l
//! ```
//!
//! For wheel speeds held constant over a step `dt` the solution is a
//! circular arc (a straight segment when `v1 = v2`). [`integrate`] returns
//! it in closed form: the chord has length `v dt sinc(w dt / 2)` and points
//! along the mid-step heading `theta + w dt / 2`, which is exact for every
//! `w` and has no `0 / 0` at `w = 0`.
//!
//! Units: positions in millimetres, speeds in mm/s, angles in radians
//! (counter-clockwise from +x, as in eq. A.1), times in seconds.

use serde::{Deserialize, Serialize};
use std::f64::consts::{PI, TAU};

/// A posture `(x, y, theta)` (the thesis's `p_c`): millimetres and radians.
///
/// ```
/// use evobot_sim::evobot::kinematics::Pose;
///
/// let p = Pose::new(900.0, 900.0, 0.0);
/// assert_eq!(p.x, 900.0);
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    /// x, mm.
    pub x: f64,
    /// y, mm.
    pub y: f64,
    /// Heading, radians, counter-clockwise from +x. Not wrapped: it keeps
    /// counting turns, so `theta1 - theta0` is the rotation in between.
    pub theta: f64,
}

impl Pose {
    /// The pose `(x, y, theta)`.
    pub const fn new(x: f64, y: f64, theta: f64) -> Self {
        Pose { x, y, theta }
    }

    /// Whether all three components are finite.
    pub fn is_finite(&self) -> bool {
        self.x.is_finite() && self.y.is_finite() && self.theta.is_finite()
    }
}

/// The body's forward speed `v = (v1 + v2) / 2` (mm/s) and turn rate
/// `w = (v1 - v2) / l` (rad/s) of eq. A.1, from the right (`v1`) and left
/// (`v2`) wheel speeds and the wheelbase `l` (mm).
///
/// ```
/// use evobot_sim::evobot::kinematics::body_velocity;
///
/// let (v, w) = body_velocity(100.0, 100.0, 98.0);
/// assert_eq!((v, w), (100.0, 0.0));
/// let (v, w) = body_velocity(49.0, -49.0, 98.0);
/// assert_eq!((v, w), (0.0, 1.0));
/// ```
pub fn body_velocity(v_right: f64, v_left: f64, wheelbase: f64) -> (f64, f64) {
    ((v_right + v_left) / 2.0, (v_right - v_left) / wheelbase)
}

/// `sin(x) / x`, with its Taylor series near 0 so that it is exact to
/// rounding everywhere.
fn sinc(x: f64) -> f64 {
    if x.abs() < 1e-4 {
        let x2 = x * x;
        1.0 - x2 / 6.0 + x2 * x2 / 120.0
    } else {
        x.sin() / x
    }
}

/// The pose after `dt` seconds at constant right/left wheel speeds
/// (mm/s), by the exact solution of eq. A.1.
///
/// ```
/// use evobot_sim::evobot::kinematics::{integrate, Pose};
///
/// // Straight: 100 mm/s for 2 s covers 200 mm.
/// let p = integrate(Pose::new(0.0, 0.0, 0.0), 100.0, 100.0, 98.0, 2.0);
/// assert!((p.x - 200.0).abs() < 1e-9 && p.y.abs() < 1e-9);
/// // Spin in place: opposite speeds turn by 2 v t / l.
/// let p = integrate(Pose::new(0.0, 0.0, 0.0), 49.0, -49.0, 98.0, 1.5);
/// assert!((p.theta - 1.5).abs() < 1e-12 && p.x.abs() < 1e-12);
/// ```
pub fn integrate(pose: Pose, v_right: f64, v_left: f64, wheelbase: f64, dt: f64) -> Pose {
    let (v, w) = body_velocity(v_right, v_left, wheelbase);
    let half = w * dt / 2.0;
    let chord = v * dt * sinc(half);
    let mid = pose.theta + half;
    Pose {
        x: pose.x + chord * mid.cos(),
        y: pose.y + chord * mid.sin(),
        theta: pose.theta + w * dt,
    }
}

/// [`integrate`], also returning the mid-step heading `theta + w dt / 2`
/// and its `sin_cos`, which the swarm's optical flow reuses when its own
/// mid-step heading comes out the same (one `sincos` fewer per step).
#[inline]
pub(crate) fn integrate_with_mid(
    pose: Pose,
    v_right: f64,
    v_left: f64,
    wheelbase: f64,
    dt: f64,
) -> (Pose, f64, (f64, f64)) {
    let (v, w) = body_velocity(v_right, v_left, wheelbase);
    let half = w * dt / 2.0;
    let chord = v * dt * sinc(half);
    let mid = pose.theta + half;
    let (s, c) = mid.sin_cos();
    let end = Pose {
        x: pose.x + chord * c,
        y: pose.y + chord * s,
        theta: pose.theta + w * dt,
    };
    (end, mid, (s, c))
}

/// `angle` wrapped to `[-pi, pi]`.
///
/// ```
/// use evobot_sim::evobot::kinematics::wrap_angle;
/// use std::f64::consts::PI;
///
/// assert!((wrap_angle(3.0 * PI / 2.0) + PI / 2.0).abs() < 1e-12);
/// assert_eq!(wrap_angle(0.5), 0.5);
/// ```
pub fn wrap_angle(angle: f64) -> f64 {
    if (-PI..=PI).contains(&angle) {
        return angle;
    }
    let a = (angle + PI).rem_euclid(TAU) - PI;
    // rem_euclid can round up to TAU itself: keep the result in range.
    a.clamp(-PI, PI)
}

/// `angle` (degrees) wrapped to `[-180, 180]`.
///
/// ```
/// use evobot_sim::evobot::kinematics::wrap_degrees;
///
/// assert_eq!(wrap_degrees(190.0), -170.0);
/// ```
pub fn wrap_degrees(angle: f64) -> f64 {
    if (-180.0..=180.0).contains(&angle) {
        return angle;
    }
    ((angle + 180.0).rem_euclid(360.0) - 180.0).clamp(-180.0, 180.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn arc_matches_the_closed_form_circle() {
        // v1 = 120, v2 = 80, l = 100: v = 100, w = 0.4, radius 250.
        let p = integrate(Pose::new(0.0, 0.0, 0.0), 120.0, 80.0, 100.0, 2.0);
        let (r, th) = (250.0, 0.8f64);
        assert!((p.x - r * th.sin()).abs() < 1e-9);
        assert!((p.y - r * (1.0 - th.cos())).abs() < 1e-9);
        assert!((p.theta - th).abs() < 1e-12);
    }

    #[test]
    fn integrate_with_mid_is_integrate() {
        for (vr, vl) in [(120.0, 80.0), (100.0, 100.0), (-49.0, 49.0), (0.0, 0.0)] {
            let p = Pose::new(10.0, -3.0, 0.7);
            let (end, mid, (s, c)) = integrate_with_mid(p, vr, vl, 98.0, 0.05);
            assert_eq!(end, integrate(p, vr, vl, 98.0, 0.05));
            assert_eq!((s, c), mid.sin_cos());
        }
    }

    #[test]
    fn tiny_turn_rates_are_continuous() {
        let a = integrate(Pose::new(0.0, 0.0, 0.3), 100.0 + 1e-9, 100.0, 98.0, 1.0);
        let b = integrate(Pose::new(0.0, 0.0, 0.3), 100.0, 100.0, 98.0, 1.0);
        assert!((a.x - b.x).abs() < 1e-6 && (a.y - b.y).abs() < 1e-6);
    }

    #[test]
    fn wrapping_stays_in_range() {
        for k in -20..20 {
            let a = f64::from(k) * 0.7;
            let w = wrap_angle(a);
            assert!((-PI..=PI).contains(&w));
            assert!(((a - w) / TAU - ((a - w) / TAU).round()).abs() < 1e-9);
            let d = wrap_degrees(a * 100.0);
            assert!((-180.0..=180.0).contains(&d));
        }
    }
}
