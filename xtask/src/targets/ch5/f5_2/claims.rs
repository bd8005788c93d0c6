//! The thesis's claims about Fig. 5.2, tested on our numbers.
//!
//! Every verdict is computed from the cells; the thresholds below are the
//! criteria, stated in the report next to each verdict.

use agents::stats::range;

use super::{CellConfig, CellData};
use crate::reproduce::Claim;
use crate::reproduce::format::{percent, sci, sig};

/// "Larger N": the final quarter of the N range.
pub const TAIL_FRACTION: f64 = 0.25;

/// "Nearly constant": over the tail, the derivative moves by less than this
/// fraction of its total movement over the whole range.
pub const FLAT_TOLERANCE: f64 = 0.05;

/// Largest accepted relative discrepancy between the closed-form derivative
/// and central differences of eq. 5.4.
pub const DERIVATIVE_TOLERANCE: f64 = 1e-6;

/// Largest accepted relative variation of e_amax over N for `N' = K N`,
/// and relative deviation from `K GT / (K - 1)`.
pub const CONSTANCY_TOLERANCE: f64 = 1e-12;

/// Largest accepted `|d e_amax / dN| * N / e_amax` for `N' = K N`.
pub const FLAT_DERIVATIVE_TOLERANCE: f64 = 1e-6;

/// Largest accepted `(e_amax - GT) / GT` at the largest K.
pub const LIMIT_TOLERANCE: f64 = 0.01;

/// One run: a cell's configuration and data.
pub type Run = (CellConfig, CellData);

/// All claims, in report order.
pub fn evaluate(runs: &[Run]) -> Vec<Claim> {
    vec![
        increases(runs),
        rate_decreases(runs),
        rate_flattens(runs),
        closed_form_derivative(runs),
        multiply_independent_of_n(runs),
        multiply_tends_to_gt(runs),
    ]
}

/// A claim that cannot be judged because there are no cells.
fn no_data(statement: &str, criterion: String) -> Claim {
    Claim::new(statement, criterion, false, "no cells")
}

/// The largest relative discrepancy between the closed-form and the
/// finite-difference derivative in `run`, with the N where it occurs.
pub fn max_derivative_discrepancy(run: &Run) -> (f64, f64) {
    let d = &run.1;
    d.de_closed
        .iter()
        .zip(&d.de_fd)
        .zip(&d.n)
        .map(|((c, f), n)| ((c - f).abs() / c.abs(), *n))
        .fold((0.0, f64::NAN), |best, x| {
            if x.0 > best.0 || best.1.is_nan() {
                x
            } else {
                best
            }
        })
}

/// The largest of [`max_derivative_discrepancy`] over `runs`, with the N
/// and the GT where it occurs (`-inf` and NaNs for no runs).
pub fn worst_derivative_discrepancy(runs: &[Run]) -> (f64, f64, f64) {
    runs.iter()
        .map(|r| {
            let (x, n) = max_derivative_discrepancy(r);
            (x, n, r.0.gt)
        })
        .fold((f64::NEG_INFINITY, f64::NAN, f64::NAN), |b, x| {
            if x.0 > b.0 { x } else { b }
        })
}

/// Flatness of the derivative in `run`: (movement over the tail / total
/// movement, movement over the tail / value at the end of the range, N
/// where the tail starts).
pub fn tail_flatness(run: &Run) -> (f64, f64, f64) {
    let d = &run.1;
    let n_end = d.n.last().copied().unwrap_or(0.0);
    let start = n_end * (1.0 - TAIL_FRACTION);
    let total = range(d.de_fd.iter().copied());
    let tail = range(
        d.n.iter()
            .zip(&d.de_fd)
            .filter(|(n, _)| **n >= start)
            .map(|(_, x)| *x),
    );
    let last = d.de_fd.last().copied().unwrap_or(f64::NAN);
    (tail / total, tail / last.abs(), start)
}

fn strictly_increasing(xs: &[f64]) -> bool {
    xs.windows(2).all(|w| w[1] > w[0])
}

fn strictly_decreasing(xs: &[f64]) -> bool {
    xs.windows(2).all(|w| w[1] < w[0])
}

fn range_text(runs: &[Run]) -> String {
    let n_max = runs.iter().map(|r| r.0.n_max).max().unwrap_or(0);
    format!("1..={n_max}")
}

fn increases(runs: &[Run]) -> Claim {
    let statement = "e_amax increases with the number of nodes N (square growth)";
    let criterion = format!(
        "for every GT, eq. 5.4 strictly increases from each integer N to the next over N = {}, and \
         its finite-difference derivative is positive everywhere",
        range_text(runs)
    );
    if runs.is_empty() {
        return no_data(statement, criterion);
    }
    let held = runs
        .iter()
        .all(|(_, d)| strictly_increasing(&d.e_amax) && d.de_fd.iter().all(|x| *x > 0.0));
    let min_step = runs
        .iter()
        .flat_map(|(_, d)| d.e_amax.windows(2).map(|w| w[1] - w[0]))
        .fold(f64::INFINITY, f64::min);
    let min_de = runs
        .iter()
        .flat_map(|(_, d)| d.de_fd.iter().copied())
        .fold(f64::INFINITY, f64::min);
    let evidence = format!(
        "smallest step e_amax(N+1) - e_amax(N): {}; smallest derivative: {}",
        sig(min_step, 3),
        sig(min_de, 3)
    );
    Claim::new(statement, criterion, held, evidence)
}

fn rate_decreases(runs: &[Run]) -> Claim {
    let statement = "the rate of increase d e_amax/dN decreases with N";
    let criterion = format!(
        "for every GT, the finite-difference derivative of eq. 5.4 strictly decreases from each \
         integer N to the next over N = {}",
        range_text(runs)
    );
    if runs.is_empty() {
        return no_data(statement, criterion);
    }
    let held = runs.iter().all(|(_, d)| strictly_decreasing(&d.de_fd));
    let evidence = runs
        .iter()
        .map(|(c, d)| {
            let first = d.de_fd.first().copied().unwrap_or(f64::NAN);
            let last = d.de_fd.last().copied().unwrap_or(f64::NAN);
            format!("GT {}: {} -> {}", c.gt, sig(first, 3), sig(last, 3))
        })
        .collect::<Vec<_>>()
        .join("; ");
    Claim::new(statement, criterion, held, evidence)
}

fn rate_flattens(runs: &[Run]) -> Claim {
    let statement = "the rate of increase becomes nearly constant for larger N";
    let start = runs.first().map_or(f64::NAN, |r| tail_flatness(r).2);
    let criterion = format!(
        "for every GT, over the last {} of the range (N >= {}) the derivative moves by less \
         than {} of its total movement over N = {}",
        percent(TAIL_FRACTION, 2),
        sig(start, 3),
        percent(FLAT_TOLERANCE, 1),
        range_text(runs)
    );
    if runs.is_empty() {
        return no_data(statement, criterion);
    }
    let flatness: Vec<(f64, f64)> = runs
        .iter()
        .map(tail_flatness)
        .map(|(a, b, _)| (a, b))
        .collect();
    let held = flatness.iter().all(|(share, _)| *share < FLAT_TOLERANCE);
    let worst_share = flatness
        .iter()
        .map(|f| f.0)
        .fold(f64::NEG_INFINITY, f64::max);
    let worst_relative = flatness
        .iter()
        .map(|f| f.1)
        .fold(f64::NEG_INFINITY, f64::max);
    let evidence = format!(
        "tail movement / total movement: at most {}; relative to the derivative's own value it \
         is still {} (it keeps falling like 1/(4 sqrt N))",
        percent(worst_share, 2),
        percent(worst_relative, 2)
    );
    Claim::new(statement, criterion, held, evidence)
}

fn closed_form_derivative(runs: &[Run]) -> Claim {
    let statement =
        "d e_amax/dN = GT (1 + sqrt N) / (1 + 2 sqrt N)^2 for square growth (eq. 5.5 specialised)";
    let criterion = format!(
        "largest relative discrepancy from central differences of eq. 5.4 below {}, for every GT \
         and integer N in {}",
        sci(DERIVATIVE_TOLERANCE, 1),
        range_text(runs)
    );
    if runs.is_empty() {
        return no_data(statement, criterion);
    }
    let (worst, at_n, gt) = worst_derivative_discrepancy(runs);
    let held = worst < DERIVATIVE_TOLERANCE;
    let evidence = format!(
        "largest discrepancy {} (GT {gt}, N = {at_n})",
        sci(worst, 2)
    );
    Claim::new(statement, criterion, held, evidence)
}

fn multiply_independent_of_n(runs: &[Run]) -> Claim {
    let statement = "for N' = K N, e_amax = K GT / (K - 1), dependent only on GT and K, not on N";
    let k_max = runs.iter().map(|r| r.0.k_max).max().unwrap_or(0);
    let criterion = format!(
        "for every GT and integer K in 2..={k_max}, over N = {}: eq. 5.4 varies by less than {} \
         (relative), deviates from K GT / (K - 1) by less than {}, and its finite-difference \
         derivative satisfies |d e_amax/dN| N / e_amax < {}",
        range_text(runs),
        sci(CONSTANCY_TOLERANCE, 1),
        sci(CONSTANCY_TOLERANCE, 1),
        sci(FLAT_DERIVATIVE_TOLERANCE, 1)
    );
    if runs.is_empty() {
        return no_data(statement, criterion);
    }
    let max = |f: fn(&CellData) -> &Vec<f64>| {
        runs.iter()
            .flat_map(|(_, d)| f(d).iter().copied())
            .fold(f64::NEG_INFINITY, f64::max)
    };
    let spread = max(|d| &d.k_spread);
    let formula = max(|d| &d.k_formula_err);
    let derivative = max(|d| &d.k_de_fd);
    let held = spread < CONSTANCY_TOLERANCE
        && formula < CONSTANCY_TOLERANCE
        && derivative < FLAT_DERIVATIVE_TOLERANCE;
    let evidence = format!(
        "largest variation over N {}; largest deviation from K GT/(K-1) {}; largest scaled derivative {}",
        sci(spread, 2),
        sci(formula, 2),
        sci(derivative, 2)
    );
    Claim::new(statement, criterion, held, evidence)
}

fn multiply_tends_to_gt(runs: &[Run]) -> Claim {
    let statement = "for N' = K N, e_amax tends to GT as K grows (lim K->inf e_amax = GT)";
    let k_max = runs.iter().map(|r| r.0.k_max).max().unwrap_or(0);
    let criterion = format!(
        "for every GT, (e_amax - GT) / GT is positive, strictly decreases over every integer K in \
         2..={k_max}, and is below {} at K = {k_max}",
        percent(LIMIT_TOLERANCE, 1)
    );
    if runs.is_empty() {
        return no_data(statement, criterion);
    }
    let gaps: Vec<Vec<f64>> = runs
        .iter()
        .map(|(c, d)| d.k_e_amax.iter().map(|e| (e - c.gt) / c.gt).collect())
        .collect();
    let held = gaps.iter().all(|g| {
        strictly_decreasing(g)
            && g.iter().all(|x| *x > 0.0)
            && g.last().is_some_and(|x| *x < LIMIT_TOLERANCE)
    });
    let worst_last = gaps
        .iter()
        .filter_map(|g| g.last().copied())
        .fold(f64::NEG_INFINITY, f64::max);
    let evidence = format!(
        "(e_amax - GT) / GT at K = {k_max}: {} (1/(K - 1) = {})",
        sci(worst_last, 3),
        sci(1.0 / (f64::from(k_max) - 1.0), 3)
    );
    Claim::new(statement, criterion, held, evidence)
}

#[cfg(test)]
mod tests {
    use super::super::{compute, config_for};
    use super::*;
    use crate::reproduce::Verdict;

    fn runs() -> Vec<Run> {
        [0.1, 1.0]
            .into_iter()
            .map(|gt| {
                let c = config_for(gt);
                let d = compute(&c).expect("compute");
                (c, d)
            })
            .collect()
    }

    fn verdicts(runs: &[Run]) -> Vec<Verdict> {
        evaluate(runs).iter().map(|c| c.verdict).collect()
    }

    #[test]
    fn all_claims_hold_for_the_true_curves() {
        let claims = evaluate(&runs());
        for c in &claims {
            assert_eq!(c.verdict, Verdict::Held, "{}: {}", c.statement, c.evidence);
        }
    }

    #[test]
    fn no_cells_means_not_held() {
        assert!(verdicts(&[]).iter().all(|v| *v == Verdict::NotHeld));
    }

    /// Each claim must be able to fail: break the data it rests on and
    /// check that exactly that verdict flips.
    #[test]
    fn claims_fail_on_broken_data() {
        let flips = |claim: usize, breaker: fn(&mut CellData)| {
            let mut r = runs();
            breaker(&mut r[1].1);
            let v = verdicts(&r);
            assert_eq!(v[claim], Verdict::NotHeld, "claim {claim} did not fail");
        };
        flips(0, |d| d.e_amax[200] = d.e_amax[199]);
        flips(1, |d| d.de_fd[300] = d.de_fd[299] * 1.0001);
        // A derivative that still falls steeply at the end of the range.
        flips(2, |d| {
            let n = d.de_fd.len();
            for (i, x) in d.de_fd.iter_mut().enumerate() {
                *x = (n - i) as f64;
            }
        });
        flips(3, |d| d.de_closed[10] *= 1.00001);
        flips(4, |d| d.k_spread[500] = 1e-9);
        flips(4, |d| d.k_formula_err[0] = 1e-9);
        flips(4, |d| d.k_de_fd[3] = 1e-3);
        flips(5, |d| d.k_e_amax[100] = d.k_e_amax[99]);
        flips(5, |d| d.k_e_amax.truncate(5));
    }

    #[test]
    fn flatness_numbers() {
        let (share, relative, start) = tail_flatness(&runs()[0]);
        assert_eq!(start, 300.0);
        assert!(share > 0.005 && share < 0.02, "{share}");
        assert!(relative > 0.1 && relative < 0.2, "{relative}");
    }
}
