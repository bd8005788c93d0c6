//! The map's hyperparameters, checked when a map is built, re-parameterised
//! or loaded (a [`crate::Som`] never holds unchecked parameters).
//!
//! Two presets: [`SomParams::author`] (the default; the facts of the
//! author's MATLAB code, `GSOM_add_new.m`) and [`SomParams::thesis_text`]
//! (Algorithm 6 and section 5.4.1 read literally). Where they differ, each
//! field's documentation says which is which.

use crate::error::{Result, SomError};
use crate::growth::GrowthKind;
use rl_core::ParamError;
use rl_core::params::{StepSize, nonzero};
use serde::{Deserialize, Serialize};

/// How an input is compared with a node.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Distance {
    /// Cosine similarity (eq. 5.1): the winner is the node of highest
    /// cosine, and a step adds `1 - cos` to the winner's error (eq. 5.2).
    /// The thesis's choice.
    Cosine,
    /// Euclidean distance: the winner is the nearest node, and a step adds
    /// the squared distance to its error (Alahakoon et al. 2000). MiniSom's
    /// default.
    Euclidean,
}

/// The neighbourhood `h(d)` of a node at grid distance `d` from the winner.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Neighbourhood {
    /// `exp(-d^2 / (2 sigma^2))`: the author's code (`GSOM_add_new.m`,
    /// `hji=exp(-(dji^2)/(2*(Z^2)))`) and MiniSom's Gaussian.
    GaussianSquared,
    /// `exp(-d / (2 sigma^2))`: Algorithm 6 as printed.
    GaussianLinear,
}

/// How sigma or kappa decays with the iteration index `t` (from 0) of a
/// training run of `T` iterations.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Decay {
    /// `x0 exp(-t / tau)` (Algorithm 6; the author's code).
    Exponential {
        /// The time constant, in iterations (finite, > 0).
        tau: f64,
    },
    /// `x0 / (1 + t / (T / 2))`: MiniSom's `asymptotic_decay`.
    Asymptotic,
    /// `x0` throughout.
    Constant,
}

impl Decay {
    /// The decayed value of `x0` at iteration `t` of `total`.
    ///
    /// ```
    /// use som_transfer::Decay;
    /// assert_eq!(Decay::Constant.at(0.5, 7, 10), 0.5);
    /// assert_eq!(Decay::Asymptotic.at(0.5, 5, 10), 0.25);
    /// assert!((Decay::Exponential { tau: 2.0 }.at(1.0, 2, 10) - (-1.0f64).exp()).abs() < 1e-15);
    /// ```
    pub fn at(self, x0: f64, t: usize, total: usize) -> f64 {
        match self {
            Decay::Exponential { tau } => x0 * (-(t as f64) / tau).exp(),
            Decay::Asymptotic => x0 / (1.0 + t as f64 / (total as f64 / 2.0)),
            Decay::Constant => x0,
        }
    }

    fn check(self, name: &'static str) -> Result<()> {
        if let Decay::Exponential { tau } = self {
            positive(name, tau)?;
        }
        Ok(())
    }
}

/// What one training iteration is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Schedule {
    /// One pass of `M` draws with replacement from the `M` inputs, sigma
    /// and kappa fixed within the pass, growth checked after the pass (the
    /// author's code: `for n=1:p.SOM_iter`, `for ii=1:s_x(2)`,
    /// `i=randi(s_x(2))`).
    Passes,
    /// One random input per iteration, growth checked after every
    /// iteration (Algorithm 6 as printed).
    Samples,
}

/// Which of several equally good nodes wins.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum TieBreak {
    /// Uniformly at random among the tied nodes (the author's code:
    /// `a=a(randi(length(a)))`).
    Random,
    /// The tied node of lowest index (MiniSom's `argmin`).
    First,
}

/// How a cosine map computes its steps. Both give the same map up to
/// rounding (a test checks 1e-9).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Algorithm {
    /// [`Algorithm::InputSpan`] where it applies and is estimated cheaper,
    /// else [`Algorithm::Direct`].
    Auto,
    /// Every step reads and writes every node's weight vector.
    Direct,
    /// Every node stays a linear combination of the nodes at the start and
    /// the inputs, so a step only updates the node's dot products with the
    /// inputs and its coefficients (`O(N (N + M))` instead of `O(N D)` for
    /// `M` inputs of dimension `D`); weights are rebuilt when the map grows
    /// and at the end. Applies to cosine maps whose growth rule is off or
    /// square, trained by [`crate::Som::train`] or
    /// [`crate::Som::train_in_order`]; elsewhere `Direct` is used.
    InputSpan,
    /// [`Algorithm::InputSpan`] with each node's coefficients kept as a
    /// common factor times a row, so a step scales a node's coefficients
    /// in O(1) instead of O(N + M): about 3x faster on a 16 x 16
    /// knowledge-base update. The map is the same up to rounding (the
    /// rebuilt weights differ in the last bits), but not bit for bit, and
    /// a growing map amplifies such differences: over many knowledge-base
    /// additions the node counts can differ from `InputSpan`'s. So it is
    /// never chosen by `Auto`; ask for it.
    InputSpanScaled,
}

/// The hyperparameters of a map.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SomParams {
    /// Winner and error measure.
    pub distance: Distance,
    /// Neighbourhood shape.
    pub neighbourhood: Neighbourhood,
    /// Initial neighbourhood width sigma0 (finite, > 0). Thesis and author:
    /// 50.
    pub sigma0: f64,
    /// Decay of sigma. Author: exponential with `tau1 = 1000 / ln 50`
    /// (about 255.6, so that sigma falls from 50 to 1 over 1000 passes);
    /// thesis text: `tau1 = 250`.
    pub sigma_decay: Decay,
    /// Initial learning rate kappa0, in (0, 1]. Author: 0.1; the thesis
    /// does not give it.
    pub kappa0: f64,
    /// Decay of kappa. Author: exponential with `tau2 = 1000`; thesis
    /// text: `tau2 = 0.1` (kappa is then negligible after the first
    /// iteration).
    pub kappa_decay: Decay,
    /// What one iteration is.
    pub schedule: Schedule,
    /// Iterations per training run (Niter, >= 1). Thesis and author: 1000.
    pub iterations: usize,
    /// Tie-break of the winner search.
    pub tie_break: TieBreak,
    /// Nodes whose neighbourhood value `h` is below this are not updated,
    /// in [0, 1). 0 (the default) updates every node, as Algorithm 6,
    /// the author and MiniSom do; a positive value is a speed option.
    pub cutoff: f64,
    /// The map never grows past this many nodes (>= 1).
    pub max_nodes: usize,
    /// The growth rule.
    pub growth: GrowthKind,
    /// How steps are computed (same results up to rounding).
    pub algorithm: Algorithm,
}

fn positive(name: &'static str, value: f64) -> Result<f64, ParamError> {
    if !value.is_finite() {
        return Err(ParamError::NotFinite { name, value });
    }
    if value <= 0.0 {
        return Err(ParamError::OutOfRange {
            name,
            range: "(0, inf)",
            value,
        });
    }
    Ok(value)
}

impl SomParams {
    /// The facts of the author's code (the default): cosine, `exp(-d^2 /
    /// 2 sigma^2)`, sigma0 = 50, tau1 = 1000 / ln 50, kappa0 = 0.1,
    /// tau2 = 1000, 1000 passes, random tie-break, square growth with
    /// G_T = 0.3 and new errors 0.
    ///
    /// ```
    /// use som_transfer::{Schedule, SomParams};
    /// let p = SomParams::author();
    /// assert_eq!((p.sigma0, p.kappa0, p.iterations), (50.0, 0.1, 1000));
    /// assert_eq!(p.schedule, Schedule::Passes);
    /// p.check()?;
    /// # Ok::<(), som_transfer::SomError>(())
    /// ```
    pub fn author() -> Self {
        SomParams {
            distance: Distance::Cosine,
            neighbourhood: Neighbourhood::GaussianSquared,
            sigma0: 50.0,
            sigma_decay: Decay::Exponential {
                tau: 1000.0 / 50f64.ln(),
            },
            kappa0: 0.1,
            kappa_decay: Decay::Exponential { tau: 1000.0 },
            schedule: Schedule::Passes,
            iterations: 1000,
            tie_break: TieBreak::Random,
            cutoff: 0.0,
            max_nodes: 1 << 16,
            growth: GrowthKind::author_square(),
            algorithm: Algorithm::Auto,
        }
    }

    /// Algorithm 6 and section 5.4.1 read literally: `exp(-d / 2
    /// sigma^2)`, sigma0 = 50, tau1 = 250, tau2 = 0.1, one sample per
    /// iteration, new node errors at the mean of the old ones, G_T = 0.3.
    /// The thesis gives no kappa0, so it is an argument.
    ///
    /// ```
    /// use som_transfer::{Decay, SomParams};
    /// let p = SomParams::thesis_text(0.1)?;
    /// assert_eq!(p.kappa_decay, Decay::Exponential { tau: 0.1 });
    /// assert!(SomParams::thesis_text(0.0).is_err());
    /// # Ok::<(), som_transfer::SomError>(())
    /// ```
    pub fn thesis_text(kappa0: f64) -> Result<Self> {
        let p = SomParams {
            neighbourhood: Neighbourhood::GaussianLinear,
            sigma_decay: Decay::Exponential { tau: 250.0 },
            kappa0,
            kappa_decay: Decay::Exponential { tau: 0.1 },
            schedule: Schedule::Samples,
            growth: GrowthKind::thesis_square(),
            ..SomParams::author()
        };
        p.check()?;
        Ok(p)
    }

    /// A plain SOM as MiniSom trains it: Euclidean, Gaussian, MiniSom's
    /// `asymptotic_decay` of both sigma and the learning rate, one sample
    /// per iteration, first-index ties, no growth.
    ///
    /// ```
    /// use som_transfer::{Distance, SomParams};
    /// let p = SomParams::minisom(1.0, 0.5, 1000)?;
    /// assert_eq!(p.distance, Distance::Euclidean);
    /// assert!(SomParams::minisom(1.0, 0.5, 0).is_err());
    /// # Ok::<(), som_transfer::SomError>(())
    /// ```
    pub fn minisom(sigma: f64, learning_rate: f64, iterations: usize) -> Result<Self> {
        let p = SomParams {
            distance: Distance::Euclidean,
            neighbourhood: Neighbourhood::GaussianSquared,
            sigma0: sigma,
            sigma_decay: Decay::Asymptotic,
            kappa0: learning_rate,
            kappa_decay: Decay::Asymptotic,
            schedule: Schedule::Samples,
            iterations,
            tie_break: TieBreak::First,
            cutoff: 0.0,
            max_nodes: 1 << 16,
            growth: GrowthKind::Off,
            algorithm: Algorithm::Auto,
        };
        p.check()?;
        Ok(p)
    }

    /// The author's schedule compressed (or stretched) to `iterations`:
    /// `tau1 = iterations / ln 50`, so sigma falls from 50 to 1 over the
    /// run, and `tau2 = iterations`; other fields of `self` are kept.
    ///
    /// ```
    /// use som_transfer::{Decay, SomParams};
    /// let p = SomParams::author().with_iterations(100)?;
    /// assert_eq!(p.iterations, 100);
    /// assert_eq!(p.kappa_decay, Decay::Exponential { tau: 100.0 });
    /// assert!(SomParams::author().with_iterations(0).is_err());
    /// # Ok::<(), som_transfer::SomError>(())
    /// ```
    pub fn with_iterations(self, iterations: usize) -> Result<Self> {
        nonzero("iterations", iterations)?;
        let p = SomParams {
            iterations,
            sigma_decay: Decay::Exponential {
                tau: iterations as f64 / 50f64.ln(),
            },
            kappa_decay: Decay::Exponential {
                tau: iterations as f64,
            },
            ..self
        };
        p.check()?;
        Ok(p)
    }

    /// Checks every field; values are never clamped.
    ///
    /// ```
    /// use som_transfer::{SomError, SomParams};
    /// let mut p = SomParams::author();
    /// p.sigma0 = f64::NAN;
    /// assert!(matches!(p.check(), Err(SomError::Param(_))));
    /// ```
    pub fn check(&self) -> Result<()> {
        positive("sigma0", self.sigma0)?;
        StepSize::new(self.kappa0).map_err(|_| {
            if self.kappa0.is_finite() {
                ParamError::OutOfRange {
                    name: "kappa0",
                    range: "(0, 1]",
                    value: self.kappa0,
                }
            } else {
                ParamError::NotFinite {
                    name: "kappa0",
                    value: self.kappa0,
                }
            }
        })?;
        self.sigma_decay.check("tau1 (sigma decay)")?;
        self.kappa_decay.check("tau2 (kappa decay)")?;
        nonzero("iterations", self.iterations)?;
        nonzero("max_nodes", self.max_nodes)?;
        if !(self.cutoff >= 0.0 && self.cutoff < 1.0) {
            return Err(SomError::Param(ParamError::OutOfRange {
                name: "neighbourhood cutoff",
                range: "[0, 1)",
                value: self.cutoff,
            }));
        }
        self.growth.check()
    }
}

impl Default for SomParams {
    fn default() -> Self {
        SomParams::author()
    }
}
