//! Checked hyperparameters.
//!
//! Each newtype can only hold a value inside its documented range, so code
//! that receives one never re-checks it, and a model loaded from disk cannot
//! smuggle in an invalid value (deserialisation goes through the same check).
//! NaN is always rejected; values are never clamped.
//!
//! ```
//! use rl_core::params::{Discount, StepSize};
//!
//! let alpha = StepSize::new(0.3)?;
//! assert_eq!(alpha.get(), 0.3);
//! assert!(StepSize::new(0.0).is_err()); // alpha must be in (0, 1]
//! assert!(Discount::new(f64::NAN).is_err());
//! # Ok::<(), rl_core::ParamError>(())
//! ```

use crate::error::ParamError;
use serde::{Deserialize, Serialize};

/// How a bound of an interval treats its end point.
#[derive(Clone, Copy)]
enum Bound {
    Open(f64),
    Closed(f64),
    Unbounded,
}

fn check(
    name: &'static str,
    range: &'static str,
    lo: Bound,
    hi: Bound,
    value: f64,
) -> Result<f64, ParamError> {
    if value.is_nan() || (value.is_infinite() && !matches!(hi, Bound::Unbounded)) {
        return Err(ParamError::NotFinite { name, value });
    }
    let lo_ok = match lo {
        Bound::Open(b) => value > b,
        Bound::Closed(b) => value >= b,
        Bound::Unbounded => true,
    };
    let hi_ok = match hi {
        Bound::Open(b) => value < b,
        Bound::Closed(b) => value <= b,
        Bound::Unbounded => value.is_finite(),
    };
    if lo_ok && hi_ok {
        Ok(value)
    } else if !value.is_finite() {
        Err(ParamError::NotFinite { name, value })
    } else {
        Err(ParamError::OutOfRange { name, range, value })
    }
}

macro_rules! checked_f64 {
    ($(#[$doc:meta])* $ty:ident, $name:literal, $range:literal, $lo:expr, $hi:expr) => {
        $(#[$doc])*
        #[derive(Debug, Clone, Copy, PartialEq, PartialOrd, Serialize, Deserialize)]
        #[serde(try_from = "f64", into = "f64")]
        pub struct $ty(f64);

        impl $ty {
            #[doc = concat!("Checks that `value` lies in ", $range, ".")]
            ///
            /// ```
            #[doc = concat!("use rl_core::params::", stringify!($ty), ";")]
            #[doc = concat!("let p = ", stringify!($ty), "::new(0.5)?;")]
            /// assert_eq!(p.get(), 0.5);
            #[doc = concat!("assert!(", stringify!($ty), "::new(f64::NAN).is_err());")]
            #[doc = concat!("assert!(", stringify!($ty), "::new(-1.0).is_err());")]
            /// # Ok::<(), rl_core::ParamError>(())
            /// ```
            pub fn new(value: f64) -> Result<Self, ParamError> {
                check($name, $range, $lo, $hi, value).map(Self)
            }

            /// The checked value.
            #[inline]
            pub fn get(self) -> f64 {
                self.0
            }
        }

        impl TryFrom<f64> for $ty {
            type Error = ParamError;
            fn try_from(value: f64) -> Result<Self, ParamError> {
                Self::new(value)
            }
        }

        impl From<$ty> for f64 {
            fn from(p: $ty) -> f64 {
                p.0
            }
        }

        impl std::fmt::Display for $ty {
            fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                self.0.fmt(f)
            }
        }
    };
}

checked_f64!(
    /// Learning rate alpha of eq. 2.4 and 2.7, in (0, 1].
    StepSize, "step size alpha", "(0, 1]", Bound::Open(0.0), Bound::Closed(1.0)
);
checked_f64!(
    /// Discount factor gamma, in [0, 1].
    Discount, "discount gamma", "[0, 1]", Bound::Closed(0.0), Bound::Closed(1.0)
);
checked_f64!(
    /// Trace decay rate lambda of eq. 2.8, in [0, 1].
    TraceDecay, "trace decay lambda", "[0, 1]", Bound::Closed(0.0), Bound::Closed(1.0)
);
checked_f64!(
    /// A probability such as epsilon or beta, in [0, 1].
    Probability, "probability", "[0, 1]", Bound::Closed(0.0), Bound::Closed(1.0)
);
checked_f64!(
    /// Softmax temperature, in (0, inf).
    Temperature, "temperature", "(0, inf)", Bound::Open(0.0), Bound::Unbounded
);
checked_f64!(
    /// A trace magnitude below which a sparse trace entry is dropped, in [0, 1).
    TraceThreshold, "trace threshold", "[0, 1)", Bound::Closed(0.0), Bound::Open(1.0)
);

/// Checks that a count is at least one.
///
/// ```
/// assert_eq!(rl_core::params::nonzero("n_trials", 100), Ok(100));
/// assert!(rl_core::params::nonzero("n_trials", 0).is_err());
/// ```
pub fn nonzero(name: &'static str, value: usize) -> Result<usize, ParamError> {
    if value == 0 {
        Err(ParamError::Zero { name })
    } else {
        Ok(value)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bounds_are_honoured() {
        assert!(StepSize::new(1.0).is_ok());
        assert!(StepSize::new(1.0 + 1e-12).is_err());
        assert!(StepSize::new(-0.1).is_err());
        assert!(Discount::new(0.0).is_ok());
        assert!(Discount::new(1.0).is_ok());
        assert!(Probability::new(1.5).is_err());
        assert!(Temperature::new(1e300).is_ok());
        assert!(matches!(
            Temperature::new(f64::INFINITY),
            Err(ParamError::NotFinite { .. })
        ));
        assert!(TraceThreshold::new(1.0).is_err());
    }

    #[test]
    fn nan_is_never_accepted() {
        for r in [
            StepSize::new(f64::NAN).is_err(),
            Discount::new(f64::NAN).is_err(),
            TraceDecay::new(f64::NAN).is_err(),
            Probability::new(f64::NAN).is_err(),
            Temperature::new(f64::NAN).is_err(),
            TraceThreshold::new(f64::NAN).is_err(),
        ] {
            assert!(r);
        }
    }

    #[test]
    fn deserialisation_is_checked() {
        let cfg = bincode::config::standard();
        let bytes = bincode::serde::encode_to_vec(2.0f64, cfg).unwrap();
        let r: Result<(StepSize, usize), _> = bincode::serde::decode_from_slice(&bytes, cfg);
        assert!(r.is_err());
        let bytes = bincode::serde::encode_to_vec(0.5f64, cfg).unwrap();
        let (p, _): (Probability, usize) = bincode::serde::decode_from_slice(&bytes, cfg).unwrap();
        assert_eq!(p.get(), 0.5);
    }
}
