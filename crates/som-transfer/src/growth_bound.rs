//! The SOM growth bound of thesis section 5.3.1 (eqs. 5.4-5.5), used by the
//! F5.2 reproduction target.
//!
//! When a SOM of `N` nodes grows to `N'`, growth stops again only while the
//! average node error stays below (eq. 5.4)
//!
//! ```text
//! e_amax = N' GT / (N' - N)
//! ```
//!
//! with `GT` the growth threshold. Treating `N` as continuous and `N'` as a
//! function of `N` given by a [`GrowthRule`], eq. 5.5 gives its derivative
//! `GT (N' - N dN'/dN) / (N' - N)^2`. For square maps, `N' = (sqrt N + 1)^2`
//! and the thesis's closed forms are [`e_amax_square`] and
//! [`de_amax_square`]; for `N' = K N`, `e_amax = K GT / (K - 1)`
//! ([`e_amax_multiply`]), independent of `N`.

use std::fmt;

/// A rejected argument.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum GrowthError {
    /// The number of nodes is not positive and finite.
    #[error("the number of nodes must be positive and finite, got {0}")]
    BadNodes(f64),
    /// `N' <= N` (or `N'` not finite): no growth.
    #[error("growth must add nodes, got N = {n} and N' = {n_next}")]
    NoGrowth {
        /// Nodes before growth.
        n: f64,
        /// Nodes after growth.
        n_next: f64,
    },
    /// The growth threshold is not positive and finite.
    #[error("the growth threshold GT must be positive and finite, got {0}")]
    BadThreshold(f64),
    /// `K < 2` in `N' = K N`.
    #[error("the growth factor K must be at least 2, got {0}")]
    BadFactor(u32),
    /// A finite-difference step outside `(0, 0.5)` (relative to `N`).
    #[error("the relative finite-difference step must be in (0, 0.5), got {0}")]
    BadStep(f64),
}

/// Eq. 5.4: the largest average node error `e_amax = N' GT / (N' - N)` for
/// which a SOM that grew from `n` to `n_next` nodes does not grow again.
pub fn e_amax(n: f64, n_next: f64, gt: f64) -> Result<f64, GrowthError> {
    if !(n.is_finite() && n > 0.0) {
        return Err(GrowthError::BadNodes(n));
    }
    if !(n_next.is_finite() && n_next > n) {
        return Err(GrowthError::NoGrowth { n, n_next });
    }
    if !(gt.is_finite() && gt > 0.0) {
        return Err(GrowthError::BadThreshold(gt));
    }
    Ok(n_next * gt / (n_next - n))
}

/// The thesis's closed form of eq. 5.4 for square growth:
/// `GT (sqrt N + 1)^2 / (1 + 2 sqrt N)`. Arguments are not checked.
pub fn e_amax_square(n: f64, gt: f64) -> f64 {
    let s = n.sqrt();
    gt * (s + 1.0).powi(2) / (1.0 + 2.0 * s)
}

/// The thesis's closed form of eq. 5.5 for square growth:
/// `d e_amax / dN = GT (1 + sqrt N) / (1 + 2 sqrt N)^2`. Arguments are not
/// checked.
pub fn de_amax_square(n: f64, gt: f64) -> f64 {
    let s = n.sqrt();
    gt * (1.0 + s) / (1.0 + 2.0 * s).powi(2)
}

/// Eq. 5.4 for `N' = K N`: `K GT / (K - 1)`. Arguments are not checked.
pub fn e_amax_multiply(k: u32, gt: f64) -> f64 {
    let k = f64::from(k);
    k * gt / (k - 1.0)
}

/// How many nodes a SOM of `N` nodes has after one growth step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct GrowthRule(Rule);

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Rule {
    Square,
    Multiply(u32),
}

impl GrowthRule {
    /// Square maps grow by one row and one column: `N' = (sqrt N + 1)^2`
    /// (the rule the thesis implements).
    pub const SQUARE: GrowthRule = GrowthRule(Rule::Square);

    /// `N' = K N` for an integer `K >= 2` (the stationary point of eq. 5.5).
    pub fn multiply(k: u32) -> Result<Self, GrowthError> {
        if k < 2 {
            return Err(GrowthError::BadFactor(k));
        }
        Ok(GrowthRule(Rule::Multiply(k)))
    }

    /// `N'` as a function of a continuous `N`.
    pub fn next(self, n: f64) -> f64 {
        match self.0 {
            Rule::Square => (n.sqrt() + 1.0).powi(2),
            Rule::Multiply(k) => f64::from(k) * n,
        }
    }

    /// `dN'/dN` at a continuous `N`.
    pub fn dnext_dn(self, n: f64) -> f64 {
        match self.0 {
            Rule::Square => 1.0 + 1.0 / n.sqrt(),
            Rule::Multiply(k) => f64::from(k),
        }
    }

    /// `N'` for a map of `n` nodes: `None` if `n` is not a size this rule
    /// produces (a perfect square for square growth, `n = 0`) or on
    /// overflow.
    pub fn next_nodes(self, n: u64) -> Option<u64> {
        if n == 0 {
            return None;
        }
        match self.0 {
            Rule::Square => {
                let s = n.isqrt();
                if s * s != n {
                    return None;
                }
                let t = s.checked_add(1)?;
                t.checked_mul(t)
            }
            Rule::Multiply(k) => n.checked_mul(u64::from(k)),
        }
    }

    /// Eq. 5.4 with `N' = self.next(n)`.
    pub fn e_amax(self, n: f64, gt: f64) -> Result<f64, GrowthError> {
        e_amax(n, self.next(n), gt)
    }

    /// Eq. 5.5: `GT (N' - N dN'/dN) / (N' - N)^2`.
    pub fn de_amax_eq_5_5(self, n: f64, gt: f64) -> Result<f64, GrowthError> {
        self.e_amax(n, gt)?;
        let n_next = self.next(n);
        Ok(gt * (n_next - n * self.dnext_dn(n)) / (n_next - n).powi(2))
    }

    /// `d e_amax / dN` by central differences of eq. 5.4 with step
    /// `h = rel_step * n`: `(e(n + h) - e(n - h)) / 2h`, where `e(x)` is
    /// eq. 5.4 with `N = x`, `N' = self.next(x)`.
    pub fn de_amax_fd(self, n: f64, gt: f64, rel_step: f64) -> Result<f64, GrowthError> {
        if !(rel_step > 0.0 && rel_step < 0.5) {
            return Err(GrowthError::BadStep(rel_step));
        }
        if !(n.is_finite() && n > 0.0) {
            return Err(GrowthError::BadNodes(n));
        }
        let h = rel_step * n;
        let (lo, hi) = (n - h, n + h);
        Ok((self.e_amax(hi, gt)? - self.e_amax(lo, gt)?) / (hi - lo))
    }
}

impl fmt::Display for GrowthRule {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.0 {
            Rule::Square => f.write_str("N' = (sqrt N + 1)^2"),
            Rule::Multiply(k) => write!(f, "N' = {k} N"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const GTS: [f64; 4] = [0.1, 0.3, 0.5, 1.0];

    fn rel(a: f64, b: f64) -> f64 {
        (a - b).abs() / b.abs()
    }

    #[test]
    fn eq_5_4_by_hand() {
        // 1 node -> 4 nodes: 4 GT / 3.
        let e = e_amax(1.0, 4.0, 0.3).expect("valid");
        assert!((e - 0.4).abs() < 1e-15, "{e}");
        // 4 -> 9: 9 GT / 5.
        assert_eq!(GrowthRule::SQUARE.e_amax(4.0, 1.0), Ok(1.8));
    }

    #[test]
    fn square_closed_form_equals_eq_5_4() {
        for gt in GTS {
            for n in (1..=400).map(f64::from) {
                let general = GrowthRule::SQUARE.e_amax(n, gt).expect("valid");
                assert!(
                    rel(e_amax_square(n, gt), general) < 1e-14,
                    "N = {n}, GT = {gt}"
                );
            }
        }
    }

    #[test]
    fn closed_form_derivative_matches_finite_differences() {
        let mut worst = 0.0f64;
        for gt in GTS {
            for n in (1..=400).map(f64::from).chain([1.5, 2.25, 1e4, 1e6]) {
                let fd = GrowthRule::SQUARE.de_amax_fd(n, gt, 1e-5).expect("valid");
                let eq55 = GrowthRule::SQUARE.de_amax_eq_5_5(n, gt).expect("valid");
                worst = worst.max(rel(de_amax_square(n, gt), fd));
                assert!(
                    rel(de_amax_square(n, gt), eq55) < 1e-12,
                    "eq. 5.5 at N = {n}"
                );
            }
        }
        assert!(worst < 1e-7, "max relative discrepancy {worst}");
        // The check is sharp enough to catch a wrong closed form, e.g. a
        // missing square in the denominator or a wrong exponent.
        let wrong = |n: f64, gt: f64| gt * (1.0 + n.sqrt()) / (1.0 + 2.0 * n.sqrt()).powi(3);
        let fd = GrowthRule::SQUARE
            .de_amax_fd(100.0, 0.3, 1e-5)
            .expect("valid");
        assert!(rel(wrong(100.0, 0.3), fd) > 0.5);
    }

    #[test]
    fn multiply_rule_is_independent_of_n_and_tends_to_gt() {
        for gt in GTS {
            let mut previous_gap = f64::INFINITY;
            for k in 2..=1000 {
                let rule = GrowthRule::multiply(k).expect("k >= 2");
                let expected = e_amax_multiply(k, gt);
                for n in [1.0, 2.0, 7.5, 100.0, 400.0, 1e6] {
                    let e = rule.e_amax(n, gt).expect("valid");
                    assert!(rel(e, expected) < 1e-14, "K = {k}, N = {n}");
                    let d = rule.de_amax_fd(n, gt, 1e-5).expect("valid");
                    assert!(d.abs() * n / e < 1e-8, "derivative {d} at K = {k}, N = {n}");
                    assert_eq!(rule.de_amax_eq_5_5(n, gt), Ok(0.0));
                }
                let gap = (expected - gt) / gt;
                assert!(gap < previous_gap && gap > 0.0);
                previous_gap = gap;
            }
            assert!(previous_gap < 1.01e-3);
        }
    }

    #[test]
    fn next_nodes_follow_the_rules() {
        let sq = GrowthRule::SQUARE;
        assert_eq!(
            [1, 4, 9, 16, 100, 400].map(|n| sq.next_nodes(n)),
            [4, 9, 16, 25, 121, 441].map(Some)
        );
        assert_eq!(sq.next_nodes(5), None);
        assert_eq!(sq.next_nodes(0), None);
        assert_eq!(sq.next_nodes(u64::MAX), None);
        let k3 = GrowthRule::multiply(3).expect("valid");
        assert_eq!(k3.next_nodes(7), Some(21));
        assert_eq!(k3.next_nodes(u64::MAX), None);
        assert_eq!(sq.next(16.0), 25.0);
        assert_eq!(k3.to_string(), "N' = 3 N");
    }

    #[test]
    fn bad_arguments_are_rejected() {
        assert_eq!(GrowthRule::multiply(1), Err(GrowthError::BadFactor(1)));
        assert_eq!(GrowthRule::multiply(0), Err(GrowthError::BadFactor(0)));
        assert!(matches!(
            e_amax(4.0, 4.0, 0.3),
            Err(GrowthError::NoGrowth { .. })
        ));
        assert!(matches!(
            e_amax(4.0, f64::NAN, 0.3),
            Err(GrowthError::NoGrowth { .. })
        ));
        assert_eq!(e_amax(0.0, 4.0, 0.3), Err(GrowthError::BadNodes(0.0)));
        assert!(matches!(
            e_amax(f64::NAN, 4.0, 0.3),
            Err(GrowthError::BadNodes(_))
        ));
        assert_eq!(e_amax(1.0, 4.0, 0.0), Err(GrowthError::BadThreshold(0.0)));
        assert_eq!(
            e_amax(1.0, 4.0, f64::INFINITY),
            Err(GrowthError::BadThreshold(f64::INFINITY))
        );
        assert_eq!(
            GrowthRule::SQUARE.de_amax_fd(1.0, 0.3, 0.5),
            Err(GrowthError::BadStep(0.5))
        );
        assert_eq!(
            GrowthRule::SQUARE.de_amax_fd(1.0, 0.3, 0.0),
            Err(GrowthError::BadStep(0.0))
        );
        assert_eq!(
            GrowthRule::SQUARE.de_amax_fd(-1.0, 0.3, 1e-5),
            Err(GrowthError::BadNodes(-1.0))
        );
    }
}
