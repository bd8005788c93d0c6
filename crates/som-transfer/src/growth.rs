//! Growth rules behind one trait, [`Growth`]: the thesis's square growth
//! (eq. 5.3, `N' = (sqrt N + 1)^2`) and Alahakoon et al.'s GSOM growth from
//! boundary nodes (IEEE TNN 11(3), 2000).

use crate::error::Result;
use crate::som::{Coord, Som};
use rl_core::ParamError;
use serde::{Deserialize, Serialize};

/// A rule that decides when and how a map grows during training. Both
/// hooks default to "no growth"; each returns whether the map grew.
///
/// A rule of your own, which adds one column at the east edge once:
///
/// ```
/// use som_transfer::{Growth, Som, SomParams, SomError, GrowthKind};
/// use rl_core::seed::Seed;
///
/// struct OneColumn;
/// impl Growth for OneColumn {
///     fn after_iteration(&self, som: &mut Som, _e_before: f64) -> Result<bool, SomError> {
///         let (_, _, r1, c1) = som.bounds();
///         if c1 > 0 { return Ok(false); }
///         for r in 0..=r1 {
///             let w = som.node(som.node_at((r, c1)).unwrap()).to_vec();
///             som.push_node((r, c1 + 1), &w, 0.0)?;
///         }
///         Ok(true)
///     }
/// }
/// let mut p = SomParams::author();
/// p.iterations = 3;
/// p.growth = GrowthKind::Off;
/// let mut rng = Seed::root(3).rng();
/// let mut som = Som::random(2, 1, 4, p, &mut rng)?;
/// let report = som.train_with(&[vec![1.0, 0.0, 0.0, 0.0]], &OneColumn, &mut rng)?;
/// assert_eq!((report.growth_events, som.len()), (1, 4));
/// # Ok::<(), SomError>(())
/// ```
pub trait Growth {
    /// Called after every step, once the winner's error has been added.
    fn after_step(&self, som: &mut Som, winner: usize) -> Result<bool> {
        let _ = (som, winner);
        Ok(false)
    }

    /// Called after every iteration with the total error `E` before it.
    fn after_iteration(&self, som: &mut Som, total_error_before: f64) -> Result<bool> {
        let _ = (som, total_error_before);
        Ok(false)
    }
}

/// The error a node spawned by square growth starts with.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum NewNodeError {
    /// 0 (the author's code: `errs=[errs zeros(sqrt(nsom),1)]`).
    Zero,
    /// The mean of the old errors (Algorithm 6, line 15, as printed).
    Mean,
}

/// The thesis's growth rule: after an iteration `k`, grow if
/// `(E_k - E_{k-1}) / N > G_T` (eq. 5.3, Algorithm 6 line 14), by one
/// column to the east and one row to the south ([`Som::grow_square`]).
/// The map stops growing at [`crate::SomParams::max_nodes`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SquareGrowth {
    threshold: f64,
    new_error: NewNodeError,
}

impl SquareGrowth {
    /// Square growth with threshold `G_T` (finite, > 0).
    ///
    /// ```
    /// use som_transfer::{NewNodeError, SquareGrowth};
    /// assert_eq!(SquareGrowth::new(0.3, NewNodeError::Zero)?.threshold(), 0.3);
    /// assert!(SquareGrowth::new(-1.0, NewNodeError::Zero).is_err());
    /// # Ok::<(), rl_core::ParamError>(())
    /// ```
    pub fn new(threshold: f64, new_error: NewNodeError) -> Result<Self, ParamError> {
        check_positive("growth threshold G_T", threshold)?;
        Ok(SquareGrowth {
            threshold,
            new_error,
        })
    }

    /// `G_T`.
    pub fn threshold(&self) -> f64 {
        self.threshold
    }

    /// Whether eq. 5.3 fires for a map of `nodes` nodes whose total error
    /// went from `before` to `after`.
    ///
    /// ```
    /// use som_transfer::{NewNodeError, SquareGrowth};
    /// let g = SquareGrowth::new(0.3, NewNodeError::Zero)?;
    /// assert!(g.fires(4, 1.0, 2.3));   // 1.3 / 4 > 0.3
    /// assert!(!g.fires(4, 1.0, 2.0));  // 1.0 / 4 < 0.3
    /// # Ok::<(), rl_core::ParamError>(())
    /// ```
    pub fn fires(&self, nodes: usize, before: f64, after: f64) -> bool {
        (after - before) / nodes as f64 > self.threshold
    }
}

impl SquareGrowth {
    /// Whether [`Growth::after_iteration`] would grow `som` now.
    pub(crate) fn would_grow(&self, som: &Som, total_error_before: f64) -> bool {
        let n = som.len();
        let s = n.isqrt() + 1;
        self.fires(n, total_error_before, som.total_error()) && s * s <= som.params().max_nodes
    }
}

impl Growth for SquareGrowth {
    fn after_iteration(&self, som: &mut Som, total_error_before: f64) -> Result<bool> {
        let n = som.len();
        if !self.would_grow(som, total_error_before) {
            return Ok(false);
        }
        let e = match self.new_error {
            NewNodeError::Zero => 0.0,
            NewNodeError::Mean => som.total_error() / n as f64,
        };
        som.grow_square(e)?;
        Ok(true)
    }
}

/// Alahakoon, Halgamuge and Srinivasan's GSOM growth (2000): when a
/// winner's accumulated error exceeds `GT`, a boundary winner spawns a node
/// at every free 4-neighbour position, while an interior winner's error is
/// halved to `GT / 2` and each 4-neighbour's error grows by `FD` times
/// itself (error distribution). A new node's weights follow the paper's
/// rules: `(w1 + w2) / 2` if it falls between the parent `w1` and a node
/// `w2` beyond it; else `2 w1 - w2` with `w2` the parent's neighbour on the
/// opposite side, else with any other neighbour of the parent; else the
/// midpoint of the map's weight range. The parent's error is reset to 0
/// after it spawns (the paper leaves this open). The map stops growing at
/// [`crate::SomParams::max_nodes`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GsomGrowth {
    threshold: f64,
    distribution: f64,
}

impl GsomGrowth {
    /// GSOM growth with growth threshold `GT` (finite, > 0) and factor of
    /// distribution `FD` in (0, 1).
    ///
    /// ```
    /// use som_transfer::GsomGrowth;
    /// let g = GsomGrowth::new(0.5, 0.5)?;
    /// assert_eq!(g.threshold(), 0.5);
    /// assert!(GsomGrowth::new(0.5, 1.0).is_err());
    /// # Ok::<(), rl_core::ParamError>(())
    /// ```
    pub fn new(threshold: f64, distribution: f64) -> Result<Self, ParamError> {
        check_positive("GSOM growth threshold GT", threshold)?;
        if !(distribution > 0.0 && distribution < 1.0) {
            return Err(ParamError::OutOfRange {
                name: "GSOM factor of distribution FD",
                range: "(0, 1)",
                value: distribution,
            });
        }
        Ok(GsomGrowth {
            threshold,
            distribution,
        })
    }

    /// The paper's threshold from a spread factor `SF` in (0, 1):
    /// `GT = -D ln SF` for inputs of dimension `D`.
    ///
    /// ```
    /// use som_transfer::GsomGrowth;
    /// let g = GsomGrowth::from_spread_factor(4, (-0.25f64).exp(), 0.5)?;
    /// assert!((g.threshold() - 1.0).abs() < 1e-12);
    /// assert!(GsomGrowth::from_spread_factor(4, 1.0, 0.5).is_err());
    /// # Ok::<(), rl_core::ParamError>(())
    /// ```
    pub fn from_spread_factor(
        dim: usize,
        spread: f64,
        distribution: f64,
    ) -> Result<Self, ParamError> {
        if !(spread > 0.0 && spread < 1.0) {
            return Err(ParamError::OutOfRange {
                name: "GSOM spread factor SF",
                range: "(0, 1)",
                value: spread,
            });
        }
        GsomGrowth::new(-(dim as f64) * spread.ln(), distribution)
    }

    /// `GT`.
    pub fn threshold(&self) -> f64 {
        self.threshold
    }

    /// `FD`.
    pub fn distribution(&self) -> f64 {
        self.distribution
    }
}

const FOUR: [Coord; 4] = [(-1, 0), (1, 0), (0, -1), (0, 1)];

fn add(a: Coord, b: Coord) -> Coord {
    (a.0 + b.0, a.1 + b.1)
}

impl Growth for GsomGrowth {
    fn after_step(&self, som: &mut Som, winner: usize) -> Result<bool> {
        if som.errors()[winner] <= self.threshold {
            return Ok(false);
        }
        let at = som.coord(winner);
        let free: Vec<Coord> = FOUR
            .iter()
            .map(|&d| add(at, d))
            .filter(|&q| som.node_at(q).is_none())
            .collect();
        if free.is_empty() {
            som.errors_mut()[winner] = self.threshold / 2.0;
            for d in FOUR {
                if let Some(k) = som.node_at(add(at, d)) {
                    som.errors_mut()[k] *= 1.0 + self.distribution;
                }
            }
            return Ok(false);
        }
        if som.len() + free.len() > som.params().max_nodes {
            return Ok(false);
        }
        let w1 = som.node(winner).to_vec();
        let mut new = Vec::with_capacity(free.len());
        for q in &free {
            let dir = (q.0 - at.0, q.1 - at.1);
            let beyond = som.node_at(add(*q, dir));
            let opposite = som.node_at((at.0 - dir.0, at.1 - dir.1));
            let other = FOUR
                .iter()
                .filter(|&&d| d != dir && d != (-dir.0, -dir.1))
                .find_map(|&d| som.node_at(add(at, d)));
            let w: Vec<f64> = if let Some(b) = beyond {
                w1.iter()
                    .zip(som.node(b))
                    .map(|(a, b)| (a + b) / 2.0)
                    .collect()
            } else if let Some(k) = opposite.or(other) {
                w1.iter()
                    .zip(som.node(k))
                    .map(|(a, b)| 2.0 * a - b)
                    .collect()
            } else {
                let (lo, hi) = som
                    .weights()
                    .iter()
                    .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &x| {
                        (l.min(x), h.max(x))
                    });
                vec![(lo + hi) / 2.0; som.dim()]
            };
            new.push(w);
        }
        for (q, w) in free.into_iter().zip(new) {
            som.push_node(q, &w, 0.0)?;
        }
        som.errors_mut()[winner] = 0.0;
        Ok(true)
    }
}

/// A map's growth rule, stored with its parameters (so a saved map keeps
/// its rule). It dispatches to the rule's [`Growth`] implementation.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum GrowthKind {
    /// A fixed map.
    Off,
    /// The thesis's square growth.
    Square(SquareGrowth),
    /// GSOM growth from boundary nodes.
    Gsom(GsomGrowth),
}

impl GrowthKind {
    /// Whether this rule could still add a node to `som`. `false` means
    /// the map's node count is final under this rule: square growth needs
    /// room for the next square within [`crate::SomParams::max_nodes`],
    /// GSOM growth room for one more node. A caller that only counts nodes
    /// (F5.9) can stop training such a map without changing the count.
    ///
    /// ```
    /// use som_transfer::{GrowthKind, Som, SomParams};
    /// let mut p = SomParams::author();
    /// p.max_nodes = 9;
    /// let som = Som::from_weights(2, 2, 1, vec![1.0; 4], p)?;
    /// assert!(GrowthKind::author_square().can_grow(&som)); // 9 fits
    /// let som = Som::from_weights(3, 3, 1, vec![1.0; 9], p)?;
    /// assert!(!GrowthKind::author_square().can_grow(&som)); // 16 does not
    /// assert!(!GrowthKind::Off.can_grow(&som));
    /// # Ok::<(), som_transfer::SomError>(())
    /// ```
    pub fn can_grow(&self, som: &Som) -> bool {
        let (n, max) = (som.len(), som.params().max_nodes);
        match self {
            GrowthKind::Off => false,
            // As `SquareGrowth::would_grow`: the next side is isqrt(N) + 1.
            GrowthKind::Square(_) => (n.isqrt() + 1).pow(2) <= max,
            GrowthKind::Gsom(_) => n < max,
        }
    }

    /// Square growth as the author's code runs it: `G_T = 0.3`, new errors 0.
    pub fn author_square() -> Self {
        GrowthKind::Square(SquareGrowth {
            threshold: 0.3,
            new_error: NewNodeError::Zero,
        })
    }

    /// Square growth as Algorithm 6 prints it: `G_T = 0.3`, new errors at
    /// the mean of the old ones.
    pub fn thesis_square() -> Self {
        GrowthKind::Square(SquareGrowth {
            threshold: 0.3,
            new_error: NewNodeError::Mean,
        })
    }

    /// Re-checks the rule's parameters (a deserialised rule bypassed its
    /// constructor).
    pub fn check(&self) -> Result<()> {
        match *self {
            GrowthKind::Off => {}
            GrowthKind::Square(g) => {
                SquareGrowth::new(g.threshold, g.new_error)?;
            }
            GrowthKind::Gsom(g) => {
                GsomGrowth::new(g.threshold, g.distribution)?;
            }
        }
        Ok(())
    }
}

impl Growth for GrowthKind {
    fn after_step(&self, som: &mut Som, winner: usize) -> Result<bool> {
        match self {
            GrowthKind::Off | GrowthKind::Square(_) => Ok(false),
            GrowthKind::Gsom(g) => g.after_step(som, winner),
        }
    }

    fn after_iteration(&self, som: &mut Som, total_error_before: f64) -> Result<bool> {
        match self {
            GrowthKind::Off | GrowthKind::Gsom(_) => Ok(false),
            GrowthKind::Square(g) => g.after_iteration(som, total_error_before),
        }
    }
}

fn check_positive(name: &'static str, value: f64) -> Result<f64, ParamError> {
    if !value.is_finite() {
        Err(ParamError::NotFinite { name, value })
    } else if value <= 0.0 {
        Err(ParamError::OutOfRange {
            name,
            range: "(0, inf)",
            value,
        })
    } else {
        Ok(value)
    }
}
