//! Feature patterns with "don't care" entries: how tasks are specified
//! over the environment feature vector (ch. 3's psi and phi).

use serde::{Deserialize, Serialize};

/// One entry of a pattern.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Want {
    /// The feature must be off (below 0.5).
    Off,
    /// The feature must be on (0.5 or above).
    On,
    /// Any value is acceptable.
    DontCare,
}

/// A pattern over binary environment features, such as the primary task's
/// psi ("inside the target region, anything else") or an auxiliary task's
/// goal phi (a cluster centroid rounded to the nearest binary pattern).
///
/// A feature counts as on when its value is at least 0.5, so the pattern
/// applies unchanged to noisy or averaged features.
///
/// ```
/// use cluster::pattern::{FeaturePattern, Want};
/// let psi = FeaturePattern::new(vec![Want::DontCare, Want::DontCare, Want::DontCare, Want::On]);
/// assert!(psi.matches(&[1.0, 0.0, 0.0, 1.0]));
/// assert!(!psi.matches(&[0.0, 0.0, 0.0, 0.0]));
/// let phi = FeaturePattern::rounded(&[0.97, 0.02, 0.0, 0.4]);
/// assert_eq!(phi.wants(), &[Want::On, Want::Off, Want::Off, Want::Off]);
/// ```
#[derive(Debug, Clone, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct FeaturePattern {
    wants: Vec<Want>,
}

impl FeaturePattern {
    /// A pattern from its entries.
    pub fn new(wants: Vec<Want>) -> Self {
        FeaturePattern { wants }
    }

    /// The binary pattern nearest to `centroid`: each element rounded to
    /// on or off, no don't-cares.
    pub fn rounded(centroid: &[f64]) -> Self {
        FeaturePattern {
            wants: centroid
                .iter()
                .map(|&v| if v >= 0.5 { Want::On } else { Want::Off })
                .collect(),
        }
    }

    /// The entries.
    pub fn wants(&self) -> &[Want] {
        &self.wants
    }

    /// Number of entries.
    pub fn len(&self) -> usize {
        self.wants.len()
    }

    /// `true` for a pattern of no entries (which matches everything).
    pub fn is_empty(&self) -> bool {
        self.wants.is_empty()
    }

    /// Whether the feature vector `fe` fits the pattern. A vector of another
    /// length never matches.
    pub fn matches(&self, fe: &[f64]) -> bool {
        fe.len() == self.wants.len()
            && self.wants.iter().zip(fe).all(|(w, &v)| match w {
                Want::On => v >= 0.5,
                Want::Off => v < 0.5,
                Want::DontCare => true,
            })
    }
}

impl std::fmt::Display for FeaturePattern {
    /// `1`, `0` and `*` per entry, e.g. `***1`.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        for w in &self.wants {
            f.write_str(match w {
                Want::On => "1",
                Want::Off => "0",
                Want::DontCare => "*",
            })?;
        }
        Ok(())
    }
}
