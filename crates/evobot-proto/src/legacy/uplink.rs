//! Robot -> server payloads: the sensor packet and the reply lines.
//!
//! Writers follow the firmware's `sprintf` formats in `print_all` and
//! `ros_shell_connection` (bt_shell/machine_interface/ros_machine_interface.h)
//! and in `bt_shell_run` (the `&\n\r` answer); readers accept exactly what
//! those formats produce.
//!
//! A CRC-good payload is classified by its body (the payload without `\n\r`):
//! a body that parses as one of the firmware's messages is that message; a
//! body that starts like one (a reserved prefix, see [`looks_typed`]) but does
//! not parse is a [`Parse`](crate::reject::RejectReason::Parse) reject; any
//! other non-empty UTF-8 body without NUL is a [`Reply::Text`]. An empty or
//! non-UTF-8 body, or one with a NUL byte (a C string cannot hold one), is a
//! `Parse` reject.

use super::error::EncodeError;
use super::frame::{MAX_FIRMWARE_PAYLOAD, PAYLOAD_END, push_trailer};
use super::text::{parse_fixed, parse_int, parse_u64, put_fixed, put_int};
use crate::legacy::crc::crc16;
use crate::message::{Reply, SensorPacket, Uplink};

/// Append `msg` as one frame, byte for byte what the firmware sends: the
/// payload text (ending `\n\r`), four CRC nibble bytes and `\r\n`.
///
/// Floats are printed as C's `%.Nf` prints them: the exact binary value
/// rounded to N decimals, ties to even (Rust's `{:.N}` agrees with glibc on
/// this, `-0.0` included); the firmware's `%3.3f` is `%.3f`, as a width
/// smaller than the output pads nothing. The formats are listed on
/// [`SensorPacket`] and [`Reply`].
///
/// Fails, leaving `out` unchanged, on a non-finite float, a payload longer
/// than [`MAX_FIRMWARE_PAYLOAD`], or a [`Reply::Text`] that would not decode
/// as the same text.
///
/// ```
/// use evobot_proto::legacy::encode_uplink;
/// use evobot_proto::message::{Reply, Uplink};
/// let mut out = Vec::new();
/// encode_uplink(&Uplink::Reply(Reply::MotorScale { left_pct: 50, right_pct: 50 }), &mut out)?;
/// assert_eq!(&out[..10], b"M;50;50;\n\r");
/// assert_eq!(&out[10..], &[0x02, 0x0B, 0x0F, 0x06, b'\r', b'\n']); // CRC 0x2BF6
/// # Ok::<(), evobot_proto::legacy::EncodeError>(())
/// ```
pub fn encode_uplink(msg: &Uplink, out: &mut Vec<u8>) -> Result<(), EncodeError> {
    let start = out.len();
    let written = write_payload(msg, out).and_then(|()| {
        let len = out.len() - start;
        if len > MAX_FIRMWARE_PAYLOAD {
            Err(EncodeError::TooLong {
                len,
                max: MAX_FIRMWARE_PAYLOAD,
            })
        } else {
            Ok(())
        }
    });
    match written {
        Ok(()) => {
            let crc = crc16(&out[start..]);
            push_trailer(crc, out);
            Ok(())
        }
        Err(e) => {
            out.truncate(start);
            Err(e)
        }
    }
}

/// Append the payload of `msg` (text and `\n\r`, no CRC).
fn write_payload(msg: &Uplink, out: &mut Vec<u8>) -> Result<(), EncodeError> {
    match msg {
        Uplink::Sensor(p) => write_sensor(p, out)?,
        Uplink::Reply(r) => write_reply(r, out)?,
    }
    out.extend_from_slice(&PAYLOAD_END);
    Ok(())
}

/// `print_all`: `&;%.0f;%.3f;%.3f;%.0f;%.0f;%.0f;%.1f;%.1f;%.1f;%.1f;%.1f;%.1f;%d;%d;%d;%d;`.
fn write_sensor(p: &SensorPacket, out: &mut Vec<u8>) -> Result<(), EncodeError> {
    out.extend_from_slice(b"&;");
    put_int(out, p.time_ms);
    put_fixed(out, "current_ma", p.current_ma, 3)?;
    put_fixed(out, "voltage_v", p.voltage_v, 3)?;
    for ir in p.ir_mm {
        put_int(out, ir); // `%.0f` of an integral float prints like `%d`.
    }
    put_fixed(out, "imu_disp_x", p.imu_disp[0], 1)?;
    put_fixed(out, "imu_disp_y", p.imu_disp[1], 1)?;
    put_fixed(out, "yaw_deg", p.yaw_deg, 1)?;
    put_fixed(out, "flow_x_mm", p.flow_mm[0], 1)?;
    put_fixed(out, "flow_y_mm", p.flow_mm[1], 1)?;
    put_fixed(out, "flow_yaw_deg", p.flow_yaw_deg, 1)?;
    for v in p.encoder.into_iter().chain(p.motor) {
        put_int(out, v);
    }
    Ok(())
}

/// The reply lines of `ros_shell_connection` and `bt_shell_run`.
fn write_reply(r: &Reply, out: &mut Vec<u8>) -> Result<(), EncodeError> {
    match r {
        Reply::MachineMode => out.push(b'&'),
        Reply::EndConnection => out.extend_from_slice(b"End Connection"),
        Reply::Connection => out.extend_from_slice(b"EBOTDEMO"),
        // `L=%d;R=%d;t=%d`: the only reply without a closing `;`.
        Reply::Motor {
            left_mm_s,
            right_mm_s,
            stop_after_ms,
        } => {
            out.extend_from_slice(b"L=");
            put_int(out, left_mm_s);
            out.extend_from_slice(b"R=");
            put_int(out, right_mm_s);
            out.extend_from_slice(b"t=");
            put_int(out, stop_after_ms);
            out.pop(); // drop the `;` put_int added
        }
        Reply::MotorScale {
            left_pct,
            right_pct,
        } => {
            out.extend_from_slice(b"M;");
            put_int(out, left_pct);
            put_int(out, right_pct);
        }
        Reply::EncoderCalibration {
            increment_milli,
            wheelbase_milli,
        } => {
            out.extend_from_slice(b"K;");
            put_int(out, increment_milli);
            put_int(out, wheelbase_milli);
        }
        Reply::FlowCalibration {
            left_px_per_mm_milli,
            right_px_per_mm_milli,
            distance_um,
        } => {
            out.extend_from_slice(b"k;");
            put_int(out, left_px_per_mm_milli);
            put_int(out, right_px_per_mm_milli);
            put_int(out, distance_um);
        }
        Reply::Imu { acc, ypr } => {
            out.extend_from_slice(b"i;");
            const NAMES: [&str; 6] = ["acc_x", "acc_y", "acc_z", "yaw", "pitch", "roll"];
            for (name, v) in NAMES.into_iter().zip(acc.iter().chain(ypr)) {
                put_fixed(out, name, *v, 3)?;
            }
        }
        Reply::Yaw(deg) => {
            out.extend_from_slice(b"y;");
            put_fixed(out, "yaw", *deg, 3)?;
        }
        Reply::Flow(d) => {
            out.extend_from_slice(b"O;");
            const NAMES: [&str; 4] = [
                "flow_dx_left",
                "flow_dy_left",
                "flow_dx_right",
                "flow_dy_right",
            ];
            for (name, v) in NAMES.into_iter().zip(d) {
                put_fixed(out, name, *v, 3)?;
            }
        }
        Reply::Ir(mm) => {
            for v in mm {
                put_int(out, v);
            }
        }
        Reply::Current(ma) => {
            out.push(b'I');
            put_fixed(out, "current", *ma, 3)?;
        }
        Reply::Text(text) => {
            check_text(text)?;
            out.extend_from_slice(text.as_bytes());
        }
    }
    Ok(())
}

/// A text reply is sendable when the decoder will give it back unchanged.
fn check_text(text: &str) -> Result<(), EncodeError> {
    let reason = if text.is_empty() {
        "it is empty"
    } else if text.contains('\n') {
        "it contains a line feed, the payload delimiter"
    } else if text.contains('\0') {
        "it contains NUL, which ends a C string"
    } else if !matches!(
        parse_body(text.as_bytes()),
        Some(Uplink::Reply(Reply::Text(_)))
    ) {
        "it reads as, or starts like, one of the firmware's typed messages"
    } else {
        return Ok(());
    };
    Err(EncodeError::AmbiguousText {
        text: text.to_owned(),
        reason,
    })
}

/// Whether a body starts like one of the firmware's typed messages, so that a
/// failure to parse it is a `Parse` reject rather than a text line.
///
/// Reserved: `&...` (sensor packet, machine mode), `L=`, `M;`, `K;`, `k;`,
/// `i;`, `y;`, `O;`, `I` + digit or `-` (current), digit or `-` (IR), and the
/// exact lines `EBOTDEMO` and `End Connection`.
pub(crate) fn looks_typed(body: &[u8]) -> bool {
    match body {
        [b'&', ..] | [b'-' | b'0'..=b'9', ..] | [b'I', b'-' | b'0'..=b'9', ..] => true,
        [a, b, ..]
            if matches!(
                (a, b),
                (b'L', b'=') | (b'M' | b'K' | b'k' | b'i' | b'y' | b'O', b';')
            ) =>
        {
            true
        }
        _ => body == b"EBOTDEMO" || body == b"End Connection",
    }
}

/// Classify a CRC-good body (payload without its `\n\r`): `None` means a
/// `Parse` reject.
pub(crate) fn parse_body(body: &[u8]) -> Option<Uplink> {
    if let Some(msg) = parse_typed(body) {
        return Some(msg);
    }
    if body.is_empty() || body.contains(&0) || looks_typed(body) {
        return None;
    }
    let text = core::str::from_utf8(body).ok()?;
    Some(Uplink::Reply(Reply::Text(text.to_owned())))
}

/// Split `s` into exactly `N` fields each closed by `;`, with nothing after.
fn fields<const N: usize>(s: &[u8]) -> Option<[&[u8]; N]> {
    let mut out = [&s[..0]; N];
    let mut rest = s;
    for slot in &mut out {
        let end = rest.iter().position(|&b| b == b';')?;
        *slot = &rest[..end];
        rest = &rest[end + 1..];
    }
    rest.is_empty().then_some(out)
}

fn fixed_all<const N: usize>(f: [&[u8]; N], decimals: usize) -> Option<[f64; N]> {
    let mut out = [0.0; N];
    for (o, s) in out.iter_mut().zip(f) {
        *o = parse_fixed(s, decimals)?;
    }
    Some(out)
}

fn int_all<const N: usize>(f: [&[u8]; N]) -> Option<[i32; N]> {
    let mut out = [0; N];
    for (o, s) in out.iter_mut().zip(f) {
        *o = parse_int(s)?;
    }
    Some(out)
}

fn parse_sensor(rest: &[u8]) -> Option<SensorPacket> {
    let f = fields::<16>(rest)?;
    let ints = int_all([f[3], f[4], f[5], f[12], f[13], f[14], f[15]])?;
    let cv = fixed_all([f[1], f[2]], 3)?;
    let tenths = fixed_all([f[6], f[7], f[8], f[9], f[10], f[11]], 1)?;
    Some(SensorPacket {
        time_ms: parse_u64(f[0])?,
        current_ma: cv[0],
        voltage_v: cv[1],
        ir_mm: [ints[0], ints[1], ints[2]],
        imu_disp: [tenths[0], tenths[1]],
        yaw_deg: tenths[2],
        flow_mm: [tenths[3], tenths[4]],
        flow_yaw_deg: tenths[5],
        encoder: [ints[3], ints[4]],
        motor: [ints[5], ints[6]],
    })
}

/// `L=%d;R=%d;t=%d`.
fn parse_motor(body: &[u8]) -> Option<Reply> {
    let rest = body.strip_prefix(b"L=")?;
    let semi = rest.iter().position(|&b| b == b';')?;
    let left = parse_int(&rest[..semi])?;
    let rest = rest[semi + 1..].strip_prefix(b"R=")?;
    let semi = rest.iter().position(|&b| b == b';')?;
    let right = parse_int(&rest[..semi])?;
    let t = parse_int(rest[semi + 1..].strip_prefix(b"t=")?)?;
    Some(Reply::Motor {
        left_mm_s: left,
        right_mm_s: right,
        stop_after_ms: t,
    })
}

fn parse_typed(body: &[u8]) -> Option<Uplink> {
    let reply = match body {
        b"&" => Reply::MachineMode,
        b"End Connection" => Reply::EndConnection,
        b"EBOTDEMO" => Reply::Connection,
        [b'&', b';', rest @ ..] => return parse_sensor(rest).map(Uplink::Sensor),
        [b'L', b'=', ..] => parse_motor(body)?,
        [b'M', b';', rest @ ..] => {
            let [l, r] = int_all(fields::<2>(rest)?)?;
            Reply::MotorScale {
                left_pct: l,
                right_pct: r,
            }
        }
        [b'K', b';', rest @ ..] => {
            let [a, b] = int_all(fields::<2>(rest)?)?;
            Reply::EncoderCalibration {
                increment_milli: a,
                wheelbase_milli: b,
            }
        }
        [b'k', b';', rest @ ..] => {
            let [a, b, c] = int_all(fields::<3>(rest)?)?;
            Reply::FlowCalibration {
                left_px_per_mm_milli: a,
                right_px_per_mm_milli: b,
                distance_um: c,
            }
        }
        [b'i', b';', rest @ ..] => {
            let v = fixed_all(fields::<6>(rest)?, 3)?;
            Reply::Imu {
                acc: [v[0], v[1], v[2]],
                ypr: [v[3], v[4], v[5]],
            }
        }
        [b'y', b';', rest @ ..] => Reply::Yaw(fixed_all(fields::<1>(rest)?, 3)?[0]),
        [b'O', b';', rest @ ..] => Reply::Flow(fixed_all(fields::<4>(rest)?, 3)?),
        [b'I', rest @ ..] => Reply::Current(fixed_all(fields::<1>(rest)?, 3)?[0]),
        [b'-' | b'0'..=b'9', ..] => Reply::Ir(int_all(fields::<5>(body)?)?),
        _ => return None,
    };
    Some(Uplink::Reply(reply))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn payload(msg: &Uplink) -> Vec<u8> {
        let mut out = Vec::new();
        encode_uplink(msg, &mut out).unwrap();
        out.truncate(out.len() - 6);
        out
    }

    #[test]
    fn reply_formats() {
        let cases: Vec<(Reply, &[u8])> = vec![
            (Reply::MachineMode, b"&\n\r"),
            (Reply::EndConnection, b"End Connection\n\r"),
            (Reply::Connection, b"EBOTDEMO\n\r"),
            (
                Reply::Motor {
                    left_mm_s: 100,
                    right_mm_s: -100,
                    stop_after_ms: 500,
                },
                b"L=100;R=-100;t=500\n\r",
            ),
            (
                Reply::EncoderCalibration {
                    increment_milli: 94,
                    wheelbase_milli: 98000,
                },
                b"K;94;98000;\n\r",
            ),
            (
                Reply::FlowCalibration {
                    left_px_per_mm_milli: 1,
                    right_px_per_mm_milli: 2,
                    distance_um: 3,
                },
                b"k;1;2;3;\n\r",
            ),
            (
                Reply::Imu {
                    acc: [0.1, -9.81, 0.0],
                    ypr: [1.23456, -0.0004, 1.0],
                },
                b"i;0.100;-9.810;0.000;1.235;-0.000;1.000;\n\r",
            ),
            (Reply::Yaw(-179.9996), b"y;-180.000;\n\r"),
            (
                Reply::Flow([0.5, -0.25, 1e-9, 12.0]),
                b"O;0.500;-0.250;0.000;12.000;\n\r",
            ),
            (Reply::Ir([-1, 270, 708, -1, -1]), b"-1;270;708;-1;-1;\n\r"),
            (Reply::Current(123.4567), b"I123.457;\n\r"),
            (Reply::Text("hello".into()), b"hello\n\r"),
        ];
        for (reply, text) in cases {
            let msg = Uplink::Reply(reply);
            assert_eq!(payload(&msg), text, "{msg:?}");
            let body = &text[..text.len() - 2];
            let back = parse_body(body).unwrap();
            if !matches!(
                msg,
                Uplink::Reply(
                    Reply::Imu { .. } | Reply::Yaw(_) | Reply::Flow(_) | Reply::Current(_)
                )
            ) {
                assert_eq!(back, msg);
            }
        }
    }

    #[test]
    fn reserved_prefixes_are_parse_rejects() {
        for body in [
            &b"&;1;2;"[..],
            b"&x",
            b"L=1;R=2",
            b"M;1;",
            b"K;a;b;",
            b"k;1;2;",
            b"i;1;",
            b"y;1.0;",
            b"O;1.000;",
            b"I1.0;",
            b"12;13;",
            b"-",
            b"",
            b"\xFF\xFE",
        ] {
            assert_eq!(
                parse_body(body),
                None,
                "{:?}",
                String::from_utf8_lossy(body)
            );
        }
        assert_eq!(
            parse_body(b"BT shell initialized\r"),
            Some(Uplink::Reply(Reply::Text("BT shell initialized\r".into())))
        );
        assert_eq!(
            parse_body(b"Inside"),
            Some(Uplink::Reply(Reply::Text("Inside".into())))
        );
    }

    #[test]
    fn text_that_would_not_round_trip_is_refused() {
        for t in [
            "", "a\nb", "a\0b", "EBOTDEMO", "&", "&;x", "12", "I-3", "M;1;2;",
        ] {
            let mut out = vec![1, 2];
            let err = encode_uplink(&Uplink::Reply(Reply::Text(t.into())), &mut out).unwrap_err();
            assert!(matches!(err, EncodeError::AmbiguousText { .. }), "{t:?}");
            assert_eq!(out, [1, 2]);
        }
    }

    #[test]
    fn too_long_is_refused() {
        let p = SensorPacket {
            current_ma: 1e300,
            voltage_v: 1e300,
            ..SensorPacket::default()
        };
        let mut out = Vec::new();
        let err = encode_uplink(&Uplink::Sensor(p), &mut out).unwrap_err();
        assert!(matches!(err, EncodeError::TooLong { max: 511, .. }));
        assert!(out.is_empty());
    }
}
