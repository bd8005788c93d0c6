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
//!
//! # Instruction sets
//!
//! The workspace builds for the baseline x86-64 target (SSE2, two doubles
//! per vector) and forbids `unsafe`, so it cannot call `std::arch`'s
//! runtime-detected AVX2 paths itself. Each pass over the map therefore
//! runs through [`pulp`]'s safe dispatch: the pass is inlined
//! (`#[inline(always)]`) into a function that `pulp` compiles with the
//! detected CPU's target features (AVX2 + FMA where present, else the
//! baseline). There the weight update is the same loop, which LLVM
//! vectorises 4 wide, and the next input's dot products are taken in
//! `pulp`'s 4-lane vectors, four nodes at a time ([`dots_in`]). The
//! floating-point operations and their order are fixed by the source:
//! each node's dot product keeps the eight lane accumulators of
//! [`dot_paired`] and its reduction order whatever the vector width, and
//! nothing is contracted into a fused multiply-add (which would round once
//! instead of twice; Rust never contracts `a * b + c`, and the explicit
//! vectors use separate multiplies and adds), even where FMA is enabled.
//! So every instruction set gives the same bits; the tests train under
//! each available one and compare bit for bit. The baseline path is the
//! code of before (node by node, [`dot_paired`]).
//!
//! AVX-512 (`pulp`'s `x86-v4` feature) was measured no faster on the
//! benchmark job (within 5 %: the pass is then bound by streaming the
//! 900 kB map through the cache), and it needs Rust 1.89 (the AVX-512
//! target features) against the workspace's `rust-version` 1.85, so it
//! is not enabled (docs/performance.md, som-transfer, third pass).

use crate::som::Som;
use pulp::{Simd, WithSimd};

/// `a . b` with eight accumulators summed in lane pairs `(0, 1)`,
/// `(2, 3)`, ...: the order that lets the compiler keep them in vector
/// registers without shuffling the loaded data (the crate's `dot`, whose
/// order the cosine maps' results depend on, pairs lanes `i` and `i + 4`).
/// Inlined always, so that it is compiled with the dispatched target
/// features of its caller (module doc).
#[inline(always)]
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

/// `[dot_paired(y, w_k); NB]` for the `NB` nodes `w_k` laid end to end
/// in `ws` (each of `y.len()` weights), in `S`'s vectors, with the same
/// operations in the same order for each node: accumulator lane `l`
/// (0..8) sums the products `y[8 i + l] * w_k[8 i + l]` in the order of
/// `i`, each product rounded, then added (no fused multiply-add), and the
/// eight lanes and the remainder are summed as in [`dot_paired`]. Only the
/// packing differs: the eight lanes sit in `REGS = 8 / S::F64_LANES`
/// vectors (two AVX2 vectors), and the `NB` nodes are summed in one loop.
/// Why explicit vectors: LLVM keeps [`dot_paired`] in 2-lane vectors even
/// where 4-lane ones are enabled (its cost model stops at the lane-pair
/// reduction). Why several nodes: each node's sum is a chain of `dim / 8`
/// dependent adds per lane by construction (eight lanes, fixed), so wider
/// vectors alone leave the add latency exposed; `NB` independent chains
/// hide it.
#[inline(always)]
fn dots_in<S: Simd, const REGS: usize, const NB: usize>(
    simd: S,
    y: &[f64],
    ws: &[f64],
) -> [f64; NB] {
    let dim = y.len();
    assert!(REGS * S::F64_LANES == 8 && ws.len() == NB * dim);
    let (chunks, full) = (dim / 8, dim / 8 * 8);
    // `chunks * REGS` vectors of `y` and of each node: the full 8-chunks.
    let nv = chunks * REGS;
    let yv = &S::as_simd_f64s(&y[..full]).0[..nv];
    let w: [&[f64]; NB] = std::array::from_fn(|k| &ws[k * dim..(k + 1) * dim]);
    let wv: [&[S::f64s]; NB] = std::array::from_fn(|k| &S::as_simd_f64s(&w[k][..full]).0[..nv]);
    let zero = simd.splat_f64s(0.0);
    let mut acc = [[zero; REGS]; NB];
    for i in 0..chunks {
        let yc = &yv[i * REGS..(i + 1) * REGS];
        for k in 0..NB {
            let wc = &wv[k][i * REGS..(i + 1) * REGS];
            for r in 0..REGS {
                acc[k][r] = simd.add_f64s(acc[k][r], simd.mul_f64s(yc[r], wc[r]));
            }
        }
    }
    std::array::from_fn(|k| {
        let mut lane = [0.0f64; 8];
        let (out, _) = S::as_mut_simd_f64s(&mut lane);
        out[..REGS].copy_from_slice(&acc[k]);
        let mut s = ((lane[0] + lane[2]) + (lane[4] + lane[6]))
            + ((lane[1] + lane[3]) + (lane[5] + lane[7]));
        for (a, b) in y[full..].iter().zip(&w[k][full..]) {
            s += a * b;
        }
        s
    })
}

/// [`dots_in`] for `S`'s lane count, or [`dot_paired`] node by node where
/// `S` has one lane (the baseline build, where LLVM vectorises
/// [`dot_paired`] into SSE2 pairs itself) or a lane count that does not
/// divide 8.
#[inline(always)]
fn dots_with<S: Simd, const NB: usize>(simd: S, y: &[f64], ws: &[f64]) -> [f64; NB] {
    match S::F64_LANES {
        8 => dots_in::<S, 1, NB>(simd, y, ws),
        4 => dots_in::<S, 2, NB>(simd, y, ws),
        2 => dots_in::<S, 4, NB>(simd, y, ws),
        _ => {
            let dim = y.len();
            std::array::from_fn(|k| dot_paired(y, &ws[k * dim..(k + 1) * dim]))
        }
    }
}

/// Nodes scored together by the step pass where `S` has more than one
/// lane (see [`dots_in`]): four chains cover the add latency (measured
/// with AVX-512 on the benchmark job: eight were no faster, the pass being
/// bound by streaming the map through the cache); the baseline build
/// scores node by node as before.
const BLOCK: usize = 4;

/// `2^-55`: an increment of magnitude below `2^-55 |w|` added to `w`
/// rounds back to `w` (see [`provably_unchanged`]).
const HALF_SPACING: f64 = 1.0 / (1u64 << 55) as f64;

/// The unit roundoff `2^-53`.
const UNIT_ROUNDOFF: f64 = f64::EPSILON / 2.0;

/// Bounds on one vector's elements: `lo <= v_d <= hi` for every `d`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Range {
    lo: f64,
    hi: f64,
}

impl Range {
    /// The exact range of `v` (inlined always, as [`dot_paired`]).
    #[inline(always)]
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

/// The range of every input's elements, for one run (shared by the
/// threads of a split run, module `split`).
pub(crate) struct InputRanges(Vec<Range>);

impl InputRanges {
    pub(crate) fn new<I: AsRef<[f64]>>(inputs: &[I]) -> Self {
        InputRanges(inputs.iter().map(|x| Range::of(x.as_ref())).collect())
    }
}

/// Per-run caches of the Euclidean step for a run of consecutive nodes
/// (the whole map, or one thread's part of it in a split run).
#[derive(Default)]
pub(crate) struct NodeCaches {
    /// `x . w_j` for the input being applied, and for the next one.
    dots: Vec<f64>,
    next_dots: Vec<f64>,
    /// Bounds on each node's weights (exact at the start, then widened by
    /// every step that moves the node).
    node_range: Vec<Range>,
}

/// Per-run caches of the Euclidean step.
pub(crate) struct EuclideanState {
    inputs: InputRanges,
    nodes: NodeCaches,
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
/// as before this module existed; inlined always, as [`dot_paired`]).
#[inline(always)]
fn update(w: &mut [f64], x: &[f64], c: f64) {
    for (wv, xv) in w.iter_mut().zip(x) {
        *wv += c * (xv - *wv);
    }
}

/// An instruction set a pass can be forced onto (tests only: production
/// code always takes the detected one).
#[cfg(test)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Isa {
    /// The baseline build (`pulp::Scalar`: no added target features).
    Portable,
    /// AVX2 + FMA (`pulp::x86::V3`).
    #[cfg(target_arch = "x86_64")]
    V3,
}

#[cfg(test)]
thread_local! {
    /// The instruction set this thread's passes are forced onto, if any.
    static FORCED: std::cell::Cell<Option<Isa>> = const { std::cell::Cell::new(None) };
}

/// Runs one pass under the best instruction set of this CPU (detected
/// once by `pulp`, then cached), or, in tests, under the forced one.
#[inline]
fn dispatch<Op: WithSimd>(op: Op) -> Op::Output {
    #[cfg(test)]
    if let Some(isa) = FORCED.with(std::cell::Cell::get) {
        return match isa {
            Isa::Portable => Simd::vectorize(pulp::Scalar::new(), op),
            #[cfg(target_arch = "x86_64")]
            Isa::V3 => Simd::vectorize(
                pulp::x86::V3::try_new().expect("V3 forced only where available"),
                op,
            ),
        };
    }
    pulp::Arch::new().dispatch(op)
}

/// The pass of [`EuclideanState::score_all`]: every node's exact range
/// and its dot product with `x`.
struct ScorePass<'a> {
    weights: &'a [f64],
    dim: usize,
    x: &'a [f64],
    node_range: &'a mut Vec<Range>,
    dots: &'a mut Vec<f64>,
}

impl WithSimd for ScorePass<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: Simd>(self, simd: S) {
        let ScorePass {
            weights,
            dim,
            x,
            node_range,
            dots,
        } = self;
        node_range.clear();
        node_range.extend(weights.chunks_exact(dim).map(Range::of));
        dots.clear();
        dots.extend(
            weights
                .chunks_exact(dim)
                .map(|w| dots_with::<S, 1>(simd, x, w)[0]),
        );
    }
}

/// The pass of [`EuclideanState::step`]: moves every node that the step
/// changes and, if `next` is given, takes every node's dot product with
/// the next input.
struct StepPass<'a> {
    weights: &'a mut [f64],
    norms: &'a mut [f64],
    dim: usize,
    node_range: &'a mut [Range],
    dots: &'a [f64],
    next_dots: &'a mut [f64],
    x: &'a [f64],
    xr: Range,
    nx: f64,
    coefs: &'a [f64],
    next: Option<&'a [f64]>,
}

impl WithSimd for StepPass<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: Simd>(self, simd: S) {
        let StepPass {
            weights,
            norms,
            dim,
            node_range,
            dots,
            next_dots,
            x,
            xr,
            nx,
            coefs,
            next,
        } = self;
        let x_max = xr.max_abs();
        let n = coefs.len();
        let block = if S::F64_LANES > 1 { BLOCK } else { 1 };
        let mut b = 0;
        while b < n {
            let e = (b + block).min(n);
            for j in b..e {
                let c = coefs[j];
                let r = node_range[j];
                let moves = c > 0.0
                    && !r
                        .min_abs()
                        .is_some_and(|lo| provably_unchanged(c, x_max, lo, r.max_abs()));
                if moves {
                    let a = 1.0 - c;
                    norms[j] = a * a * norms[j] + 2.0 * a * c * dots[j] + c * c * nx;
                    update(&mut weights[j * dim..(j + 1) * dim], x, c);
                    node_range[j] = r.after_step(xr, c);
                }
            }
            // The next input's dot products with the moved nodes, the
            // block's nodes summed together (each node's sum unchanged).
            if let Some(y) = next {
                let ws = &weights[b * dim..e * dim];
                if e - b == BLOCK {
                    next_dots[b..e].copy_from_slice(&dots_with::<S, BLOCK>(simd, y, ws));
                } else {
                    for (k, d) in next_dots[b..e].iter_mut().enumerate() {
                        *d = dots_with::<S, 1>(simd, y, &ws[k * dim..(k + 1) * dim])[0];
                    }
                }
            }
            b = e;
        }
    }
}

impl NodeCaches {
    /// Scores the nodes laid end to end in `weights` (squared norms
    /// `norms`) for input `x` from scratch (`scores[j] = 2 x . w_j -
    /// |w_j|^2`, larger is nearer) and takes every node's exact range
    /// (the map may have grown or been renumbered).
    pub(crate) fn score_all(
        &mut self,
        (weights, norms, dim): (&[f64], &[f64], usize),
        x: &[f64],
        scores: &mut Vec<f64>,
    ) {
        dispatch(ScorePass {
            weights,
            dim,
            x,
            node_range: &mut self.node_range,
            dots: &mut self.dots,
        });
        scores.clear();
        scores.extend(self.dots.iter().zip(norms).map(|(&d, &nw)| 2.0 * d - nw));
    }

    /// Applies the step towards input `x` (element range `xr`, squared
    /// norm `nx`) with step sizes `coefs` to the nodes in `weights` (their
    /// squared norms in `norms`), and, if `next` is given, scores every
    /// node for that input in the same pass (each node's weights are read
    /// once while in L1).
    pub(crate) fn step(
        &mut self,
        (weights, norms, dim): (&mut [f64], &mut [f64], usize),
        (x, xr, nx): (&[f64], Range, f64),
        coefs: &[f64],
        next: Option<&[f64]>,
        scores: &mut Vec<f64>,
    ) {
        let n = coefs.len();
        self.next_dots.clear();
        self.next_dots.resize(n, 0.0);
        dispatch(StepPass {
            weights: &mut weights[..n * dim],
            norms: &mut norms[..n],
            dim,
            node_range: &mut self.node_range,
            dots: &self.dots,
            next_dots: &mut self.next_dots,
            x,
            xr,
            nx,
            coefs,
            next,
        });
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

impl InputRanges {
    /// The range of input `i`.
    pub(crate) fn get(&self, i: usize) -> Range {
        self.0[i]
    }
}

impl EuclideanState {
    pub(crate) fn new<I: AsRef<[f64]>>(inputs: &[I]) -> Self {
        EuclideanState {
            inputs: InputRanges::new(inputs),
            nodes: NodeCaches::default(),
        }
    }

    /// [`NodeCaches::score_all`] over the whole map.
    pub(crate) fn score_all(&mut self, som: &Som, x: &[f64], scores: &mut Vec<f64>) {
        let n = som.len();
        let parts = (&som.weights()[..n * som.dim()], som.norms(), som.dim());
        self.nodes.score_all(parts, x, scores);
    }

    /// [`NodeCaches::step`] over the whole map, towards input `i` (`x`,
    /// squared norm `nx`).
    pub(crate) fn step(
        &mut self,
        som: &mut Som,
        (x, i, nx): (&[f64], usize, f64),
        coefs: &[f64],
        next: Option<&[f64]>,
        scores: &mut Vec<f64>,
    ) {
        let xr = self.inputs.get(i);
        self.nodes.step(
            som.weights_and_norms_mut(),
            (x, xr, nx),
            coefs,
            next,
            scores,
        );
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

    /// The instruction sets this CPU can run, the portable one first.
    fn available_isas() -> Vec<Isa> {
        #[allow(unused_mut)]
        let mut isas = vec![Isa::Portable];
        #[cfg(target_arch = "x86_64")]
        {
            if pulp::x86::V3::try_new().is_some() {
                isas.push(Isa::V3);
            }
        }
        isas
    }

    /// Runs `f` with this thread's passes forced onto `isa` (`None`: the
    /// detected one, as in production).
    fn under<R>(isa: Option<Isa>, f: impl FnOnce() -> R) -> R {
        FORCED.with(|c| c.set(isa));
        let r = f();
        FORCED.with(|c| c.set(None));
        r
    }

    fn bits(v: &[f64]) -> Vec<u64> {
        v.iter().map(|x| x.to_bits()).collect()
    }

    /// A trained map's weights and total error, as bits.
    fn trained_bits(som: &Som, report: &crate::som::TrainReport) -> (Vec<u64>, u64) {
        (bits(som.weights()), report.total_error.to_bits())
    }

    /// One pass of the benchmark epoch job, cut to `samples` draws (and
    /// to dimension `dim`): constant sigma and rate, random order.
    fn epoch_job(samples: usize, dim: usize, cutoff: f64) -> (Vec<u64>, u64) {
        use crate::params::{Decay, Schedule, SomParams};
        use rand::RngExt;
        let mut rng = rl_core::seed::Seed::root(7).child("epoch").rng();
        let data: Vec<Vec<f64>> = (0..samples)
            .map(|_| (0..dim).map(|_| rng.random::<f64>()).collect())
            .collect();
        let w0: Vec<f64> = (0..25 * 15 * dim).map(|_| rng.random::<f64>()).collect();
        let mut p = SomParams::minisom(1.0, 0.5, 1).unwrap();
        p.schedule = Schedule::Passes;
        p.sigma_decay = Decay::Constant;
        p.kappa_decay = Decay::Constant;
        p.cutoff = cutoff;
        let mut som = Som::from_weights(25, 15, dim, w0, p).unwrap();
        let report = som
            .train(&data, &mut rl_core::seed::Seed::root(2).rng())
            .unwrap();
        assert_eq!(report.steps, samples);
        trained_bits(&som, &report)
    }

    /// A Euclidean map that grows (the thesis's square growth), so the
    /// passes also run after the map is renumbered (`score_all`).
    fn growing_job() -> (Vec<u64>, u64, usize) {
        use crate::growth::GrowthKind;
        use crate::params::{Algorithm, SomParams};
        use rand::RngExt;
        let mut rng = rl_core::seed::Seed::root(11).rng();
        let dim = 13;
        let data: Vec<Vec<f64>> = (0..40)
            .map(|_| (0..dim).map(|_| rng.random_range(-2.0..2.0)).collect())
            .collect();
        let w0: Vec<f64> = (0..4 * dim).map(|_| rng.random::<f64>()).collect();
        let mut p = SomParams::minisom(1.0, 0.5, 600).unwrap();
        p.growth = GrowthKind::author_square();
        p.max_nodes = 36;
        p.algorithm = Algorithm::Direct;
        let mut som = Som::from_weights(2, 2, dim, w0, p).unwrap();
        let report = som
            .train(&data, &mut rl_core::seed::Seed::root(3).rng())
            .unwrap();
        let (w, e) = trained_bits(&som, &report);
        (w, e, report.growth_events)
    }

    /// Every score the passes produce (and the final weights and norm
    /// cache) for `steps` raw steps of a `rows x cols` map of dimension
    /// `dim`, as bits. Unlike the trained weights, which depend on the
    /// scores only through the winners, this sees a difference of one ulp
    /// in any dot product.
    fn raw_pass_bits(rows: usize, cols: usize, dim: usize, steps: usize) -> Vec<u64> {
        use crate::params::SomParams;
        use rand::RngExt;
        let mut rng = rl_core::seed::Seed::root(13).rng();
        let data: Vec<Vec<f64>> = (0..50)
            .map(|_| (0..dim).map(|_| rng.random_range(-1.0..1.0)).collect())
            .collect();
        let nx: Vec<f64> = data.iter().map(|x| dot_paired(x, x)).collect();
        let n = rows * cols;
        let w0: Vec<f64> = (0..n * dim).map(|_| rng.random::<f64>()).collect();
        let p = SomParams::minisom(1.0, 0.5, 1).unwrap();
        let mut som = Som::from_weights(rows, cols, dim, w0, p).unwrap();
        som.refresh_norms();
        let mut state = EuclideanState::new(&data);
        let mut scores = Vec::new();
        state.score_all(&som, &data[0], &mut scores);
        let mut out = bits(&scores);
        for t in 0..steps {
            let i = t % data.len();
            // The nearest node by the pass's own scores, and Gaussian step
            // sizes around it (many far below the weights' rounding).
            let win = (0..n).fold(0, |b, j| if scores[j] > scores[b] { j } else { b });
            let (wr, wc) = (win / cols, win % cols);
            let coefs: Vec<f64> = (0..n)
                .map(|j| {
                    let (dr, dc) = ((j / cols).abs_diff(wr), (j % cols).abs_diff(wc));
                    0.5 * (-((dr * dr + dc * dc) as f64) / 2.0).exp()
                })
                .collect();
            let next = (t + 1 < steps).then(|| data[(t + 1) % data.len()].as_slice());
            state.step(&mut som, (&data[i], i, nx[i]), &coefs, next, &mut scores);
            out.extend(bits(&scores));
        }
        out.extend(bits(som.weights()));
        out.extend(bits(som.norms()));
        out
    }

    #[test]
    fn every_instruction_set_scores_with_the_same_bits() {
        let isas = available_isas();
        // Dimensions with and without a remainder after the 8-chunks, and
        // node counts with and without a partial block.
        for (rows, cols, dim) in [(6, 5, 300), (7, 5, 37), (3, 3, 5), (5, 4, 64)] {
            let detected = under(None, || raw_pass_bits(rows, cols, dim, 60));
            for &isa in &isas {
                let forced = under(Some(isa), || raw_pass_bits(rows, cols, dim, 60));
                assert!(
                    forced == detected,
                    "{isa:?} differs from the detected path ({rows} x {cols}, dim {dim})"
                );
            }
        }
    }

    #[test]
    fn every_instruction_set_trains_the_same_bits() {
        let isas = available_isas();
        eprintln!("instruction sets compared: {isas:?}");
        // The benchmark job (dimension 300 = 37 x 8 + 4: full chunks and a
        // remainder), with and without the cutoff, and an odd dimension.
        for (samples, dim, cutoff) in [(500, 300, 0.0), (500, 300, 1e-12), (400, 37, 0.0)] {
            let detected = under(None, || epoch_job(samples, dim, cutoff));
            for &isa in &isas {
                let forced = under(Some(isa), || epoch_job(samples, dim, cutoff));
                assert!(
                    forced == detected,
                    "{isa:?} differs from the detected path ({samples} x {dim}, cutoff {cutoff})"
                );
            }
        }
        let detected = under(None, growing_job);
        assert!(detected.2 > 0, "the map grew, so renumbered passes ran");
        for &isa in &isas {
            assert!(
                under(Some(isa), growing_job) == detected,
                "{isa:?} differs (growth)"
            );
        }
    }

    #[test]
    fn every_instruction_set_matches_minisom_with_the_same_bits() {
        use crate::params::SomParams;
        #[derive(serde::Deserialize)]
        struct Fixture {
            rows: usize,
            cols: usize,
            dim: usize,
            sigma: f64,
            learning_rate: f64,
            iterations: usize,
            data: Vec<Vec<f64>>,
            initial_weights: Vec<f64>,
            final_weights: Vec<f64>,
        }
        let f: Fixture =
            serde_json::from_str(include_str!("../fixtures/minisom_parity.json")).unwrap();
        let run = || {
            let p = SomParams::minisom(f.sigma, f.learning_rate, f.iterations).unwrap();
            let mut som =
                Som::from_weights(f.rows, f.cols, f.dim, f.initial_weights.clone(), p).unwrap();
            let order: Vec<usize> = (0..f.iterations).map(|t| t % f.data.len()).collect();
            let report = som
                .train_in_order(&f.data, &order, &mut rl_core::seed::Seed::root(0).rng())
                .unwrap();
            (som, report)
        };
        let (som, report) = under(None, run);
        let worst = som
            .weights()
            .iter()
            .zip(&f.final_weights)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(worst < 1e-9, "max |ours - MiniSom| = {worst:e}");
        let detected = trained_bits(&som, &report);
        for isa in available_isas() {
            let (som, report) = under(Some(isa), run);
            assert!(
                trained_bits(&som, &report) == detected,
                "{isa:?} differs (MiniSom fixture)"
            );
        }
    }

    #[test]
    fn paired_dot_products_equal_the_plain_sum_to_rounding() {
        let a: Vec<f64> = (0..37).map(|i| (i as f64).sin()).collect();
        let b: Vec<f64> = (0..37).map(|i| (i as f64 * 0.7).cos()).collect();
        let plain: f64 = a.iter().zip(&b).map(|(x, y)| x * y).sum();
        assert!((dot_paired(&a, &b) - plain).abs() < 1e-12);
    }
}
