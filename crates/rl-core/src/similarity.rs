//! Cosine similarity of weight vectors (thesis eq. 5.1).

use crate::error::{DimensionError, Result, RlError};

/// Cosine similarity `a . b / (|a| |b|)` of two weight vectors (eq. 5.1).
///
/// Defined cases the equation leaves open: if either vector is all zeros it
/// has no direction, and the similarity is 0 (neither similar nor opposed).
/// The computation rescales both vectors by their largest magnitude first,
/// so huge weights cannot overflow into NaN, and the result always lies in
/// [-1, 1] and is symmetric in its arguments.
///
/// ```
/// use rl_core::similarity::cosine_similarity;
/// assert_eq!(cosine_similarity(&[1.0, 0.0], &[2.0, 0.0])?, 1.0);
/// assert_eq!(cosine_similarity(&[1.0, 0.0], &[0.0, 3.0])?, 0.0);
/// assert_eq!(cosine_similarity(&[0.0, 0.0], &[1.0, 1.0])?, 0.0);
/// assert!(cosine_similarity(&[1.0], &[1.0, 2.0]).is_err());
/// # Ok::<(), rl_core::RlError>(())
/// ```
pub fn cosine_similarity(a: &[f64], b: &[f64]) -> Result<f64> {
    if a.len() != b.len() {
        return Err(DimensionError {
            what: "weight vector length",
            expected: a.len(),
            actual: b.len(),
        }
        .into());
    }
    let max_abs = |v: &[f64]| -> Result<f64> {
        let mut m = 0.0f64;
        for &x in v {
            if !x.is_finite() {
                return Err(RlError::NonFinite {
                    what: "weight",
                    value: x,
                });
            }
            m = m.max(x.abs());
        }
        Ok(m)
    };
    let (ma, mb) = (max_abs(a)?, max_abs(b)?);
    if ma == 0.0 || mb == 0.0 {
        return Ok(0.0);
    }
    let (mut dot, mut na, mut nb) = (0.0f64, 0.0f64, 0.0f64);
    for (&x, &y) in a.iter().zip(b) {
        let (x, y) = (x / ma, y / mb);
        dot += x * y;
        na += x * x;
        nb += y * y;
    }
    // Rounding can push |dot| a few ulps past na.sqrt() * nb.sqrt().
    Ok((dot / (na.sqrt() * nb.sqrt())).clamp(-1.0, 1.0))
}
