//! The Euclidean training step (MiniSom's algorithm) at less cost per
//! node, with the same updates.
//!
//! Two things make a step cheaper than "move every node, then compute
//! `|y - w_j|^2` for the next input `y`":
//!
//! - Distances from cached norms: the winner for `y` maximises
//!   `2 y . w_j - |w_j|^2` (that is `|y|^2 - |y - w_j|^2`), so scoring a
//!   node is one dot product (2 flops per weight instead of 3). The norm of
//!   a moved node follows from the dot product already at hand:
//!   `|(1 - c) w + c x|^2 = (1 - c)^2 |w|^2 + 2 c (1 - c) x . w + c^2 |x|^2`.
//!   The winner's error (its squared distance, the quantity MiniSom's
//!   quantization error reports) is still computed exactly as
//!   `|x - w_win|^2`.
//! - Proven no-op updates are skipped. MiniSom's Gaussian neighbourhood is
//!   never exactly 0 inside the map, but far from the winner `c = kappa h`
//!   is so small that `w_d + c (x_d - w_d)` rounds back to `w_d` for every
//!   weight `d`: the update changes no bit. Node `j` is left untouched
//!   only when that is proven (see [`provably_unchanged`]), so the weights
//!   are those of the full update, bit for bit, given the same winners.
//!
//! The only difference from scoring by `|y - w_j|^2` is rounding in the
//! scores (about `1e-14` relative), which can decide between two nodes
//! whose distances agree to that precision; the MiniSom parity test checks
//! the result against MiniSom to 1e-9.

use crate::som::Som;

/// `a . b` with eight accumulators summed in lane pairs `(0, 1)`,
/// `(2, 3)`, ...: the order that lets the compiler keep them in vector
/// registers without shuffling the loaded data (the crate's `dot`, whose
/// order the cosine maps' results depend on, pairs lanes `i` and `i + 4`).
#[inline]
fn dot_paired(a: &[f64], b: &[f64]) -> f64 {
    let (ca, cb) = (a.chunks_exact(8), b.chunks_exact(8));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    let mut acc = [0.0f64; 8];
    for (x, y) in ca.zip(cb) {
        for i in 0..8 {
            acc[i] += x[i] * y[i];
        }
    }
    let mut s = ((acc[0] + acc[2]) + (acc[4] + acc[6])) + ((acc[1] + acc[3]) + (acc[5] + acc[7]));
    for (x, y) in ra.iter().zip(rb) {
        s += x * y;
    }
    s
}

/// `2^-55`: an increment of magnitude below `2^-55 |w|` added to `w`
/// rounds back to `w` (see [`provably_unchanged`]).
const HALF_SPACING: f64 = 1.0 / (1u64 << 55) as f64;

/// The unit roundoff `2^-53`.
const UNIT_ROUNDOFF: f64 = f64::EPSILON / 2.0;

/// Bounds on one vector's elements: `lo <= v_d <= hi` for every `d`.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Range {
    lo: f64,
    hi: f64,
}

impl Range {
    /// The exact range of `v`.
    fn of(v: &[f64]) -> Range {
        let (mut lo, mut hi) = ([f64::INFINITY; 8], [f64::NEG_INFINITY; 8]);
        let chunks = v.chunks_exact(8);
        let rest = chunks.remainder();
        for c in chunks {
            for i in 0..8 {
                lo[i] = if c[i] < lo[i] { c[i] } else { lo[i] };
                hi[i] = if c[i] > hi[i] { c[i] } else { hi[i] };
            }
        }
        let mut r = Range {
            lo: lo.iter().fold(f64::INFINITY, |m, &x| m.min(x)),
            hi: hi.iter().fold(f64::NEG_INFINITY, |m, &x| m.max(x)),
        };
        for &x in rest {
            r.lo = r.lo.min(x);
            r.hi = r.hi.max(x);
        }
        r
    }

    /// The largest magnitude, `max_d |v_d|`.
    fn max_abs(self) -> f64 {
        self.lo.abs().max(self.hi.abs())
    }

    /// A lower bound on `min_d |v_d|`, if the range does not contain 0.
    fn min_abs(self) -> Option<f64> {
        if self.lo > 0.0 {
            Some(self.lo)
        } else if self.hi < 0.0 {
            Some(-self.hi)
        } else {
            None
        }
    }

    /// Bounds on the weights after the computed step `w_d + fl(c fl(x_d -
    /// w_d))` towards an input within `x`, for `0 < c <= 1`. In exact
    /// arithmetic the new weights are convex combinations
    /// `(1 - c) w_d + c x_d`; the three roundings of the step and the two of
    /// this bound move them by less than `8 u A` (`u = 2^-53`, `A` the
    /// largest magnitude of an input or weight element), so the bounds are
    /// widened by `32 u A`.
    fn after_step(self, x: Range, c: f64) -> Range {
        let a = 1.0 - c;
        let margin = 32.0 * UNIT_ROUNDOFF * self.max_abs().max(x.max_abs());
        Range {
            lo: a * self.lo + c * x.lo - margin,
            hi: a * self.hi + c * x.hi + margin,
        }
    }
}

/// Per-run caches of the Euclidean step.
pub(crate) struct EuclideanState {
    /// The range of every input's elements.
    input_range: Vec<Range>,
    /// `x . w_j` for the input being applied, and for the next one.
    dots: Vec<f64>,
    next_dots: Vec<f64>,
    /// Bounds on each node's weights (exact at the start, then widened by
    /// every step that moves the node).
    node_range: Vec<Range>,
}

/// Whether the computed step `w_d + fl(c fl(x_d - w_d))` leaves every
/// weight of a node unchanged, for `0 < c <= 1`, an input with `|x_d| <=
/// x_max` and weights with `min_abs <= |w_d| <= max_abs`.
///
/// Proof: `|x_d - w_d| <= x_max + max_abs`; the two roundings raise this by
/// a factor at most `(1 + 2^-53)^2 < 2`, so the increment `p` satisfies
/// `|p| < 2 c (x_max + max_abs)`. If `|w_d|` lies in `[2^e, 2^(e+1))` the
/// doubles next to `w_d` are at least `2^(e-53)` away (the spacing towards
/// zero from a power of two is half the spacing away from it), so `w_d +
/// p` rounds to `w_d` when `|p| < 2^(e-54)`, which `|p| < 2^-55 |w_d|`
/// implies. Subnormal `w_d` are covered as well (their spacing `2^-1074`
/// exceeds `2^-55 |w_d|`). So `4 c (x_max + max_abs) < 2^-55 min_abs`
/// suffices, with a factor of 2 to spare; a zero weight never passes.
#[inline]
fn provably_unchanged(c: f64, x_max: f64, min_abs: f64, max_abs: f64) -> bool {
    4.0 * c * (x_max + max_abs) < HALF_SPACING * min_abs
}

/// `w += c (x - w)` (the expression of the cosine path, so the same bits
/// as before this module existed).
#[inline]
fn update(w: &mut [f64], x: &[f64], c: f64) {
    for (wv, xv) in w.iter_mut().zip(x) {
        *wv += c * (xv - *wv);
    }
}

impl EuclideanState {
    pub(crate) fn new<I: AsRef<[f64]>>(inputs: &[I]) -> Self {
        EuclideanState {
            input_range: inputs.iter().map(|x| Range::of(x.as_ref())).collect(),
            dots: Vec::new(),
            next_dots: Vec::new(),
            node_range: Vec::new(),
        }
    }

    /// Scores every node for input `x` from scratch (`scores[j] = 2 x .
    /// w_j - |w_j|^2`, larger is nearer) and takes every node's exact
    /// range (the map may have grown or been renumbered).
    pub(crate) fn score_all(&mut self, som: &Som, x: &[f64], scores: &mut Vec<f64>) {
        let n = som.len();
        self.node_range.clear();
        self.node_range
            .extend((0..n).map(|j| Range::of(som.node(j))));
        self.dots.clear();
        self.dots.extend((0..n).map(|j| dot_paired(x, som.node(j))));
        scores.clear();
        scores.extend(
            self.dots
                .iter()
                .zip(som.norms())
                .map(|(&d, &nw)| 2.0 * d - nw),
        );
    }

    /// Applies the step towards input `i` (`x`, squared norm `nx`) with
    /// step sizes `coefs`, and, if `next` is given, scores every node for
    /// that input in the same pass (each node's weights are read once
    /// while in L1).
    pub(crate) fn step(
        &mut self,
        som: &mut Som,
        (x, i, nx): (&[f64], usize, f64),
        coefs: &[f64],
        next: Option<&[f64]>,
        scores: &mut Vec<f64>,
    ) {
        let n = som.len();
        let xr = self.input_range[i];
        let x_max = xr.max_abs();
        self.next_dots.clear();
        self.next_dots.resize(n, 0.0);
        let (weights, norms, dim) = som.weights_and_norms_mut();
        for (j, &c) in coefs.iter().enumerate() {
            let w = &mut weights[j * dim..(j + 1) * dim];
            let r = self.node_range[j];
            let moves = c > 0.0
                && !r
                    .min_abs()
                    .is_some_and(|lo| provably_unchanged(c, x_max, lo, r.max_abs()));
            if moves {
                let a = 1.0 - c;
                norms[j] = a * a * norms[j] + 2.0 * a * c * self.dots[j] + c * c * nx;
                update(w, x, c);
                self.node_range[j] = r.after_step(xr, c);
            }
            if let Some(y) = next {
                self.next_dots[j] = dot_paired(y, w);
            }
        }
        if next.is_some() {
            std::mem::swap(&mut self.dots, &mut self.next_dots);
            scores.clear();
            scores.extend(
                self.dots
                    .iter()
                    .zip(norms.iter())
                    .map(|(&d, &nw)| 2.0 * d - nw),
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_provably_unchanged_update_changes_no_bit() {
        // Weights at the edges of their binades, steps just inside the
        // bound: the full update leaves every bit in place.
        let w: Vec<f64> = vec![1.0, 0.5, 1.0 - f64::EPSILON / 2.0, 3.0e-3, 0.75, 2.0];
        let x: Vec<f64> = vec![0.0, 1.0, -1.0, 1.0, -0.5, 0.0];
        let r = Range::of(&w);
        let (lo, hi) = (r.min_abs().unwrap(), r.max_abs());
        let x_max = Range::of(&x).max_abs();
        let c_edge = HALF_SPACING * lo / (4.0 * (x_max + hi));
        for c in [c_edge * 0.999, c_edge * 0.5, c_edge * 1e-3] {
            assert!(provably_unchanged(c, x_max, lo, hi));
            let mut v = w.clone();
            update(&mut v, &x, c);
            assert_eq!(v, w);
        }
        // Far above the bound the update does change the weights, and the
        // bound says so.
        let c = c_edge * 1e6;
        assert!(!provably_unchanged(c, x_max, lo, hi));
        let mut v = w.clone();
        update(&mut v, &x, c);
        assert_ne!(v, w);
    }

    #[test]
    fn a_range_around_zero_gives_no_lower_bound() {
        assert_eq!(Range::of(&[0.0, 1.0, 2.0]).min_abs(), None);
        assert_eq!(Range::of(&[-1.0, 2.0]).min_abs(), None);
        assert_eq!(Range::of(&[-3.0, -0.5]).min_abs(), Some(0.5));
        assert_eq!(Range::of(&[-3.0, -0.5]).max_abs(), 3.0);
    }

    #[test]
    fn the_range_covers_every_weight_after_any_step() {
        use rand::RngExt;
        let mut rng = rl_core::seed::Seed::root(5).rng();
        for _ in 0..200 {
            let d = rng.random_range(1..20);
            let scale = 10f64.powi(rng.random_range(-3..4));
            let mut w: Vec<f64> = (0..d)
                .map(|_| rng.random_range(-1.0..1.0) * scale)
                .collect();
            let mut r = Range::of(&w);
            for _ in 0..50 {
                let x: Vec<f64> = (0..d)
                    .map(|_| rng.random_range(-1.0..1.0) * scale)
                    .collect();
                let c = rng.random::<f64>().max(1e-300);
                update(&mut w, &x, c);
                r = r.after_step(Range::of(&x), c);
                assert!(w.iter().all(|&v| r.lo <= v && v <= r.hi), "{w:?} {r:?}");
            }
        }
        let w = [-7.0, 0.25, 3.0, -0.125, 5.0, 1.0, -2.0, 4.0, 6.0, -0.5];
        assert_eq!(Range::of(&w), Range { lo: -7.0, hi: 6.0 });
    }

    #[test]
    fn paired_dot_products_equal_the_plain_sum_to_rounding() {
        let a: Vec<f64> = (0..37).map(|i| (i as f64).sin()).collect();
        let b: Vec<f64> = (0..37).map(|i| (i as f64 * 0.7).cos()).collect();
        let plain: f64 = a.iter().zip(&b).map(|(x, y)| x * y).sum();
        assert!((dot_paired(&a, &b) - plain).abs() < 1e-12);
    }
}
