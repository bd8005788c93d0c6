//! Sum and min segment trees over slot priorities (Schaul et al. 2016,
//! appendix B.2.1).
//!
//! Both trees are complete binary trees over a power-of-two number of
//! leaves stored in one array (root at 1, children of `i` at `2i`, `2i+1`).
//! Setting a leaf recomputes every ancestor *from its two children* rather
//! than adding the change to it: adding deltas accumulates rounding error
//! until the root no longer equals the sum of the leaves (and can even go
//! negative), while recomputation makes every internal node exactly the
//! floating-point sum of its children, so the root is a deterministic
//! function of the current leaves whatever the history of updates.

use crate::error::{ReplayError, Result};

fn leaves_for(capacity: usize) -> Result<usize> {
    rl_core::params::nonzero("tree capacity", capacity)?;
    capacity.checked_next_power_of_two().ok_or_else(|| {
        ReplayError::from(rl_core::ParamError::OutOfRange {
            name: "tree capacity",
            range: "[1, 2^63]",
            value: capacity as f64,
        })
    })
}

fn check_slot(slot: usize, capacity: usize) -> Result<()> {
    if slot < capacity {
        Ok(())
    } else {
        Err(rl_core::RlError::from(rl_core::DimensionError {
            what: "tree slot (must be below capacity)",
            expected: capacity,
            actual: slot,
        })
        .into())
    }
}

/// A sum tree: `set` a leaf in O(log n), read the total in O(1), and find
/// the leaf where a prefix sum crosses a value in O(log n).
///
/// ```
/// use replay::SumTree;
/// let mut t = SumTree::new(5)?;
/// t.set(0, 1.0)?;
/// t.set(3, 3.0)?;
/// assert_eq!(t.total(), 4.0);
/// assert_eq!(t.find_prefix(0.5), 0);
/// assert_eq!(t.find_prefix(1.5), 3);
/// assert!(t.set(5, 1.0).is_err());        // out of range
/// assert!(t.set(1, f64::NAN).is_err());   // not a priority
/// # Ok::<(), replay::ReplayError>(())
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct SumTree {
    capacity: usize,
    leaves: usize,
    nodes: Vec<f64>,
}

impl SumTree {
    /// A tree of `capacity >= 1` leaves, all zero.
    pub fn new(capacity: usize) -> Result<Self> {
        let leaves = leaves_for(capacity)?;
        Ok(SumTree {
            capacity,
            leaves,
            nodes: vec![0.0; 2 * leaves],
        })
    }

    /// Number of usable leaves.
    pub fn capacity(&self) -> usize {
        self.capacity
    }

    /// Sets leaf `slot` to `value` (finite, `>= 0`) and recomputes its
    /// ancestors from their children.
    pub fn set(&mut self, slot: usize, value: f64) -> Result<()> {
        check_slot(slot, self.capacity)?;
        if !(value.is_finite() && value >= 0.0) {
            return Err(ReplayError::InvalidPriority { value });
        }
        let mut i = slot + self.leaves;
        self.nodes[i] = value;
        while i > 1 {
            i /= 2;
            // Recompute, never accumulate: see the module documentation.
            self.nodes[i] = self.nodes[2 * i] + self.nodes[2 * i + 1];
        }
        Ok(())
    }

    /// The value of leaf `slot` (0 for an unset or out-of-range slot).
    pub fn get(&self, slot: usize) -> f64 {
        if slot < self.capacity {
            self.nodes[slot + self.leaves]
        } else {
            0.0
        }
    }

    /// The sum of all leaves (the root).
    #[inline]
    pub fn total(&self) -> f64 {
        self.nodes[1]
    }

    /// The leaf `i` with `sum(leaves[..i]) <= u < sum(leaves[..=i])`.
    ///
    /// Whenever the total is positive the leaf returned has a positive
    /// value, even if `u >= total()` through rounding: the descent never
    /// enters a subtree whose sum is zero. With a zero total it returns 0.
    pub fn find_prefix(&self, mut u: f64) -> usize {
        let mut i = 1;
        while i < self.leaves {
            let left = self.nodes[2 * i];
            if u < left || self.nodes[2 * i + 1] <= 0.0 {
                i *= 2;
            } else {
                u -= left;
                i = 2 * i + 1;
            }
        }
        // A positive total reaches a positive leaf, which lies below capacity.
        (i - self.leaves).min(self.capacity - 1)
    }

    /// The leaf values `0..capacity`, in slot order.
    pub fn leaves(&self) -> &[f64] {
        &self.nodes[self.leaves..self.leaves + self.capacity]
    }
}

/// A min tree: `set` a leaf in O(log n), read the minimum in O(1). Unset
/// leaves hold `+inf`, so they never win.
///
/// ```
/// use replay::MinTree;
/// let mut t = MinTree::new(4)?;
/// assert_eq!(t.min(), f64::INFINITY);
/// t.set(2, 0.5)?;
/// t.set(1, 2.0)?;
/// assert_eq!(t.min(), 0.5);
/// # Ok::<(), replay::ReplayError>(())
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct MinTree {
    capacity: usize,
    leaves: usize,
    nodes: Vec<f64>,
}

impl MinTree {
    /// A tree of `capacity >= 1` leaves, all `+inf`.
    pub fn new(capacity: usize) -> Result<Self> {
        let leaves = leaves_for(capacity)?;
        Ok(MinTree {
            capacity,
            leaves,
            nodes: vec![f64::INFINITY; 2 * leaves],
        })
    }

    /// Sets leaf `slot` to `value` (finite, `>= 0`) and recomputes its
    /// ancestors.
    pub fn set(&mut self, slot: usize, value: f64) -> Result<()> {
        check_slot(slot, self.capacity)?;
        if !(value.is_finite() && value >= 0.0) {
            return Err(ReplayError::InvalidPriority { value });
        }
        let mut i = slot + self.leaves;
        self.nodes[i] = value;
        while i > 1 {
            i /= 2;
            self.nodes[i] = self.nodes[2 * i].min(self.nodes[2 * i + 1]);
        }
        Ok(())
    }

    /// The smallest leaf (the root), `+inf` when none is set.
    #[inline]
    pub fn min(&self) -> f64 {
        self.nodes[1]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// The sum the tree must hold: leaves added pairwise in tree order.
    fn pairwise(mut v: Vec<f64>) -> f64 {
        while v.len() > 1 {
            v = v.chunks(2).map(|c| c.iter().sum()).collect();
        }
        v[0]
    }

    proptest! {
        #[test]
        fn prop_root_equals_sum_of_leaves(
            cap in 1usize..70,
            ops in proptest::collection::vec((0usize..70, 0.0f64..1e6), 0..300),
        ) {
            let mut t = SumTree::new(cap).unwrap();
            let mut m = MinTree::new(cap).unwrap();
            let mut leaves = vec![0.0; cap.next_power_of_two()];
            for (slot, v) in ops {
                let slot = slot % cap;
                t.set(slot, v).unwrap();
                m.set(slot, v).unwrap();
                leaves[slot] = v;
            }
            // Exactly the pairwise sum of the current leaves: no drift.
            prop_assert_eq!(t.total(), pairwise(leaves.clone()));
            let naive: f64 = leaves.iter().sum();
            prop_assert!((t.total() - naive).abs() <= 1e-9 * naive.max(1.0));
            prop_assert_eq!(t.leaves(), &leaves[..cap]);
        }

        #[test]
        fn prop_find_prefix_lands_on_positive_leaf(
            values in proptest::collection::vec(prop_oneof![Just(0.0), 1e-3f64..10.0], 1..50),
            u in 0.0f64..=1.0,
        ) {
            let mut t = SumTree::new(values.len()).unwrap();
            for (i, &v) in values.iter().enumerate() {
                t.set(i, v).unwrap();
            }
            prop_assume!(t.total() > 0.0);
            // Includes u == total, the rounding edge case.
            let i = t.find_prefix(u * t.total());
            prop_assert!(t.get(i) > 0.0);
            let before: f64 = values[..i].iter().sum();
            prop_assert!(before <= u * t.total() * (1.0 + 1e-12) + 1e-12);
        }
    }

    #[test]
    fn many_updates_do_not_drift() {
        let mut t = SumTree::new(1000).unwrap();
        for k in 0..200_000usize {
            t.set(k % 1000, ((k * 7919) % 1013) as f64 * 0.1 + 1e-9)
                .unwrap();
        }
        let naive: f64 = t.leaves().iter().sum();
        assert!((t.total() - naive).abs() <= 1e-9 * naive);
        for k in 0..1000 {
            t.set(k, 0.0).unwrap();
        }
        assert_eq!(t.total(), 0.0);
    }

    #[test]
    fn bad_input_is_a_typed_error() {
        assert!(matches!(SumTree::new(0), Err(ReplayError::Param(_))));
        let mut t = SumTree::new(3).unwrap();
        assert!(matches!(
            t.set(0, -1.0),
            Err(ReplayError::InvalidPriority { .. })
        ));
        assert!(matches!(
            t.set(0, f64::INFINITY),
            Err(ReplayError::InvalidPriority { .. })
        ));
        assert!(matches!(t.set(3, 1.0), Err(ReplayError::Rl(_))));
        assert_eq!(t.get(99), 0.0);
    }
}
