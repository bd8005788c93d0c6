//! Exact replacements for libm calls on the simulator's hot paths.
//!
//! Built for the baseline x86-64 target (no SSE4.1 `roundsd`), `f64::floor`
//! is a call into the runtime's `floor`; the robot models take several per
//! robot and step (encoder counts, the optical-flow pixel counters, the
//! speed loop's tick times). [`floor`] gives the same value, bit for bit,
//! with two conversions, so trajectories do not change.

/// `x.floor()`, bit for bit (including the sign of zero, infinities and
/// NaN), without a library call.
///
/// For `|x| < 2^52` the truncation `x as i64 as f64` is exact, and it
/// exceeds `x` only for a negative non-integer, whose floor is one less;
/// `copysign` restores `-0.0` for `x` in `[-0.0, -0.0]` (the floor of
/// `-0.0` is `-0.0`, while the truncation gives `+0.0`; every other result
/// already has the sign of `x`). Larger magnitudes are already integers,
/// and infinities and NaN pass through as `floor` leaves them.
#[inline]
pub(crate) fn floor(x: f64) -> f64 {
    const EXACT: f64 = 4_503_599_627_370_496.0; // 2^52
    if x.abs() < EXACT {
        let t = x as i64 as f64;
        let f = if t > x { t - 1.0 } else { t };
        f.copysign(x)
    } else {
        x
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn edge_cases_match_libm() {
        for x in [
            0.0,
            -0.0,
            0.5,
            -0.5,
            1.0,
            -1.0,
            -1e-300,
            1e-300,
            2.5,
            -2.5,
            4_503_599_627_370_495.5,
            -4_503_599_627_370_495.5,
            4_503_599_627_370_496.0,
            9.3e18,
            -9.3e18,
            1e300,
            f64::MAX,
            f64::MIN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::MIN_POSITIVE,
            -f64::MIN_POSITIVE,
        ] {
            assert_eq!(floor(x).to_bits(), x.floor().to_bits(), "{x:e}");
        }
        assert!(floor(f64::NAN).is_nan());
    }

    proptest! {
        #[test]
        fn equals_libm_floor_bit_for_bit(bits in any::<u64>()) {
            let x = f64::from_bits(bits);
            prop_assume!(!x.is_nan());
            prop_assert_eq!(floor(x).to_bits(), x.floor().to_bits());
        }

        #[test]
        fn equals_libm_floor_at_sensor_scales(x in -1e7f64..1e7) {
            prop_assert_eq!(floor(x).to_bits(), x.floor().to_bits());
        }
    }
}
