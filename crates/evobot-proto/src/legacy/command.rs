//! Server -> robot commands: the text encoder, and a robot-side parser that
//! reads a byte stream as the firmware does (see [`CommandDecoder`]).

use std::collections::VecDeque;

use super::error::EncodeError;
use super::text::Sink;
use crate::message::Command;
use crate::reject::{RejectCounts, RejectReason};

/// Most bytes `ros_get_cmd` can take before the terminator without running
/// past its `q_pow10` table (10^0..10^7).
pub const MAX_ARG_BYTES: usize = 8;

/// Smallest argument that fits [`MAX_ARG_BYTES`].
const ARG_MIN: i64 = -9_999_999;
/// Largest argument that fits [`MAX_ARG_BYTES`].
const ARG_MAX: i64 = 99_999_999;

fn check(field: &'static str, value: i64, min: i64, max: i64) -> Result<(), EncodeError> {
    if (min..=max).contains(&value) {
        Ok(())
    } else {
        Err(EncodeError::OutOfRange {
            field,
            value,
            min,
            max,
        })
    }
}

/// Append `cmd` as the firmware expects it: one key character, then each
/// number in decimal followed by `;` (`w100;-100;500;`).
///
/// Fails, leaving `out` unchanged, on an argument longer than
/// [`MAX_ARG_BYTES`] characters, or one the firmware ignores: `M` needs each
/// scale in 1..=100, `K` and `k` need positive values.
///
/// ```
/// use evobot_proto::legacy::encode_command;
/// use evobot_proto::message::Command;
/// let mut out = Vec::new();
/// encode_command(&Command::SetWheelSpeeds { left_mm_s: 100, right_mm_s: -100, stop_after_ms: 500 }, &mut out)?;
/// encode_command(&Command::RequestSensors, &mut out)?;
/// assert_eq!(out, b"w100;-100;500;A");
/// # Ok::<(), evobot_proto::legacy::EncodeError>(())
/// ```
pub fn encode_command(cmd: &Command, out: &mut Vec<u8>) -> Result<(), EncodeError> {
    let (key, args): (u8, &[(&'static str, i64, i64, i64)]) = match *cmd {
        Command::EnterMachineMode => (b'&', &[]),
        Command::LeaveMachineMode => (b'$', &[]),
        Command::Connect => (b'?', &[]),
        Command::RequestSensors => (b'A', &[]),
        Command::Stop => (b's', &[]),
        Command::CalibrateImu => (b'U', &[]),
        Command::CalibrateFlow => (b'u', &[]),
        Command::CalibrateLine => (b'j', &[]),
        Command::ReadImu => (b'i', &[]),
        Command::ReadYaw => (b'Y', &[]),
        Command::ReadFlow => (b'O', &[]),
        Command::ReadIr => (b'I', &[]),
        Command::ReadCurrent => (b'c', &[]),
        Command::SetWheelSpeeds {
            left_mm_s,
            right_mm_s,
            stop_after_ms,
        } => {
            return write_args(
                out,
                b'w',
                &[
                    ("left_mm_s", left_mm_s.into(), ARG_MIN, ARG_MAX),
                    ("right_mm_s", right_mm_s.into(), ARG_MIN, ARG_MAX),
                    ("stop_after_ms", stop_after_ms.into(), 0, ARG_MAX),
                ],
            );
        }
        Command::MotorScale {
            left_pct,
            right_pct,
        } => {
            return write_args(
                out,
                b'M',
                &[
                    ("left_pct", left_pct.into(), 1, 100),
                    ("right_pct", right_pct.into(), 1, 100),
                ],
            );
        }
        Command::EncoderCalibration {
            increment_milli,
            wheelbase_milli,
        } => {
            return write_args(
                out,
                b'K',
                &[
                    ("increment_milli", increment_milli.into(), 1, ARG_MAX),
                    ("wheelbase_milli", wheelbase_milli.into(), 1, ARG_MAX),
                ],
            );
        }
        Command::FlowCalibration {
            left_px_per_mm_milli,
            right_px_per_mm_milli,
            distance_um,
        } => {
            return write_args(
                out,
                b'k',
                &[
                    (
                        "left_px_per_mm_milli",
                        left_px_per_mm_milli.into(),
                        1,
                        ARG_MAX,
                    ),
                    (
                        "right_px_per_mm_milli",
                        right_px_per_mm_milli.into(),
                        1,
                        ARG_MAX,
                    ),
                    ("distance_um", distance_um.into(), 1, ARG_MAX),
                ],
            );
        }
    };
    write_args(out, key, args)
}

fn write_args(
    out: &mut Vec<u8>,
    key: u8,
    args: &[(&'static str, i64, i64, i64)],
) -> Result<(), EncodeError> {
    for &(field, value, min, max) in args {
        check(field, value, min, max)?;
    }
    out.push(key);
    for &(_, value, _, _) in args {
        use core::fmt::Write as _;
        let _ = write!(Sink(out), "{value};");
    }
    Ok(())
}

/// Which of the firmware's input loops is reading the bytes.
///
/// ```
/// use evobot_proto::legacy::{CommandDecoder, Mode};
/// let mut dec = CommandDecoder::new();
/// assert_eq!(dec.mode(), Mode::Shell);
/// dec.feed(b"&");
/// assert_eq!(dec.mode(), Mode::Machine);
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Mode {
    /// The tinysh boot shell (`bt_shell_run`): only `&` (enter machine mode)
    /// and `#` (enter the Python mode) matter here; other bytes are shell
    /// input, not modelled.
    #[default]
    Shell,
    /// Machine ("ROS") mode (`ros_shell_connection`): single-character
    /// commands until `$`.
    Machine,
    /// The unfinished Python interface (`python_shell_connection`), entered
    /// by `#` in the shell: not modelled; its bytes are skipped until `$`.
    Python,
}

/// A command whose arguments are being read.
#[derive(Debug, Clone, Copy)]
struct Pending {
    key: u8,
    arity: usize,
    args: [i32; 3],
    /// Index of the argument being read.
    index: usize,
    /// Bytes of the current argument so far.
    len: usize,
    /// Its value so far (Horner form of `ros_get_cmd`'s sum), mod 2^32.
    accum: i32,
    negative: bool,
    /// Some argument ran past [`MAX_ARG_BYTES`].
    too_long: bool,
    /// Bytes of the command so far, key included.
    bytes: usize,
}

/// Reads the server -> robot byte stream the way the firmware does, for a
/// virtual robot.
///
/// Commands are ASCII without CRC. The firmware dispatches on single
/// characters (`bt_shell_run` in the boot shell, `ros_shell_connection` in
/// machine mode) and reads numeric arguments with `ros_get_cmd`:
///
/// - An argument is every byte up to a terminator: `,`, `;`, CR (13) or `x`.
///   Line feed is *not* a terminator.
/// - Its value is `sum (c_i - '0') * 10^(n - 1 - i)` over its `n` bytes,
///   where `-` counts as a zero digit and makes the whole value negative
///   wherever it appears (`"5-"` is -50), and any other byte contributes its
///   code minus 48 (`"1.5"` is 100 - 20 + 5 = 85). Arithmetic is the
///   firmware's 32-bit `int`, which wraps.
/// - `q_pow10` only knows 10^0..10^7 and the argument buffer is `char C[10]`,
///   so more than 8 bytes before the terminator is undefined behaviour on the
///   robot. This decoder bounds arguments at 8 bytes and rejects the
///   command ([`Length`](RejectReason::Length)) after reading all of its
///   arguments.
/// - If no byte arrives for about one second (1000 `Thread::yield` polls),
///   `ros_get_cmd` gives up and returns 0 *for that argument*; the command
///   still runs, its remaining arguments each get their own wait.
///   [`timeout`](Self::timeout) plays that part.
///
/// Feed bytes in any pieces with [`feed`](Self::feed), take commands with
/// [`poll`](Self::poll). Commands the firmware would not act on are counted
/// in [`rejects`](Self::rejects) and not returned:
///
/// - [`Framing`](RejectReason::Framing), one per byte: a byte in machine
///   mode that is no command key (the firmware's `default:` case, which
///   ignores it; `q`, `LOCATION`, has an empty case and counts here too).
/// - [`Length`](RejectReason::Length): a command with an argument longer
///   than [`MAX_ARG_BYTES`] (undefined behaviour on the robot).
/// - [`Parse`](RejectReason::Parse): `M` with a scale outside 1..=100, `K`
///   or `k` with a value <= 0, which the firmware silently ignores.
///
/// A `w` stop timer <= 0 becomes 0 (the firmware starts its timer only for
/// `ms > 0`). Bytes read by the shell and Python modes are counted by
/// [`shell_bytes`](Self::shell_bytes). The decoder holds a fixed amount of
/// state besides the queue of decoded commands.
///
/// ```
/// use evobot_proto::legacy::CommandDecoder;
/// use evobot_proto::message::Command;
/// let mut dec = CommandDecoder::new();
/// dec.feed(b"&w100;-10");
/// dec.feed(b"0;0;A");
/// assert_eq!(dec.poll(), Some(Command::EnterMachineMode));
/// assert_eq!(
///     dec.poll(),
///     Some(Command::SetWheelSpeeds { left_mm_s: 100, right_mm_s: -100, stop_after_ms: 0 })
/// );
/// assert_eq!(dec.poll(), Some(Command::RequestSensors));
/// assert_eq!(dec.poll(), None);
/// ```
#[derive(Debug, Clone, Default)]
pub struct CommandDecoder {
    mode: Mode,
    pending: Option<Pending>,
    ready: VecDeque<Command>,
    rejects: RejectCounts,
    shell_bytes: u64,
}

impl CommandDecoder {
    /// A decoder in the boot shell, where the firmware starts.
    ///
    /// ```
    /// use evobot_proto::legacy::{CommandDecoder, Mode};
    /// assert_eq!(CommandDecoder::new().mode(), Mode::Shell);
    /// ```
    pub fn new() -> Self {
        Self::default()
    }

    /// A decoder starting in `mode` (for example [`Mode::Machine`] for a
    /// robot already in machine mode).
    ///
    /// ```
    /// use evobot_proto::legacy::{CommandDecoder, Mode};
    /// use evobot_proto::message::Command;
    /// let mut dec = CommandDecoder::with_mode(Mode::Machine);
    /// dec.feed(b"s");
    /// assert_eq!(dec.poll(), Some(Command::Stop));
    /// ```
    pub fn with_mode(mode: Mode) -> Self {
        Self {
            mode,
            ..Self::default()
        }
    }

    /// The input loop the next byte goes to.
    ///
    /// ```
    /// use evobot_proto::legacy::{CommandDecoder, Mode};
    /// let mut dec = CommandDecoder::with_mode(Mode::Machine);
    /// dec.feed(b"$");
    /// assert_eq!(dec.mode(), Mode::Shell);
    /// ```
    pub fn mode(&self) -> Mode {
        self.mode
    }

    /// Whether a command is waiting for (the rest of) an argument, the state
    /// in which the firmware's one-second timeout applies.
    ///
    /// ```
    /// use evobot_proto::legacy::{CommandDecoder, Mode};
    /// let mut dec = CommandDecoder::with_mode(Mode::Machine);
    /// dec.feed(b"M5");
    /// assert!(dec.awaiting_argument());
    /// ```
    pub fn awaiting_argument(&self) -> bool {
        self.pending.is_some()
    }

    /// Take in bytes received from the server.
    ///
    /// ```
    /// use evobot_proto::legacy::{CommandDecoder, Mode};
    /// use evobot_proto::message::Command;
    /// let mut dec = CommandDecoder::with_mode(Mode::Machine);
    /// dec.feed(b"M50,5-x"); // `,` and `x` terminate too; "5-" reads as -50
    /// assert_eq!(dec.poll(), None); // -50 is not a scale: ignored
    /// assert_eq!(dec.rejects().parse, 1);
    /// ```
    pub fn feed(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.step(b);
        }
    }

    /// The firmware's `ros_get_cmd` timed out on the argument being read: it
    /// returns 0 for it, discarding its partial digits, and the command goes
    /// on with its next argument (which the firmware again waits up to a
    /// second for) or runs if that was the last one. Call this after each
    /// second of silence while [`awaiting_argument`](Self::awaiting_argument);
    /// it does nothing otherwise.
    ///
    /// ```
    /// use evobot_proto::legacy::{CommandDecoder, Mode};
    /// use evobot_proto::message::Command;
    /// let mut dec = CommandDecoder::with_mode(Mode::Machine);
    /// dec.feed(b"w100;5");
    /// dec.timeout(); // right = 0 ("5" is lost)
    /// dec.timeout(); // ms = 0
    /// assert_eq!(
    ///     dec.poll(),
    ///     Some(Command::SetWheelSpeeds { left_mm_s: 100, right_mm_s: 0, stop_after_ms: 0 })
    /// );
    /// ```
    pub fn timeout(&mut self) {
        if let Some(p) = &mut self.pending {
            p.accum = 0;
            p.negative = false;
            self.end_argument();
        }
    }

    /// The next decoded command, oldest first.
    ///
    /// ```
    /// use evobot_proto::legacy::CommandDecoder;
    /// assert_eq!(CommandDecoder::new().poll(), None);
    /// ```
    pub fn poll(&mut self) -> Option<Command> {
        self.ready.pop_front()
    }

    /// Rejected commands and bytes so far, by reason.
    ///
    /// ```
    /// use evobot_proto::legacy::{CommandDecoder, Mode};
    /// let mut dec = CommandDecoder::with_mode(Mode::Machine);
    /// dec.feed(b"\n");
    /// assert_eq!(dec.rejects().framing, 1);
    /// ```
    pub fn rejects(&self) -> &RejectCounts {
        &self.rejects
    }

    /// Bytes consumed by the boot shell or the Python mode, which this
    /// decoder does not interpret.
    ///
    /// ```
    /// use evobot_proto::legacy::CommandDecoder;
    /// let mut dec = CommandDecoder::new();
    /// dec.feed(b"help\r");
    /// assert_eq!(dec.shell_bytes(), 5);
    /// ```
    pub fn shell_bytes(&self) -> u64 {
        self.shell_bytes
    }

    fn step(&mut self, b: u8) {
        match self.mode {
            // `bt_shell_run`: `&` and `#` are caught before tinysh sees them.
            Mode::Shell => match b {
                b'&' => {
                    self.mode = Mode::Machine;
                    self.ready.push_back(Command::EnterMachineMode);
                }
                b'#' => {
                    self.mode = Mode::Python;
                    self.shell_bytes += 1;
                }
                _ => self.shell_bytes += 1,
            },
            Mode::Python => {
                self.shell_bytes += 1;
                if b == b'$' {
                    self.mode = Mode::Shell;
                }
            }
            Mode::Machine => {
                if self.pending.is_some() {
                    self.argument_byte(b);
                } else {
                    self.key(b);
                }
            }
        }
    }

    /// `ros_shell_connection`'s `switch (c)`.
    fn key(&mut self, b: u8) {
        let cmd = match b {
            b'?' => Command::Connect,
            b'A' => Command::RequestSensors,
            b'c' => Command::ReadCurrent,
            b'i' => Command::ReadImu,
            b'Y' => Command::ReadYaw,
            b'O' => Command::ReadFlow,
            b'I' => Command::ReadIr,
            b's' => Command::Stop,
            b'j' => Command::CalibrateLine,
            b'U' => Command::CalibrateImu,
            b'u' => Command::CalibrateFlow,
            b'$' => {
                self.mode = Mode::Shell;
                Command::LeaveMachineMode
            }
            b'w' | b'k' => return self.start(b, 3),
            b'M' | b'K' => return self.start(b, 2),
            _ => {
                self.rejects.record(RejectReason::Framing, 1);
                return;
            }
        };
        self.ready.push_back(cmd);
    }

    fn start(&mut self, key: u8, arity: usize) {
        self.pending = Some(Pending {
            key,
            arity,
            args: [0; 3],
            index: 0,
            len: 0,
            accum: 0,
            negative: false,
            too_long: false,
            bytes: 1,
        });
    }

    /// One byte of `ros_get_cmd`'s loop.
    fn argument_byte(&mut self, b: u8) {
        let Some(p) = &mut self.pending else {
            return;
        };
        p.bytes += 1;
        if matches!(b, b',' | b'\r' | b';' | b'x') {
            self.end_argument();
            return;
        }
        p.len += 1;
        if p.len > MAX_ARG_BYTES {
            p.too_long = true;
            return;
        }
        // `accum += (C[i] - 48) * q_pow10(n - i - 2)`, with `-` skipped (a
        // zero digit) and setting the sign; `char` is unsigned on ARM.
        let digit = if b == b'-' {
            p.negative = true;
            0
        } else {
            i32::from(b) - 48
        };
        p.accum = p.accum.wrapping_mul(10).wrapping_add(digit);
    }

    /// The current argument is complete with the value accumulated so far.
    fn end_argument(&mut self) {
        let Some(p) = &mut self.pending else {
            return;
        };
        p.args[p.index] = if p.negative {
            p.accum.wrapping_neg()
        } else {
            p.accum
        };
        p.index += 1;
        p.len = 0;
        p.accum = 0;
        p.negative = false;
        if p.index == p.arity {
            let done = *p;
            self.pending = None;
            self.finish(done);
        }
    }

    /// The firmware's action on a command with all its arguments.
    fn finish(&mut self, p: Pending) {
        if p.too_long {
            self.rejects.record(RejectReason::Length, p.bytes);
            return;
        }
        let [a, b, c] = p.args;
        let cmd = match p.key {
            b'w' => Some(Command::SetWheelSpeeds {
                left_mm_s: a,
                right_mm_s: b,
                // `moveMotors` starts the stop timer only when `ms > 0`.
                stop_after_ms: c.max(0).unsigned_abs(),
            }),
            b'M' => {
                ((1..=100).contains(&a) && (1..=100).contains(&b)).then_some(Command::MotorScale {
                    left_pct: a,
                    right_pct: b,
                })
            }
            b'K' => (a > 0 && b > 0).then_some(Command::EncoderCalibration {
                increment_milli: a,
                wheelbase_milli: b,
            }),
            _ => (a > 0 && b > 0 && c > 0).then_some(Command::FlowCalibration {
                left_px_per_mm_milli: a,
                right_px_per_mm_milli: b,
                distance_um: c,
            }),
        };
        match cmd {
            Some(cmd) => self.ready.push_back(cmd),
            None => self.rejects.record(RejectReason::Parse, p.bytes),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn machine(bytes: &[u8]) -> (Vec<Command>, RejectCounts) {
        let mut dec = CommandDecoder::with_mode(Mode::Machine);
        dec.feed(bytes);
        (std::iter::from_fn(|| dec.poll()).collect(), *dec.rejects())
    }

    fn wheels(l: i32, r: i32, ms: u32) -> Command {
        Command::SetWheelSpeeds {
            left_mm_s: l,
            right_mm_s: r,
            stop_after_ms: ms,
        }
    }

    #[test]
    fn ros_get_cmd_arithmetic() {
        assert_eq!(machine(b"w-5;5-;1.5;").0, [wheels(-5, -50, 85)]);
        assert_eq!(machine(b"w;;;").0, [wheels(0, 0, 0)]);
        assert_eq!(machine(b"w1\r2x3,").0, [wheels(1, 2, 3)]);
        // LF is not a terminator: it is a digit worth 10 - 48 = -38.
        assert_eq!(machine(b"w1\n;0;0;").0, [wheels(-28, 0, 0)]);
        assert_eq!(machine(b"w0;0;-500;").0, [wheels(0, 0, 0)]);
        assert_eq!(
            machine(b"w99999999;-9999999;0;").0,
            [wheels(99_999_999, -9_999_999, 0)]
        );
    }

    #[test]
    fn overlong_argument_is_a_length_reject() {
        let (cmds, rej) = machine(b"w123456789;1;1;A");
        assert_eq!(cmds, [Command::RequestSensors]);
        assert_eq!(rej.length, 1);
        assert_eq!(rej.bytes_discarded, 15);
    }

    #[test]
    fn ignored_values_and_keys() {
        let (cmds, rej) = machine(b"M0;50;M50;101;K1;0;k1;1;0;qL&\nM100;1;");
        assert_eq!(
            cmds,
            [Command::MotorScale {
                left_pct: 100,
                right_pct: 1
            }]
        );
        assert_eq!(rej.parse, 4);
        assert_eq!(rej.framing, 4);
    }

    #[test]
    fn modes() {
        let mut dec = CommandDecoder::new();
        dec.feed(b"A?#&A$&A$?");
        let cmds: Vec<_> = std::iter::from_fn(|| dec.poll()).collect();
        assert_eq!(
            cmds,
            [
                Command::EnterMachineMode,
                Command::RequestSensors,
                Command::LeaveMachineMode
            ]
        );
        assert_eq!(dec.mode(), Mode::Shell);
        assert_eq!(dec.shell_bytes(), 7);
    }

    #[test]
    fn encode_rejects_what_the_firmware_cannot_read() {
        let mut out = Vec::new();
        let bad = [
            wheels(100_000_000, 0, 0),
            wheels(0, -10_000_000, 0),
            wheels(0, 0, 100_000_000),
            Command::MotorScale {
                left_pct: 0,
                right_pct: 50,
            },
            Command::EncoderCalibration {
                increment_milli: 1,
                wheelbase_milli: -1,
            },
            Command::FlowCalibration {
                left_px_per_mm_milli: 1,
                right_px_per_mm_milli: 1,
                distance_um: 0,
            },
        ];
        for cmd in bad {
            assert!(matches!(
                encode_command(&cmd, &mut out),
                Err(EncodeError::OutOfRange { .. })
            ));
            assert!(out.is_empty());
        }
    }
}
