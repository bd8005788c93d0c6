//! Number formatting for report tables.

/// `x` with `digits` significant digits in plain notation, or in scientific
/// notation when plain would need more than 10 decimals or exceed 1e9.
pub fn sig(x: f64, digits: usize) -> String {
    if !x.is_finite() {
        return x.to_string();
    }
    if x == 0.0 {
        return "0".to_string();
    }
    let digits = digits.max(1);
    let magnitude = x.abs().log10().floor();
    if !(-10.0..9.0).contains(&magnitude) {
        return sci(x, digits);
    }
    // In range by the test above, so the cast cannot truncate.
    let decimals = (digits as f64 - 1.0 - magnitude).max(0.0) as usize;
    format!("{x:.decimals$}")
}

/// `x` in scientific notation with `digits` significant digits, e.g.
/// `3.2e-10`.
pub fn sci(x: f64, digits: usize) -> String {
    let decimals = digits.max(1) - 1;
    format!("{x:.decimals$e}")
}

/// `x` as a percentage with `digits` significant digits, e.g. `0.93 %`.
pub fn percent(x: f64, digits: usize) -> String {
    format!("{} %", sig(100.0 * x, digits))
}

/// Each of `values` with `digits` significant digits (see [`sig`]), joined
/// by `separator`, e.g. `1.00 / 2.50`.
pub fn sig_list(values: &[f64], digits: usize, separator: &str) -> String {
    values
        .iter()
        .map(|&x| sig(x, digits))
        .collect::<Vec<_>>()
        .join(separator)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn formats() {
        assert_eq!(sig(0.4, 6), "0.400000");
        assert_eq!(sig(10.756097, 4), "10.76");
        assert_eq!(sig(0.0124925, 3), "0.0125");
        assert_eq!(sig(123456.0, 3), "123456");
        assert_eq!(sig(0.0, 3), "0");
        assert_eq!(sig(3.2e-12, 2), "3.2e-12");
        assert_eq!(sig(-2.5, 2), "-2.5");
        assert_eq!(sci(0.001001, 3), "1.00e-3");
        assert_eq!(percent(0.00931, 2), "0.93 %");
        assert_eq!(sig_list(&[1.0, 2.5], 3, " / "), "1.00 / 2.50");
        assert_eq!(sig_list(&[], 3, ", "), "");
    }
}
