//! What robots and the server say to each other, whatever the encoding.
//!
//! The field set is the real EvoBot firmware's (`print_all` and
//! `ros_shell_connection` in its machine interface, see DESIGN.md section 5):
//! the [`legacy`](crate::legacy) codec writes and reads exactly these, and the
//! [`v2`](crate::v2) codec carries the same values in a binary payload.

use serde::{Deserialize, Serialize};

/// One sensor packet: the 16 fields the firmware streams in machine mode.
///
/// Legacy wire format (firmware `print_all`):
/// `&;time;current;voltage;irL;irC;irR;imu_dx;imu_dy;yaw;flow_x;flow_y;flow_yaw;encL;encR;motorL;motorR;\n\r`
/// with `printf` formats `%.0f;%.3f;%.3f;%.0f x3;%.1f x6;%d x4`. The legacy
/// text therefore quantises the float fields (to 1 ms, 0.001 mA/V, 1 mm and
/// 0.1 units); v2 carries them unquantised.
///
/// ```
/// use evobot_proto::message::SensorPacket;
/// let p = SensorPacket { time_ms: 1_000, ir_mm: [-1, 270, 708], ..SensorPacket::default() };
/// assert!(p.ir_mm[1] <= 270);
/// ```
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct SensorPacket {
    /// Robot clock at sampling, milliseconds since boot (`%.0f` of
    /// `getTime()*1000`). Successive differences are the sampling interval
    /// the thesis feeds the EKF (appendix A.3.3).
    pub time_ms: u64,
    /// Battery current in mA (`%.3f`).
    pub current_ma: f64,
    /// Battery voltage in V (`%.3f`).
    pub voltage_v: f64,
    /// Front IR distances left, centre, right in mm (`%.0f`); -1 when nothing
    /// is within range (the firmware's `IR_mm`: 170/x with x <= 0.24 -> -1,
    /// so at most about 708 mm).
    pub ir_mm: [i32; 3],
    /// IMU displacement x, y since the last packet (`%.1f`).
    pub imu_disp: [f64; 2],
    /// IMU yaw, absolute, degrees in [-180, 180] (`%.1f`).
    pub yaw_deg: f64,
    /// Optical-flow displacement x, y since the last packet, mm (`%.1f`).
    pub flow_mm: [f64; 2],
    /// Optical-flow yaw increment since the last packet, degrees (`%.1f`).
    pub flow_yaw_deg: f64,
    /// Cumulative X4 quadrature counts left, right (`%d`; about 10.6
    /// counts/mm).
    pub encoder: [i32; 2],
    /// Speed-loop outputs left, right, -100..=100 (`%d`).
    pub motor: [i32; 2],
}

/// A command from the server to a robot.
///
/// The legacy encoding of each variant is given on it; numbers are decimal
/// integers terminated by `;` (the firmware's `ros_get_cmd` also accepts `,`,
/// CR and `x` as terminators, and the legacy parser does too).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Command {
    /// `&`: leave the boot shell and enter machine mode (answered `&\n\r`
    /// plus CRC).
    EnterMachineMode,
    /// `$`: leave machine mode (answered `End Connection\n\r` plus CRC).
    LeaveMachineMode,
    /// `?`: connection check; also zeroes the per-packet flow and IMU
    /// increments (`reckon.reset()`), not the encoder counts. Answered
    /// [`Reply::Connection`] (`EBOTDEMO\n\r`).
    Connect,
    /// `A`: send one sensor packet now.
    RequestSensors,
    /// `w<L>;<R>;<ms>;`: wheel set-points in mm/s and a one-shot stop timer
    /// in ms (0 = run until told otherwise). Answered [`Reply::Motor`].
    SetWheelSpeeds {
        /// Left wheel set-point, mm/s.
        left_mm_s: i32,
        /// Right wheel set-point, mm/s.
        right_mm_s: i32,
        /// Stop both motors after this many ms; 0 runs on.
        stop_after_ms: u32,
    },
    /// `s`: on the legacy firmware this zeroes the motor outputs once
    /// (`MOTOR_STOP`), and the 50 ms speed loop drives them again towards
    /// the set-points: `w0;0;0;` is the reliable stop there. Over v2 the
    /// virtual robot stops for good (set-points and outputs).
    Stop,
    /// `M<L%>;<R%>;`: motor scale in percent, each in 1..=100 (the firmware
    /// ignores other values). Answered [`Reply::MotorScale`].
    MotorScale {
        /// Left motor scale, percent.
        left_pct: i32,
        /// Right motor scale, percent.
        right_pct: i32,
    },
    /// `K<increment>;<wheelbase>;`: encoder calibration, both in thousandths
    /// (the firmware divides by 1000), each > 0. Answered
    /// [`Reply::EncoderCalibration`].
    EncoderCalibration {
        /// Distance per encoder count, in thousandths of a mm.
        increment_milli: i32,
        /// Wheelbase, in thousandths of the firmware's unit.
        wheelbase_milli: i32,
    },
    /// `k<L>;<R>;<d>;`: optical-flow calibration: pixels per mm of the left
    /// and right sensors, in thousandths, and the sensor distance in um, each
    /// > 0. Answered [`Reply::FlowCalibration`].
    FlowCalibration {
        /// Left sensor pixels per mm, in thousandths.
        left_px_per_mm_milli: i32,
        /// Right sensor pixels per mm, in thousandths.
        right_px_per_mm_milli: i32,
        /// Distance between the flow sensors, um.
        distance_um: i32,
    },
    /// `U`: calibrate the IMU.
    CalibrateImu,
    /// `u`: calibrate the optical-flow sensors.
    CalibrateFlow,
    /// `j`: calibrate straight-line driving.
    CalibrateLine,
    /// `i`: read the IMU once. Answered [`Reply::Imu`].
    ReadImu,
    /// `Y`: read the yaw once. Answered [`Reply::Yaw`].
    ReadYaw,
    /// `O`: read the optical-flow sensors once. Answered [`Reply::Flow`].
    ReadFlow,
    /// `I`: read the IR sensors once. Answered [`Reply::Ir`].
    ReadIr,
    /// `c`: read the current sensor once. Answered [`Reply::Current`].
    ReadCurrent,
}

/// A robot's answer to a command, other than a sensor packet.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Reply {
    /// `&\n\r`: machine mode entered.
    MachineMode,
    /// `End Connection\n\r`: machine mode left.
    EndConnection,
    /// `EBOTDEMO\n\r`: answer to [`Command::Connect`].
    Connection,
    /// `L=<l>;R=<r>;t=<ms>\n\r`: echo of [`Command::SetWheelSpeeds`].
    Motor {
        /// Left set-point echoed, mm/s.
        left_mm_s: i32,
        /// Right set-point echoed, mm/s.
        right_mm_s: i32,
        /// Stop timer echoed, ms.
        stop_after_ms: i32,
    },
    /// `M;<l>;<r>;\n\r`: echo of [`Command::MotorScale`].
    MotorScale {
        /// Left scale echoed, percent.
        left_pct: i32,
        /// Right scale echoed, percent.
        right_pct: i32,
    },
    /// `K;<a>;<b>;\n\r`: echo of [`Command::EncoderCalibration`].
    EncoderCalibration {
        /// Increment echoed, thousandths.
        increment_milli: i32,
        /// Wheelbase echoed, thousandths.
        wheelbase_milli: i32,
    },
    /// `k;<a>;<b>;<c>;\n\r`: echo of [`Command::FlowCalibration`].
    FlowCalibration {
        /// Left pixels per mm echoed, thousandths.
        left_px_per_mm_milli: i32,
        /// Right pixels per mm echoed, thousandths.
        right_px_per_mm_milli: i32,
        /// Sensor distance echoed, um.
        distance_um: i32,
    },
    /// `i;ax;ay;az;yaw;pitch;roll;\n\r` (`%3.3f` each): accelerations and
    /// yaw-pitch-roll in radians.
    Imu {
        /// Accelerations x, y, z.
        acc: [f64; 3],
        /// Yaw, pitch, roll, radians.
        ypr: [f64; 3],
    },
    /// `y;<deg>;\n\r` (`%3.3f`): yaw in degrees.
    Yaw(f64),
    /// `O;dxL;dyL;dxR;dyR;\n\r` (`%.3f` each): optical-flow increments.
    Flow([f64; 4]),
    /// `<d>;<d>;<d>;<d>;<d>;\n\r`: five IR distances in mm (the firmware
    /// fills the two rear ones with its reading of 0, i.e. -1).
    Ir([i32; 5]),
    /// `I<mA>;\n\r` (`%3.3f`): current in mA.
    Current(f64),
    /// Any other CRC-checked line, without its `\n\r`. The firmware sends
    /// none (its boot shell output is not framed); this keeps unknown lines
    /// of other firmware versions instead of dropping them.
    Text(String),
}

/// Everything a robot sends, in either protocol.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Uplink {
    /// A sensor packet.
    Sensor(SensorPacket),
    /// An answer to a command.
    Reply(Reply),
}
