//! [`crate::Algorithm::InputSpan`]: training a cosine map without touching
//! its weight vectors at every step.
//!
//! A step sets `w_j <- (1 - c_j) w_j + c_j x_s`, so every node stays a
//! linear combination of the nodes at the start and the inputs. Keeping,
//! per node, its coefficients, its dot products `w_j . x_i` with every
//! input and its squared norm, a step costs `O(N (N + M))` instead of
//! `O(N D)`:
//!
//! - `w_j . x_i <- (1 - c) w_j . x_i + c x_s . x_i` (the input Gram matrix);
//! - `|w_j|^2 <- (1 - c)^2 |w_j|^2 + 2 c (1 - c) w_j . x_s + c^2 |x_s|^2`.
//!
//! The weights are rebuilt from the coefficients before the map grows and
//! at the end of the run.

use crate::error::Result;
use crate::growth::GrowthKind;
use crate::params::{Algorithm, Distance, Schedule, TieBreak};
use crate::som::{Plan, Som, TrainReport, dot};
use rand::RngExt;
use rl_core::seed::RlRng;

struct State {
    n: usize,
    m: usize,
    /// The node weights at the start, node after node.
    base: Vec<f64>,
    /// `d[j m + i] = w_j . x_i`.
    d: Vec<f64>,
    /// `scale[j] coef[j (n + m) + k]` is node `j`'s coefficient of vector
    /// `k`: over the `n` start nodes, then the inputs. A step multiplies
    /// all of a node's coefficients by `1 - c`, which the common factor
    /// `scale[j]` does in O(1) instead of O(n + m) (rows are rescaled to
    /// `scale = 1` before the factor could underflow).
    coef: Vec<f64>,
    scale: Vec<f64>,
    /// Whether steps use `scale` ([`Algorithm::InputSpanScaled`]) or
    /// multiply the rows (bit for bit the original form).
    scaled: bool,
}

/// Below this a row's common factor is folded into its coefficients.
const SMALLEST_SCALE: f64 = 1e-150;

impl State {
    fn new<I: AsRef<[f64]>>(som: &Som, inputs: &[I]) -> State {
        let scaled = som.params().algorithm == Algorithm::InputSpanScaled;
        let (n, m) = (som.len(), inputs.len());
        let mut d = vec![0.0; n * m];
        for j in 0..n {
            let w = som.node(j);
            for (i, x) in inputs.iter().enumerate() {
                d[j * m + i] = dot(w, x.as_ref());
            }
        }
        let mut coef = vec![0.0; n * (n + m)];
        for j in 0..n {
            coef[j * (n + m) + j] = 1.0;
        }
        State {
            n,
            m,
            base: som.weights().to_vec(),
            d,
            coef,
            scale: vec![1.0; n],
            scaled,
        }
    }

    /// Writes the weights the coefficients describe into `som`.
    fn materialise<I: AsRef<[f64]>>(&self, som: &mut Som, inputs: &[I]) {
        let dim = som.dim();
        let b = self.n + self.m;
        let mut w = vec![0.0; dim];
        for j in 0..self.n {
            w.iter_mut().for_each(|v| *v = 0.0);
            let row = &self.coef[j * b..(j + 1) * b];
            let scale = self.scale[j];
            for (k, &a) in row.iter().enumerate() {
                if a == 0.0 {
                    continue;
                }
                let a = scale * a;
                let v = if k < self.n {
                    &self.base[k * dim..(k + 1) * dim]
                } else {
                    inputs[k - self.n].as_ref()
                };
                for (o, x) in w.iter_mut().zip(v) {
                    *o += a * x;
                }
            }
            som.set_node_weights(j, &w);
        }
        som.refresh_norms();
    }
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
        let mut norms: Vec<f64> = (0..self.len())
            .map(|j| dot(self.node(j), self.node(j)))
            .collect();
        let mut st = State::new(self, inputs);
        let (iterations, per_iteration) = match (&plan, p.schedule) {
            (Plan::Fixed(order), _) => (order.len(), 1),
            (Plan::Random, Schedule::Passes) => (p.iterations, m),
            (Plan::Random, Schedule::Samples) => (p.iterations, 1),
        };
        let (mut table, mut coefs) = (Vec::new(), Vec::new());
        let (mut steps, mut growth_events) = (0, 0);
        for t in 0..iterations {
            let sigma = p.sigma_decay.at(p.sigma0, t, iterations);
            let kappa = p.kappa_decay.at(p.kappa0, t, iterations);
            let e_before = self.total_error();
            for _ in 0..per_iteration {
                let s = match plan {
                    Plan::Fixed(order) => order[t],
                    Plan::Random => rng.random_range(0..m),
                };
                let nx = g[s * m + s];
                let score = |j: usize| {
                    let nw = norms[j];
                    if nx == 0.0 || nw <= 0.0 {
                        0.0
                    } else {
                        (st.d[j * m + s] / (nx.sqrt() * nw.sqrt())).clamp(-1.0, 1.0)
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
                self.coefficients(win, sigma, kappa, &mut table, &mut coefs);
                let b = st.n + m;
                let gs = &g[s * m..(s + 1) * m];
                for (j, &c) in coefs.iter().enumerate() {
                    if c == 0.0 {
                        continue;
                    }
                    let a = 1.0 - c;
                    let drow = &mut st.d[j * m..(j + 1) * m];
                    norms[j] = a * a * norms[j] + 2.0 * a * c * drow[s] + c * c * nx;
                    for (dv, gv) in drow.iter_mut().zip(gs) {
                        *dv = a * *dv + c * gv;
                    }
                    let row = &mut st.coef[j * b..(j + 1) * b];
                    let scale = st.scale[j] * a;
                    if !st.scaled {
                        row.iter_mut().for_each(|v| *v *= a);
                        row[st.n + s] += c;
                    } else if scale < SMALLEST_SCALE {
                        row.iter_mut().for_each(|v| *v *= scale);
                        row[st.n + s] += c;
                        st.scale[j] = 1.0;
                    } else {
                        row[st.n + s] += c / scale;
                        st.scale[j] = scale;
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
                    norms = (0..self.len())
                        .map(|j| dot(self.node(j), self.node(j)))
                        .collect();
                    st = State::new(self, inputs);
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
