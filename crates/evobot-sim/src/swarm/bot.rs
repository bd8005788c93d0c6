//! One swarm member: the single robot's firmware and sensor models
//! ([`SpeedLoop`], [`Motor`], [`encoder_counts`], [`Reckon`], [`Battery`],
//! [`IrParams::read`](crate::evobot::ir::IrParams::read), eq. A.1's
//! [`integrate`]) driven by the world's steps, with its own clock, gyro
//! bias, packet schedule and random stream.
//!
//! A step has three parts, so that the world can run the first and last in
//! parallel and settle collisions in between:
//!
//! 1. [`Bot::propose`]: the motors run over the step (split at the speed
//!    loop's ticks on the robot's own clock, each tick running the
//!    firmware's `Motorcontroller` on the encoder counts at that moment),
//!    and the body's *intended* arc follows from the treads' ground travel;
//! 2. the world moves the body as far along that arc as walls, obstacles
//!    and other robots allow;
//! 3. [`Bot::commit`] feeds the body's real motion to the optical flow
//!    (which sees the floor, so a blocked robot's flow stays still while
//!    its encoders keep counting), and [`Bot::packet`] sends the sensor
//!    packet when it is due.

use super::params::{Fidelity, SwarmParams};
use super::sensors::{Clock, SwarmReading, gauss};
use super::world::each3;
use crate::evobot::Readings;
use crate::evobot::exact::floor;
use crate::evobot::firmware::{LEFT, Motor, OUTPUT_LIMIT, RIGHT, SpeedLoop, encoder_counts};
use crate::evobot::kinematics::{Pose, integrate_with_mid};
use crate::evobot::power::{Battery, read_current_ma};
use crate::evobot::reckon::Reckon;
use crate::geometry::Vec2;
use rl_core::seed::RlRng;

/// The arc a robot would like to drive this step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Proposal {
    /// The pose at the end of the free arc.
    pub target: Pose,
    /// Length of the arc, mm: no point of it is further from the start.
    pub reach_mm: f64,
}

impl Default for Proposal {
    fn default() -> Self {
        Proposal {
            target: Pose::new(0.0, 0.0, 0.0),
            reach_mm: 0.0,
        }
    }
}

/// A swarm robot's state (the pose is held by the world).
#[derive(Debug, Clone)]
pub(crate) struct Bot {
    pub rng: RlRng,
    pub clock: Clock,
    pub motors: [Motor; 2],
    pub wheel_travel_mm: [f64; 2],
    pub speed_loop: SpeedLoop,
    pub reckon: Reckon,
    pub battery: Battery,
    pub obstacle_flag: bool,
    pub blocked: bool,
    pub driven: bool,
    pub boot_theta: f64,
    pub gyro_bias_deg_s: f64,
    pub next_packet_local_ms: f64,
    pub last_packet_theta: f64,
    pub last_packet_world_ms: f64,
    pub ir: [i32; 3],
    pub packet: Option<SwarmReading>,
    /// The last proposal's mid-step heading and its `sin_cos` (for
    /// [`Bot::commit`]).
    pub mid_theta: f64,
    pub mid_sin_cos: (f64, f64),
    /// The [`Fidelity::Lean`] model's state (unused by the firmware model).
    pub lean: LeanState,
}

/// What a [`Fidelity::Lean`] robot's drive does for its present
/// set-points and motor scale (recomputed only when they change).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct LeanDrive {
    /// The set-points and scale this was computed for.
    key: ([i32; 2], [f64; 2]),
    /// Tread speeds tracked, mm/s: the set-points clamped to the top
    /// speed the scale allows.
    target: [f64; 2],
    /// The outputs the firmware's loop settles at for `target` (the
    /// packet's motor fields).
    outputs: [i32; 2],
    /// The PWM duties of `outputs`.
    duty: [f64; 2],
    /// The battery current at `duty`, mA.
    current_ma: f64,
}

impl LeanDrive {
    fn new(params: &SwarmParams, set_points: [i32; 2], scale: [f64; 2]) -> Self {
        let mut target = [0.0; 2];
        let mut outputs = [0; 2];
        let mut duty = [0.0; 2];
        for side in [LEFT, RIGHT] {
            let m = &params.robot.motors[side];
            let sc = scale[side];
            let top = m.steady_speed(sc);
            let v = f64::from(set_points[side]).clamp(-top, top);
            target[side] = v;
            // The duty at which `steady_speed` gives `v` (its inverse),
            // in whole percent of the scaled driver as the loop outputs.
            let d = if v == 0.0 {
                0.0
            } else {
                v.signum() * (m.deadband + (1.0 - m.deadband) * v.abs() / m.max_speed_mm_s)
            };
            let u = (100.0 * d / sc).round();
            let u = u.clamp(-f64::from(OUTPUT_LIMIT), f64::from(OUTPUT_LIMIT)) as i32;
            outputs[side] = u;
            duty[side] = (sc * f64::from(u) / 100.0).clamp(-1.0, 1.0);
        }
        LeanDrive {
            key: (set_points, scale),
            target,
            outputs,
            duty,
            current_ma: params.robot.power.current_ma(duty[LEFT], duty[RIGHT]),
        }
    }
}

/// A [`Fidelity::Lean`] robot's motion state.
#[derive(Debug, Clone, Copy)]
pub(crate) struct LeanState {
    /// Tread surface speeds `[left, right]`, mm/s.
    speed: [f64; 2],
    /// The heading as a unit vector: `(cos, sin)` of the pose's heading,
    /// to rounding.
    pub heading: Vec2,
    /// The heading at the end of the last proposal's arc.
    target_heading: Vec2,
    /// Where the body was at the optical flow's last update.
    span_start: Pose,
    /// The turn since then, rad (not wrapped).
    span_dtheta: f64,
    /// Whether a motor output was non-zero since then.
    span_driven: bool,
    drive: LeanDrive,
}

/// The step's shared constants of [`Fidelity::Lean`]'s speed tracking:
/// over `dt` seconds a tread at speed `v0` tracking `v` ends at `v + (v0 -
/// v) decay` having travelled `v dt + (v0 - v) lag` (the exact solution of
/// `v' = (v_target - v) / tau`; `decay = exp(-dt / tau)`, `lag = tau (1 -
/// decay)`; both 0 for ideal tracking).
#[derive(Debug, Clone, Copy)]
pub(crate) struct LeanStep {
    pub dt: f64,
    pub decay: f64,
    pub lag: f64,
}

impl LeanStep {
    pub fn new(params: &SwarmParams, dt: f64) -> Self {
        let tau = match params.fidelity {
            Fidelity::Lean(l) => l.speed_time_constant_ms / 1000.0,
            Fidelity::Firmware => 0.0,
        };
        if tau > 0.0 {
            let decay = (-dt / tau).exp();
            LeanStep {
                dt,
                decay,
                lag: tau * (1.0 - decay),
            }
        } else {
            LeanStep {
                dt,
                decay: 0.0,
                lag: 0.0,
            }
        }
    }
}

/// Turns up to this (rad) use the polynomials of [`rotation`].
const POLY_TURN: f64 = 0.25;

/// `(sin a, cos a)` for `|a| <= POLY_TURN` by their Taylor polynomials to
/// the `a^11` and `a^12` terms: the first term left out is below `0.25^13 /
/// 13! = 1.2e-18`, under the rounding of the sum.
#[inline]
pub(crate) fn rotation(a: f64) -> (f64, f64) {
    // Horner's scheme with the reciprocals folded at compile time (no
    // division on this path).
    let a2 = a * a;
    let s = a
        * (1.0
            - a2 * (1.0 / 6.0)
                * (1.0
                    - a2 * (1.0 / 20.0)
                        * (1.0
                            - a2 * (1.0 / 42.0)
                                * (1.0 - a2 * (1.0 / 72.0) * (1.0 - a2 * (1.0 / 110.0))))));
    let c = 1.0
        - a2 * 0.5
            * (1.0
                - a2 * (1.0 / 12.0)
                    * (1.0
                        - a2 * (1.0 / 30.0)
                            * (1.0
                                - a2 * (1.0 / 56.0)
                                    * (1.0 - a2 * (1.0 / 90.0) * (1.0 - a2 * (1.0 / 132.0))))));
    (s, c)
}

/// `tan(x) / x` for `|x| <= POLY_TURN / 2` by its series to the `x^14`
/// term (the next, about `5.9e-4 x^16`, is below 1e-18 at 0.125).
#[inline]
fn tan_over_x(x: f64) -> f64 {
    let x2 = x * x;
    1.0 + x2
        * (1.0 / 3.0
            + x2 * (2.0 / 15.0
                + x2 * (17.0 / 315.0
                    + x2 * (62.0 / 2835.0
                        + x2 * (1382.0 / 155_925.0
                            + x2 * (21_844.0 / 6_081_075.0 + x2 * (929_569.0 / 638_512_875.0)))))))
}

impl LeanState {
    fn new(params: &SwarmParams, pose: Pose, speed_loop: &SpeedLoop) -> Self {
        let heading = Vec2::from_angle(pose.theta);
        LeanState {
            speed: [0.0; 2],
            heading,
            target_heading: heading,
            span_start: pose,
            span_dtheta: 0.0,
            span_driven: false,
            drive: LeanDrive::new(params, speed_loop.set_points(), speed_loop.scale()),
        }
    }
}

impl Bot {
    /// A robot booting at `pose` at world time `world_ms`.
    pub fn new(params: &SwarmParams, pose: Pose, world_ms: f64, mut rng: RlRng) -> Self {
        let clock = params.clock.draw(&mut rng);
        let gyro_bias_deg_s = gauss(params.gyro.bias_sd_deg_s, &mut rng);
        let first = params.packets.draw(&mut rng);
        Bot {
            clock,
            motors: [Motor::default(); 2],
            wheel_travel_mm: [0.0; 2],
            speed_loop: SpeedLoop::default(),
            reckon: Reckon::new(&params.robot.flow, pose),
            battery: Battery::default(),
            obstacle_flag: false,
            blocked: false,
            driven: false,
            boot_theta: pose.theta,
            gyro_bias_deg_s,
            next_packet_local_ms: clock.local_ms(world_ms) + first,
            last_packet_theta: pose.theta,
            last_packet_world_ms: world_ms,
            ir: [crate::evobot::ir::IR_NONE; 3],
            packet: None,
            mid_theta: f64::NAN,
            mid_sin_cos: (0.0, 1.0),
            lean: LeanState::new(params, pose, &SpeedLoop::default()),
            rng,
        }
    }

    /// The Lean drive for the present set-points and scale.
    fn lean_drive(&self, params: &SwarmParams) -> LeanDrive {
        let key = (self.speed_loop.set_points(), self.speed_loop.scale());
        if key == self.lean.drive.key {
            self.lean.drive
        } else {
            LeanDrive::new(params, key.0, key.1)
        }
    }

    /// The motor outputs `[left, right]` (-100..=100): the speed loop's, or
    /// for [`Fidelity::Lean`] the ones it would settle at.
    pub fn outputs(&self, params: &SwarmParams) -> [i32; 2] {
        match params.fidelity {
            Fidelity::Firmware => self.speed_loop.outputs(),
            Fidelity::Lean(_) => self.lean_drive(params).outputs,
        }
    }

    /// The PWM duties `[left, right]` of [`Bot::outputs`].
    pub fn duty(&self, params: &SwarmParams) -> [f64; 2] {
        match params.fidelity {
            Fidelity::Firmware => [self.speed_loop.duty(LEFT), self.speed_loop.duty(RIGHT)],
            Fidelity::Lean(_) => self.lean_drive(params).duty,
        }
    }

    /// Lean: part 1 of a step from `pose` (see [`LeanStep`] and
    /// [`LeanParams`](super::LeanParams)): the treads track their
    /// set-points, the body's arc follows from their travel (no slip), the
    /// heading vector turns by a rotation. No random draw, no `sin_cos`
    /// for turns up to [`POLY_TURN`].
    pub fn propose_lean(&mut self, params: &SwarmParams, pose: Pose, k: &LeanStep) -> Proposal {
        // The obstacle stop acts whenever the outputs drive forward with
        // the flag up (the firmware checks at each loop tick).
        if self.obstacle_flag {
            self.obstacle_check(params);
        }
        let key = (self.speed_loop.set_points(), self.speed_loop.scale());
        if key != self.lean.drive.key {
            self.lean.drive = LeanDrive::new(params, key.0, key.1);
        }
        let drive = &self.lean.drive;
        let mut travel = [0.0; 2];
        for side in [LEFT, RIGHT] {
            let v = drive.target[side];
            let e = self.lean.speed[side] - v;
            travel[side] = v * k.dt + e * k.lag;
            self.lean.speed[side] = v + e * k.decay;
            self.wheel_travel_mm[side] += travel[side];
        }
        self.driven = drive.outputs != [0, 0];
        self.battery.drain(drive.current_ma, k.dt);
        // Eq. A.1: mean travel and turn of the step.
        let d = (travel[RIGHT] + travel[LEFT]) / 2.0;
        let turn = (travel[RIGHT] - travel[LEFT]) / params.robot.wheelbase_mm;
        // (One division per robot-step; the polynomials below have none.)
        let h = self.lean.heading;
        let (offset, end_heading) = if turn.abs() <= POLY_TURN {
            let (s, c) = rotation(turn);
            let e = Vec2::new(h.x * c - h.y * s, h.y * c + h.x * s);
            // One Newton step back to unit length (rounding only).
            let n = 1.5 - 0.5 * (e.x * e.x + e.y * e.y);
            let e = Vec2::new(e.x * n, e.y * n);
            // The chord of the arc: along the mean of the start and end
            // headings (length cos(turn / 2)), of length d sinc(turn / 2).
            let f = 0.5 * d * tan_over_x(0.5 * turn);
            (Vec2::new(f * (h.x + e.x), f * (h.y + e.y)), e)
        } else {
            let half = turn / 2.0;
            let (s, c) = (pose.theta + half).sin_cos();
            let chord = d * half.sin() / half;
            (
                Vec2::new(chord * c, chord * s),
                Vec2::from_angle(pose.theta + turn),
            )
        };
        self.lean.target_heading = end_heading;
        Proposal {
            target: Pose::new(pose.x + offset.x, pose.y + offset.y, pose.theta + turn),
            reach_mm: d.abs(),
        }
    }

    /// Lean: part 3. The body moved from `old` to `new`, keeping its arc's
    /// turn; the flow sees the motion at the next packet
    /// ([`Bot::flush_flow`]).
    pub fn commit_lean(&mut self, old: Pose, new: Pose, blocked: bool) {
        self.blocked = blocked;
        self.lean.heading = self.lean.target_heading;
        self.lean.span_dtheta += new.theta - old.theta;
        self.lean.span_driven |= self.driven;
    }

    /// Lean: feeds the body's net motion since the last flush (the body
    /// is now at `pose`) to the optical flow in one update, in the frame of
    /// the span's mid heading. A no-op for the firmware model.
    pub fn flush_flow(&mut self, params: &SwarmParams, pose: Pose) {
        if !params.fidelity.is_lean() {
            return;
        }
        let l = &mut self.lean;
        let (ex, ey) = (pose.x - l.span_start.x, pose.y - l.span_start.y);
        if ex != 0.0 || ey != 0.0 || l.span_dtheta != 0.0 || l.span_driven {
            let (s, c) = (l.span_start.theta + l.span_dtheta / 2.0).sin_cos();
            let forward = ex * c + ey * s;
            let left = -ex * s + ey * c;
            self.reckon.update(
                &params.robot.flow,
                forward,
                left,
                l.span_dtheta,
                l.span_driven,
            );
        }
        l.span_start = pose;
        l.span_dtheta = 0.0;
        l.span_driven = false;
    }

    pub fn encoder_counts(&self, params: &SwarmParams) -> [i32; 2] {
        let c = params.robot.encoder_counts_per_mm;
        [
            encoder_counts(self.wheel_travel_mm[LEFT], c),
            encoder_counts(self.wheel_travel_mm[RIGHT], c),
        ]
    }

    /// Runs both motors for `h` seconds at the loop's present duty.
    fn run_motors(&mut self, params: &SwarmParams, h: f64, travel: &mut [f64; 2]) {
        if h <= 0.0 {
            return;
        }
        let duty = [self.speed_loop.duty(LEFT), self.speed_loop.duty(RIGHT)];
        let m = &params.robot.motors;
        // One `exp` for both motors when their lags are equal (the
        // default): the same value `advance` would compute for each.
        let d_left = m[LEFT].decay(h);
        let decay = [
            d_left,
            if m[RIGHT].time_constant_ms == m[LEFT].time_constant_ms {
                d_left
            } else {
                m[RIGHT].decay(h)
            },
        ];
        for side in [LEFT, RIGHT] {
            let t = self.motors[side].advance_decayed(&m[side], duty[side], h, decay[side]);
            self.wheel_travel_mm[side] += t;
            travel[side] += t;
        }
        self.driven |= self.speed_loop.outputs() != [0, 0];
        self.battery
            .drain(params.robot.power.current_ma(duty[LEFT], duty[RIGHT]), h);
    }

    /// The firmware's `bt_shell_run` reaction to the obstacle flag: both
    /// outputs forward and the flag up zeroes the set-points.
    fn obstacle_check(&mut self, params: &SwarmParams) {
        let [l, r] = self.outputs(params);
        if params.robot.obstacle_stop.enabled && self.obstacle_flag && l > 0 && r > 0 {
            self.speed_loop.move_motors(0, 0);
            self.obstacle_flag = false;
        }
    }

    /// Part 1 of a step from world time `t0_ms` lasting `dt_ms`.
    pub fn propose(
        &mut self,
        params: &SwarmParams,
        pose: Pose,
        t0_ms: f64,
        dt_ms: f64,
    ) -> Proposal {
        let t1_ms = t0_ms + dt_ms;
        let period = f64::from(params.robot.speed_loop.period_ms);
        let (local0, local1) = (self.clock.local_ms(t0_ms), self.clock.local_ms(t1_ms));
        let mut travel = [0.0; 2];
        let mut at = t0_ms;
        self.driven = false;
        // Speed-loop ticks fall on multiples of the period of the robot's
        // own clock (`RtosTimer` started at boot).
        let mut k = floor(local0 / period) + 1.0;
        while k * period <= local1 {
            let tick = self.clock.world_ms(k * period).clamp(at, t1_ms);
            self.run_motors(params, (tick - at) / 1000.0, &mut travel);
            at = tick;
            let counts = self.encoder_counts(params);
            self.speed_loop.tick(
                counts,
                params.robot.encoder_counts_per_mm,
                &params.robot.speed_loop,
            );
            for side in [LEFT, RIGHT] {
                let sd = params.robot.motors[side].gain_noise_sd;
                if sd > 0.0 {
                    let g = 1.0 + gauss(sd, &mut self.rng);
                    self.motors[side].set_gain(g);
                }
            }
            self.obstacle_check(params);
            k += 1.0;
        }
        self.run_motors(params, (t1_ms - at) / 1000.0, &mut travel);
        // Tread slip over the floor: the same random walk as the single
        // robot's (variance proportional to the distance).
        let slip = params.robot.slip_sd;
        let mut ground = travel;
        for g in &mut ground {
            if slip > 0.0 && *g != 0.0 {
                *g += gauss(slip * g.abs().sqrt(), &mut self.rng);
            }
        }
        let dt = dt_ms / 1000.0;
        let (v_right, v_left) = (ground[RIGHT] / dt, ground[LEFT] / dt);
        let (target, mid, mid_sin_cos) =
            integrate_with_mid(pose, v_right, v_left, params.robot.wheelbase_mm, dt);
        self.mid_theta = mid;
        self.mid_sin_cos = mid_sin_cos;
        Proposal {
            target,
            reach_mm: ((ground[RIGHT] + ground[LEFT]) / 2.0).abs(),
        }
    }

    /// Part 3: the body moved from `old` to `new` (`blocked` if it could
    /// not follow its arc). The optical flow sees this motion over the
    /// floor, in the mid-step body frame (as the single robot's substep).
    pub fn commit(&mut self, params: &SwarmParams, old: Pose, new: Pose, blocked: bool) {
        self.blocked = blocked;
        let dtheta = new.theta - old.theta;
        let mid = old.theta + dtheta / 2.0;
        // The arc's own mid-step heading is often the same double: then
        // its sine and cosine are already known (bit for bit).
        let (s, c) = if mid.to_bits() == self.mid_theta.to_bits() {
            self.mid_sin_cos
        } else {
            mid.sin_cos()
        };
        let (ex, ey) = (new.x - old.x, new.y - old.y);
        let forward = ex * c + ey * s;
        let left = -ex * s + ey * c;
        self.reckon
            .update(&params.robot.flow, forward, left, dtheta, self.driven);
    }

    /// Whether the packet is due at the end of a step ending at `t1_ms`.
    pub fn packet_due(&self, t1_ms: f64) -> bool {
        self.clock.local_ms(t1_ms) >= self.next_packet_local_ms
    }

    /// The IR readings, with the firmware's conversion and the sensor
    /// noise, for the true distances (mm) that `cast` returns. `cast` gets
    /// each ray's blind distance ([`IrParams::blind_beyond`](crate::evobot::ir::IrParams::blind_beyond)
    /// for the noise drawn first): it may stop looking there and return
    /// any distance at or beyond it, which reads `-1` as the true one
    /// does. The draws are those of three `IrParams::read` calls in
    /// order, so the readings are the same, bit for bit.
    pub fn read_ir(&mut self, params: &SwarmParams, cast: impl FnOnce([f64; 3]) -> [f64; 3]) {
        let ir = params.robot.ir;
        let z0 = ir.draw_noise(&mut self.rng);
        let z1 = ir.draw_noise(&mut self.rng);
        let z2 = ir.draw_noise(&mut self.rng);
        let z = [z0, z1, z2];
        let d = cast(each3(|k| ir.blind_beyond(z[k])));
        self.ir = each3(|k| ir.read_noisy(d[k], z[k]));
    }

    /// The sensor packet at the end of a step (after [`Bot::read_ir`]),
    /// then the firmware's `reckon.reset()` and obstacle flag, as
    /// `VirtualEvoBot::sample` does.
    pub fn packet(&mut self, params: &SwarmParams, robot: usize, pose: Pose, t1_ms: f64) {
        self.flush_flow(params, pose);
        let p = &params.robot;
        let local = self.clock.local_ms(t1_ms);
        let time_ms = floor(local.max(0.0)) as u64;
        let duty = self.duty(params);
        let current = p.power.current_ma(duty[LEFT], duty[RIGHT]);
        let current_ma = read_current_ma(&p.power, current, &mut self.rng);
        let voltage_v = self.battery.voltage_v(&p.power, current, &mut self.rng);
        let (imu_dx_mm, imu_dy_mm) = self.reckon.imu_displacement(&p.imu, pose, &mut self.rng);
        let yaw_deg = p
            .imu
            .yaw_reading_deg(pose.theta - self.boot_theta, time_ms, &mut self.rng);
        let (flow_dx_mm, flow_dy_mm, flow_dyaw_deg) = self.reckon.flow(&p.flow, &mut self.rng);
        let [encoder_left, encoder_right] = self.encoder_counts(params);
        let [motor_left, motor_right] = self.outputs(params);
        let span_s = (t1_ms - self.last_packet_world_ms) / 1000.0;
        let rate = if span_s > 0.0 {
            (pose.theta - self.last_packet_theta).to_degrees() / span_s
        } else {
            0.0
        };
        let gyro_z_deg_s =
            rate + self.gyro_bias_deg_s + gauss(params.gyro.noise_sd_deg_s, &mut self.rng);
        self.reckon.reset(pose);
        let stop = p.obstacle_stop;
        if stop.enabled {
            self.obstacle_flag = self.ir[1] > 0 && self.ir[1] <= stop.threshold_mm;
            self.obstacle_check(params);
        }
        self.last_packet_theta = pose.theta;
        self.last_packet_world_ms = t1_ms;
        self.next_packet_local_ms = local + params.packets.draw(&mut self.rng);
        let [ir_left_mm, ir_centre_mm, ir_right_mm] = self.ir;
        self.packet = Some(SwarmReading {
            robot,
            readings: Readings {
                time_ms,
                current_ma,
                voltage_v,
                ir_left_mm,
                ir_centre_mm,
                ir_right_mm,
                imu_dx_mm,
                imu_dy_mm,
                yaw_deg,
                flow_dx_mm,
                flow_dy_mm,
                flow_dyaw_deg,
                encoder_left,
                encoder_right,
                motor_left,
                motor_right,
            },
            gyro_z_deg_s,
            world_time_ms: t1_ms,
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        /// The rotation's polynomials are `sin` and `cos` to rounding over
        /// their whole range, and `tan_over_x` is `tan(x) / x`.
        #[test]
        fn prop_lean_polynomials_are_the_functions(a in -POLY_TURN..=POLY_TURN) {
            let (s, c) = rotation(a);
            prop_assert!((s - a.sin()).abs() <= 2e-17 + 2.0 * f64::EPSILON * a.abs(), "{} {}", s, a.sin());
            prop_assert!((c - a.cos()).abs() <= 2.0 * f64::EPSILON, "{} {}", c, a.cos());
            let x = a / 2.0;
            let exact = if x == 0.0 { 1.0 } else { x.tan() / x };
            prop_assert!((tan_over_x(x) - exact).abs() <= 4.0 * f64::EPSILON);
        }
    }

    /// The drive Lean tracks: set-points clamped to the top speed of the
    /// scaled driver, outputs the duty whose steady speed is the set-point.
    #[test]
    fn lean_drive_clamps_and_inverts_the_motor_curve() {
        let p = SwarmParams {
            fidelity: Fidelity::lean(),
            ..SwarmParams::default()
        };
        let d = LeanDrive::new(&p, [100, -500], [1.0, 0.5]);
        let m = p.robot.motors[LEFT];
        assert_eq!(d.target[LEFT], 100.0);
        // Half scale: the top speed is the steady speed at half duty.
        assert_eq!(d.target[RIGHT], -p.robot.motors[RIGHT].steady_speed(0.5));
        assert_eq!(d.outputs[RIGHT], -100);
        let u = d.outputs[LEFT];
        assert!((m.steady_speed(f64::from(u) / 100.0) - 100.0).abs() < m.max_speed_mm_s / 100.0);
        assert_eq!(LeanDrive::new(&p, [0, 0], [1.0; 2]).outputs, [0, 0]);
    }
}
