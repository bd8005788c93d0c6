//! The statistics the reports use, defined once: mean, sample standard
//! deviation, standard error, quantiles, window means, extremes and
//! least-squares lines.
//!
//! Empty inputs give 0 (a report of no runs shows 0, not NaN, and JSON
//! cannot hold NaN); spreads of fewer than two values are 0.

/// Mean of `values` (0 for none). Summed in order, so the same values in
/// the same order give the same bits.
///
/// ```
/// assert_eq!(agents::stats::mean([1.0, 2.0, 6.0]), 3.0);
/// assert_eq!(agents::stats::mean([]), 0.0);
/// ```
pub fn mean(values: impl IntoIterator<Item = f64>) -> f64 {
    let (s, n) = values
        .into_iter()
        .fold((0.0, 0usize), |(s, n), v| (s + v, n + 1));
    if n == 0 { 0.0 } else { s / n as f64 }
}

/// Mean and sample standard deviation (divisor `n - 1`; 0 for fewer than
/// two values).
///
/// ```
/// let (m, sd) = agents::stats::mean_sd(&[1.0, 3.0]);
/// assert_eq!((m, sd), (2.0, 2f64.sqrt()));
/// assert_eq!(agents::stats::mean_sd(&[5.0]), (5.0, 0.0));
/// ```
pub fn mean_sd(values: &[f64]) -> (f64, f64) {
    let (m, var) = mean_var(values);
    (m, var.sqrt())
}

/// Standard error of the mean, `sqrt(s^2 / n)` (0 for fewer than two
/// values).
///
/// ```
/// let se = agents::stats::std_error(&[1.0, 3.0]);
/// assert!((se - 1.0).abs() < 1e-12);
/// assert_eq!(agents::stats::std_error(&[7.0]), 0.0);
/// ```
pub fn std_error(values: &[f64]) -> f64 {
    let (_, var) = mean_var(values);
    (var / values.len().max(1) as f64).sqrt()
}

/// Mean and sample variance (divisor `n - 1`; 0 for fewer than two).
fn mean_var(values: &[f64]) -> (f64, f64) {
    let m = mean(values.iter().copied());
    if values.len() < 2 {
        return (m, 0.0);
    }
    let var = values.iter().map(|v| (v - m).powi(2)).sum::<f64>() / (values.len() - 1) as f64;
    (m, var)
}

/// The `q`-quantile (`q` in [0, 1]) by linear interpolation between order
/// statistics (Hyndman and Fan's type 7, numpy's default); `None` for no
/// values, a `q` outside [0, 1] or a NaN among the values.
///
/// ```
/// use agents::stats::quantile;
/// assert_eq!(quantile(&[3.0, 1.0, 2.0], 0.5), Some(2.0));
/// assert_eq!(quantile(&[1.0, 2.0], 0.25), Some(1.25));
/// assert_eq!(quantile(&[], 0.5), None);
/// ```
pub fn quantile(values: &[f64], q: f64) -> Option<f64> {
    if values.is_empty() || !(0.0..=1.0).contains(&q) || values.iter().any(|v| v.is_nan()) {
        return None;
    }
    let mut sorted = values.to_vec();
    sorted.sort_by(f64::total_cmp);
    let h = q * (sorted.len() - 1) as f64;
    let (lo, hi) = (h.floor() as usize, h.ceil() as usize);
    Some(sorted[lo] + (h - lo as f64) * (sorted[hi] - sorted[lo]))
}

/// Mean of the first `share` of `values` (at least one value, if any).
///
/// ```
/// assert_eq!(agents::stats::head_mean(&[1.0, 2.0, 3.0, 4.0], 0.5), 1.5);
/// assert_eq!(agents::stats::head_mean(&[1.0, 2.0, 3.0, 4.0], 0.1), 1.0);
/// ```
pub fn head_mean(values: &[f64], share: f64) -> f64 {
    let k = window_len(values.len(), share);
    mean(values[..k].iter().copied())
}

/// Mean of the last `share` of `values` (at least one value, if any).
///
/// ```
/// assert_eq!(agents::stats::tail_mean(&[1.0, 2.0, 3.0, 4.0], 0.5), 3.5);
/// ```
pub fn tail_mean(values: &[f64], share: f64) -> f64 {
    let k = window_len(values.len(), share);
    mean(values[values.len() - k..].iter().copied())
}

/// `ceil(share * len)`, at least 1 and at most `len` (0 for no values).
fn window_len(len: usize, share: f64) -> usize {
    if len == 0 {
        return 0;
    }
    ((share * len as f64).ceil() as usize).clamp(1, len)
}

/// The element-wise mean of equally long series, truncated to the shortest
/// (the mean learning curve of several runs).
///
/// ```
/// let c = agents::stats::mean_curve(&[vec![1.0, 2.0, 9.0], vec![3.0, 4.0]]);
/// assert_eq!(c, vec![2.0, 3.0]);
/// ```
pub fn mean_curve(runs: &[Vec<f64>]) -> Vec<f64> {
    let len = runs.iter().map(Vec::len).min().unwrap_or(0);
    (0..len).map(|k| mean(runs.iter().map(|r| r[k]))).collect()
}

/// The smallest and the largest of `values`, ignoring NaNs; `(0, 0)` for
/// none.
///
/// ```
/// assert_eq!(agents::stats::min_max([2.0, -1.0, 5.0]), (-1.0, 5.0));
/// assert_eq!(agents::stats::min_max([]), (0.0, 0.0));
/// ```
pub fn min_max(values: impl IntoIterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values
        .into_iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        });
    if lo > hi { (0.0, 0.0) } else { (lo, hi) }
}

/// The largest minus the smallest of `values`, ignoring NaNs (0 for none).
///
/// ```
/// assert_eq!(agents::stats::range([2.0, -1.0, 5.0]), 6.0);
/// assert_eq!(agents::stats::range([4.0]), 0.0);
/// ```
pub fn range(values: impl IntoIterator<Item = f64>) -> f64 {
    let (lo, hi) = min_max(values);
    hi - lo
}

/// A least-squares line `y = intercept + slope x`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinearFit {
    /// The value at `x = 0`.
    pub intercept: f64,
    /// The increase of `y` per unit of `x`.
    pub slope: f64,
    /// The coefficient of determination `1 - SS_res / SS_tot` (0 if the
    /// points' `y` are all equal).
    pub r_squared: f64,
}

impl LinearFit {
    /// The line's value at `x`.
    pub fn at(&self, x: f64) -> f64 {
        self.intercept + self.slope * x
    }
}

/// The least-squares line through `points` `(x, y)`. With fewer than two
/// distinct `x` it is flat: slope 0 through the mean `y` (0 for none), R^2 0.
///
/// ```
/// let fit = agents::stats::linear_fit(&[(0.0, 1.0), (1.0, 3.0), (2.0, 5.0)]);
/// assert_eq!((fit.intercept, fit.slope, fit.r_squared), (1.0, 2.0, 1.0));
/// assert_eq!(fit.at(3.0), 7.0);
/// assert_eq!(agents::stats::linear_fit(&[(1.0, 4.0)]).slope, 0.0);
/// ```
pub fn linear_fit(points: &[(f64, f64)]) -> LinearFit {
    let n = points.len() as f64;
    let (sx, sy) = points
        .iter()
        .fold((0.0, 0.0), |(a, b), p| (a + p.0, b + p.1));
    let (mx, my) = (sx / n, sy / n);
    let sxx: f64 = points.iter().map(|p| (p.0 - mx).powi(2)).sum();
    if sxx.is_nan() || sxx <= 0.0 {
        return LinearFit {
            intercept: mean(points.iter().map(|p| p.1)),
            slope: 0.0,
            r_squared: 0.0,
        };
    }
    let sxy: f64 = points.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    let slope = sxy / sxx;
    let intercept = my - slope * mx;
    let ss_res: f64 = points
        .iter()
        .map(|p| (p.1 - (intercept + slope * p.0)).powi(2))
        .sum();
    let ss_tot: f64 = points.iter().map(|p| (p.1 - my).powi(2)).sum();
    let r_squared = if ss_tot > 0.0 {
        1.0 - ss_res / ss_tot
    } else {
        0.0
    };
    LinearFit {
        intercept,
        slope,
        r_squared,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn prop_mean_lies_between_min_and_max(v in proptest::collection::vec(-1e6f64..1e6, 1..50)) {
            let m = mean(v.iter().copied());
            let (lo, hi) = v.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| (a.min(x), b.max(x)));
            prop_assert!(m >= lo - 1e-6 && m <= hi + 1e-6);
        }

        #[test]
        fn prop_quantiles_are_monotone_and_bounded(v in proptest::collection::vec(-1e6f64..1e6, 1..50), a in 0.0f64..=1.0, b in 0.0f64..=1.0) {
            let (a, b) = (a.min(b), a.max(b));
            let (qa, qb) = (quantile(&v, a).unwrap(), quantile(&v, b).unwrap());
            prop_assert!(qa <= qb);
            prop_assert_eq!(quantile(&v, 0.0).unwrap(), v.iter().copied().fold(f64::INFINITY, f64::min));
            prop_assert_eq!(quantile(&v, 1.0).unwrap(), v.iter().copied().fold(f64::NEG_INFINITY, f64::max));
        }

        #[test]
        fn prop_spread_is_shift_invariant(v in proptest::collection::vec(-1e3f64..1e3, 2..30), c in -1e3f64..1e3) {
            let shifted: Vec<f64> = v.iter().map(|x| x + c).collect();
            prop_assert!((mean_sd(&v).1 - mean_sd(&shifted).1).abs() < 1e-6);
            prop_assert!(std_error(&v) >= 0.0);
        }
    }
}
