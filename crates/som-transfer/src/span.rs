//! [`crate::Algorithm::InputSpan`]: training a cosine map without touching
//! its weight vectors at every step.
//!
//! A step sets `w_j <- (1 - c_j) w_j + c_j x_s`, so every node stays a
//! linear combination of the nodes at the start and the inputs. Keeping,
//! per node, its coefficients, its dot products `w_j . x_i` with every
//! input and its squared norm, a step costs `O(N M)` instead of `O(N D)`
//! (the estimate of [`Algorithm::Auto`] still counts the `O(N (N + M))`
//! of the full coefficient rows this form once stored, so that it picks
//! the same form as before for every map and its results do not change):
//!
//! - `w_j . x_i <- (1 - c) w_j . x_i + c x_s . x_i` (the input Gram matrix);
//! - `|w_j|^2 <- (1 - c)^2 |w_j|^2 + 2 c (1 - c) w_j . x_s + c^2 |x_s|^2`.
//!
//! The weights are rebuilt from the coefficients before the map grows and
//! at the end of the run.

use crate::error::Result;
use crate::growth::GrowthKind;
use crate::params::{Algorithm, Distance, Schedule, TieBreak};
use crate::som::{NeighbourTable, Plan, Som, TrainReport, dot};
use rand::RngExt;
use rl_core::seed::RlRng;

struct State {
    n: usize,
    m: usize,
    /// The node weights at the start, node after node.
    base: Vec<f64>,
    /// `d[j m + i] = w_j . x_i`.
    d: Vec<f64>,
    /// `scale[j] diag[j]` is node `j`'s coefficient of its own start
    /// vector. Its coefficients of the other start nodes are 0 and stay 0
    /// (a step multiplies them by `1 - c`, and `0 (1 - c) = 0`), so they
    /// are not stored: a step costs `O(m)` per node instead of `O(n + m)`,
    /// with the same numbers in the entries that are kept.
    diag: Vec<f64>,
    /// `scale[j] coef[j m + i]` is node `j`'s coefficient of input `i`. A
    /// step multiplies all of a node's coefficients by `1 - c`, which the
    /// common factor `scale[j]` does in O(1) instead of O(m) (rows are
    /// rescaled to `scale = 1` before the factor could underflow).
    coef: Vec<f64>,
    scale: Vec<f64>,
    /// Whether steps use `scale` ([`Algorithm::InputSpanScaled`]) or
    /// multiply the rows (bit for bit the original form).
    scaled: bool,
}

/// Below this a row's common factor is folded into its coefficients.
const SMALLEST_SCALE: f64 = 1e-150;

impl State {
    /// The state at the start of a run, or after growth. `g` is the inputs'
    /// Gram matrix. A node whose weights equal input `j`'s bit for bit (a
    /// knowledge-base addition trains the map on its own nodes, so node `j`
    /// is input `j` at the start) takes its dot products from row `j` of
    /// `g`: `w_j . x_i = x_j . x_i`, the same products summed in the same
    /// order (`x y = y x` exactly), so the same bits, without the `O(m D)`
    /// dot products.
    fn new<I: AsRef<[f64]>>(som: &Som, inputs: &[I], g: &[f64]) -> State {
        let (n, m) = (som.len(), inputs.len());
        let mut d = vec![0.0; n * m];
        for j in 0..n {
            let w = som.node(j);
            let row = &mut d[j * m..(j + 1) * m];
            if j < m && same_bits(w, inputs[j].as_ref()) {
                row.copy_from_slice(&g[j * m..(j + 1) * m]);
            } else {
                for (v, x) in row.iter_mut().zip(inputs) {
                    *v = dot(w, x.as_ref());
                }
            }
        }
        State {
            n,
            m,
            base: som.weights().to_vec(),
            d,
            diag: vec![1.0; n],
            coef: vec![0.0; n * m],
            scale: vec![1.0; n],
            scaled: som.params().algorithm == Algorithm::InputSpanScaled,
        }
    }

    /// Writes the weights the coefficients describe into `som`: for each
    /// node, its own start vector first, then the inputs in order, each
    /// non-zero coefficient times its vector added to a zero vector (the
    /// order of the original full-row form, whose other start-node
    /// coefficients were zeros and skipped).
    fn materialise<I: AsRef<[f64]>>(&self, som: &mut Som, inputs: &[I]) {
        let dim = som.dim();
        let m = self.m;
        let mut w = vec![0.0; dim];
        for j in 0..self.n {
            w.iter_mut().for_each(|v| *v = 0.0);
            let scale = self.scale[j];
            let own = (self.diag[j], &self.base[j * dim..(j + 1) * dim]);
            let row = &self.coef[j * m..(j + 1) * m];
            let terms =
                std::iter::once(own).chain(row.iter().zip(inputs).map(|(&a, x)| (a, x.as_ref())));
            for (a, v) in terms {
                if a == 0.0 {
                    continue;
                }
                let a = scale * a;
                for (o, x) in w.iter_mut().zip(v) {
                    *o += a * x;
                }
            }
            som.set_node_weights(j, &w);
        }
        som.refresh_norms();
    }
}

/// Whether two vectors are equal bit for bit.
fn same_bits(a: &[f64], b: &[f64]) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits())
}

impl Som {
    /// Whether [`Algorithm::InputSpan`] is used for `m` inputs.
    pub(crate) fn span_applies(&self, m: usize) -> bool {
        let p = self.params();
        if p.distance != Distance::Cosine || matches!(p.growth, GrowthKind::Gsom(_)) {
            return false;
        }
        match p.algorithm {
            Algorithm::Direct => false,
            Algorithm::InputSpan | Algorithm::InputSpanScaled => true,
            Algorithm::Auto => {
                let (n, d) = (self.len() as f64, self.dim() as f64);
                let m = m as f64;
                let steps = p.iterations as f64
                    * match p.schedule {
                        Schedule::Passes => m,
                        Schedule::Samples => 1.0,
                    };
                let setup = d * (n * m + n * (n + m));
                let span = setup + steps * n * (2.0 * m + n);
                let direct = steps * 2.0 * n * d;
                span < direct
            }
        }
    }

    pub(crate) fn run_span<I: AsRef<[f64]>>(
        &mut self,
        inputs: &[I],
        plan: Plan<'_>,
        rng: &mut RlRng,
    ) -> Result<TrainReport> {
        let p = *self.params();
        let m = inputs.len();
        let mut g = vec![0.0; m * m];
        for a in 0..m {
            for b in a..m {
                let v = dot(inputs[a].as_ref(), inputs[b].as_ref());
                g[a * m + b] = v;
                g[b * m + a] = v;
            }
        }
        let nodes_before = self.len();
        self.errors_mut().iter_mut().for_each(|e| *e = 0.0);
        self.refresh_norms();
        // `|w_j|^2` as `dot(w_j, w_j)`: the cache just refreshed.
        let mut norms: Vec<f64> = self.norms().to_vec();
        let mut st = State::new(self, inputs, &g);
        let (iterations, per_iteration) = match (&plan, p.schedule) {
            (Plan::Fixed(order), _) => (order.len(), 1),
            (Plan::Random, Schedule::Passes) => (p.iterations, m),
            (Plan::Random, Schedule::Samples) => (p.iterations, 1),
        };
        let (mut table, mut coefs) = (NeighbourTable::default(), Vec::new());
        let (mut steps, mut growth_events) = (0, 0);
        for t in 0..iterations {
            let sigma = p.sigma_decay.at(p.sigma0, t, iterations);
            let kappa = p.kappa_decay.at(p.kappa0, t, iterations);
            // Once kappa has underflowed to 0 every coefficient is 0 and a
            // step only draws, picks the winner and adds its error: the
            // update below would skip every node.
            let frozen = Som::no_step_moves(sigma, kappa);
            let e_before = self.total_error();
            for _ in 0..per_iteration {
                let s = match plan {
                    Plan::Fixed(order) => order[t],
                    Plan::Random => rng.random_range(0..m),
                };
                let nx = g[s * m + s];
                let sx = nx.sqrt();
                let score = |j: usize| {
                    let nw = norms[j];
                    if nx == 0.0 || nw <= 0.0 {
                        0.0
                    } else {
                        (st.d[j * m + s] / (sx * nw.sqrt())).clamp(-1.0, 1.0)
                    }
                };
                let mut best = (0, f64::NEG_INFINITY);
                let mut ties = 0u32;
                for j in 0..st.n {
                    let c = score(j);
                    if c > best.1 {
                        best = (j, c);
                        ties = 1;
                    } else if c == best.1 && p.tie_break == TieBreak::Random {
                        ties += 1;
                        if rng.random_range(0..ties) == 0 {
                            best.0 = j;
                        }
                    }
                }
                let (win, cos) = best;
                self.errors_mut()[win] += 1.0 - cos;
                if frozen {
                    steps += 1;
                    continue;
                }
                self.coefficients(win, sigma, kappa, &mut table, &mut coefs);
                let gs = &g[s * m..(s + 1) * m];
                for (j, &c) in coefs.iter().enumerate() {
                    if c == 0.0 {
                        continue;
                    }
                    let a = 1.0 - c;
                    let drow = &mut st.d[j * m..(j + 1) * m];
                    norms[j] = a * a * norms[j] + 2.0 * a * c * drow[s] + c * c * nx;
                    let row = &mut st.coef[j * m..(j + 1) * m];
                    let scale = st.scale[j] * a;
                    if !st.scaled {
                        // One pass over the node's dot products and
                        // coefficients (both indexed by input).
                        for ((dv, gv), v) in drow.iter_mut().zip(gs).zip(row.iter_mut()) {
                            *dv = a * *dv + c * gv;
                            *v *= a;
                        }
                        st.diag[j] *= a;
                        row[s] += c;
                    } else {
                        for (dv, gv) in drow.iter_mut().zip(gs) {
                            *dv = a * *dv + c * gv;
                        }
                        if scale < SMALLEST_SCALE {
                            row.iter_mut().for_each(|v| *v *= scale);
                            st.diag[j] *= scale;
                            row[s] += c;
                            st.scale[j] = 1.0;
                        } else {
                            row[s] += c / scale;
                            st.scale[j] = scale;
                        }
                    }
                }
                steps += 1;
            }
            if let GrowthKind::Square(rule) = p.growth {
                if rule.would_grow(self, e_before) {
                    st.materialise(self, inputs);
                    if crate::growth::Growth::after_iteration(&rule, self, e_before)? {
                        growth_events += 1;
                    }
                    // The growth step refreshed the cache.
                    norms = self.norms().to_vec();
                    st = State::new(self, inputs, &g);
                }
            }
        }
        st.materialise(self, inputs);
        Ok(TrainReport {
            iterations,
            steps,
            growth_events,
            nodes_before,
            nodes_after: self.len(),
            total_error: self.total_error(),
        })
    }
}
