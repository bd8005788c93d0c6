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

use super::params::SwarmParams;
use super::sensors::{Clock, SwarmReading, gauss};
use super::world::each3;
use crate::evobot::Readings;
use crate::evobot::exact::floor;
use crate::evobot::firmware::{LEFT, Motor, RIGHT, SpeedLoop, encoder_counts};
use crate::evobot::kinematics::{Pose, integrate_with_mid};
use crate::evobot::power::{Battery, read_current_ma};
use crate::evobot::reckon::Reckon;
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
            rng,
        }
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
        let [l, r] = self.speed_loop.outputs();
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
        let p = &params.robot;
        let local = self.clock.local_ms(t1_ms);
        let time_ms = floor(local.max(0.0)) as u64;
        let duty = [self.speed_loop.duty(LEFT), self.speed_loop.duty(RIGHT)];
        let current = p.power.current_ma(duty[LEFT], duty[RIGHT]);
        let current_ma = read_current_ma(&p.power, current, &mut self.rng);
        let voltage_v = self.battery.voltage_v(&p.power, current, &mut self.rng);
        let (imu_dx_mm, imu_dy_mm) = self.reckon.imu_displacement(&p.imu, pose, &mut self.rng);
        let yaw_deg = p
            .imu
            .yaw_reading_deg(pose.theta - self.boot_theta, time_ms, &mut self.rng);
        let (flow_dx_mm, flow_dy_mm, flow_dyaw_deg) = self.reckon.flow(&p.flow, &mut self.rng);
        let [encoder_left, encoder_right] = self.encoder_counts(params);
        let [motor_left, motor_right] = self.speed_loop.outputs();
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
