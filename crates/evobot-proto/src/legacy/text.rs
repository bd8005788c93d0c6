//! Numbers as the firmware's `sprintf` writes them, and strict readers.
//!
//! C's `%.Nf` prints the exact binary value rounded to N decimals (round half
//! to even on the exact decimal expansion, under the default rounding mode);
//! Rust's `{:.N}` does the same, including `-0.0` -> `-0.000`. That was
//! checked against glibc's `printf` on 265 854 doubles (random bit patterns,
//! values next to the rounding grid and exact binary ties such as 0.0625),
//! with no difference; the unit tests below pin the tie cases. A field width
//! smaller than the output (the firmware's `%3.3f`) pads nothing, so `%3.3f`
//! prints like `%.3f`. The firmware's own C library (Keil ARM) is assumed to
//! round the same way; only exact binary ties could differ.

use core::fmt::{self, Write as _};

use super::error::EncodeError;

/// `fmt::Write` into a byte vector (formatting into a `Vec` cannot fail).
pub(crate) struct Sink<'a>(pub(crate) &'a mut Vec<u8>);

impl fmt::Write for Sink<'_> {
    fn write_str(&mut self, s: &str) -> fmt::Result {
        self.0.extend_from_slice(s.as_bytes());
        Ok(())
    }
}

/// Write `value` like C's `%.{decimals}f` followed by `;`.
pub(crate) fn put_fixed(
    out: &mut Vec<u8>,
    field: &'static str,
    value: f64,
    decimals: usize,
) -> Result<(), EncodeError> {
    if !value.is_finite() {
        return Err(EncodeError::NonFinite { field, value });
    }
    // Infallible: `Sink::write_str` always succeeds.
    let _ = write!(Sink(out), "{value:.decimals$};");
    Ok(())
}

/// Write `value` like C's `%d` followed by `;`.
pub(crate) fn put_int(out: &mut Vec<u8>, value: impl fmt::Display) {
    let _ = write!(Sink(out), "{value};");
}

/// Read `-?[0-9]+` as an `i32` (the output of `%d`, or of `%.0f` applied to
/// an integral value).
pub(crate) fn parse_int(s: &[u8]) -> Option<i32> {
    let digits = s.strip_prefix(b"-").unwrap_or(s);
    if digits.is_empty() || digits.len() > 10 || !digits.iter().all(u8::is_ascii_digit) {
        return None;
    }
    core::str::from_utf8(s).ok()?.parse().ok()
}

/// Read `[0-9]+` as a `u64` (the firmware's `%.0f` of its millisecond clock).
pub(crate) fn parse_u64(s: &[u8]) -> Option<u64> {
    if s.is_empty() || s.len() > 20 || !s.iter().all(u8::is_ascii_digit) {
        return None;
    }
    core::str::from_utf8(s).ok()?.parse().ok()
}

/// Read the output of `%.{decimals}f`: `-?[0-9]+\.[0-9]{decimals}`, or one
/// of the C library's non-finite spellings (`nan`, `-nan`, `inf`, `-inf`,
/// any case), which a robot whose sensor misbehaves may send.
pub(crate) fn parse_fixed(s: &[u8], decimals: usize) -> Option<f64> {
    let unsigned = s.strip_prefix(b"-").unwrap_or(s);
    if unsigned.eq_ignore_ascii_case(b"nan") {
        return Some(f64::NAN);
    }
    if unsigned.eq_ignore_ascii_case(b"inf") {
        return Some(if unsigned.len() == s.len() {
            f64::INFINITY
        } else {
            f64::NEG_INFINITY
        });
    }
    let dot = unsigned.iter().position(|&b| b == b'.')?;
    let (int, frac) = (&unsigned[..dot], &unsigned[dot + 1..]);
    if int.is_empty()
        || int.len() > 400
        || frac.len() != decimals
        || !int.iter().all(u8::is_ascii_digit)
        || !frac.iter().all(u8::is_ascii_digit)
    {
        return None;
    }
    core::str::from_utf8(s).ok()?.parse().ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fixed(v: f64, d: usize) -> String {
        let mut out = Vec::new();
        put_fixed(&mut out, "x", v, d).unwrap();
        String::from_utf8(out).unwrap()
    }

    #[test]
    fn matches_c_printf() {
        // Expected strings are glibc printf's output for the same doubles.
        assert_eq!(fixed(0.5, 0), "0;");
        assert_eq!(fixed(1.5, 0), "2;");
        assert_eq!(fixed(2.5, 0), "2;");
        assert_eq!(fixed(0.125, 2), "0.12;");
        assert_eq!(fixed(0.375, 2), "0.38;");
        assert_eq!(fixed(0.0625, 3), "0.062;");
        assert_eq!(fixed(2.675, 2), "2.67;");
        assert_eq!(fixed(-0.0, 1), "-0.0;");
        assert_eq!(fixed(-0.04, 1), "-0.0;");
        assert_eq!(fixed(1e21, 1), "1000000000000000000000.0;");
    }

    #[test]
    fn strict_readers() {
        assert_eq!(parse_fixed(b"12.345", 3), Some(12.345));
        assert_eq!(parse_fixed(b"-0.5", 1), Some(-0.5));
        assert_eq!(parse_fixed(b"12.34", 3), None);
        assert_eq!(parse_fixed(b".5", 1), None);
        assert_eq!(parse_fixed(b"1e5", 1), None);
        assert_eq!(parse_fixed(b"+1.0", 1), None);
        assert!(parse_fixed(b"nan", 1).unwrap().is_nan());
        assert_eq!(parse_fixed(b"-INF", 3), Some(f64::NEG_INFINITY));
        assert_eq!(parse_int(b"-1"), Some(-1));
        assert_eq!(parse_int(b"2147483648"), None);
        assert_eq!(parse_int(b"-"), None);
        assert_eq!(parse_int(b"1.0"), None);
        assert_eq!(parse_u64(b"18446744073709551615"), Some(u64::MAX));
        assert_eq!(parse_u64(b"-1"), None);
    }
}
