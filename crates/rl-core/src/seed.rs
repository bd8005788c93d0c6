//! Seeding: independent ChaCha streams derived from one root seed.
//!
//! An experiment is a tree of random streams: root -> experiment -> cell ->
//! run -> component (environment, behaviour policy, evaluation, ...). Each
//! node's seed is a hash of its parent's seed and its label, so a stream
//! depends only on its path, never on the order in which streams are made or
//! on which thread uses them. That is what makes results bit-identical for
//! any thread count. There is no global generator anywhere in this project.
//!
//! ```
//! use rand::RngExt;
//! use rl_core::seed::Seed;
//!
//! let run = Seed::root(42).child("T3.1").index(7);
//! let mut env_rng = run.child("env").rng();
//! let mut policy_rng = run.child("policy").rng();
//! let x: f64 = env_rng.random();
//! let y: f64 = policy_rng.random();
//! assert_ne!(x, y);
//! // The same path always gives the same stream.
//! let again: f64 = Seed::root(42).child("T3.1").index(7).child("env").rng().random();
//! assert_eq!(x, again);
//! ```

use rand::SeedableRng;
use serde::{Deserialize, Serialize};

/// The random number generator used by every component: ChaCha with 8
/// rounds, which is fast, portable and statistically strong enough for
/// simulation.
///
/// ```
/// use rand::RngExt;
/// use rl_core::seed::{RlRng, Seed};
///
/// // Every component takes `&mut RlRng` (or any `Rng`) from its own stream.
/// fn roll(rng: &mut RlRng) -> u32 {
///     rng.random_range(1..=6)
/// }
/// let mut rng: RlRng = Seed::root(1).child("dice").rng();
/// assert!((1..=6).contains(&roll(&mut rng)));
/// ```
pub type RlRng = rand_chacha::ChaCha8Rng;

/// A node in the seed tree.
///
/// A seed is a plain 64-bit value: cheap to copy, to store in a result file
/// and to send to another thread. Name nodes by what they are for, not by
/// the order in which they are made.
///
/// ```
/// use rl_core::seed::Seed;
///
/// let run = Seed::root(42).child("F4.4").index(3);
/// // The same path always gives the same node; another index, another one.
/// assert_eq!(run, Seed::root(42).child("F4.4").index(3));
/// assert_ne!(run, Seed::root(42).child("F4.4").index(4));
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct Seed(u64);

/// SplitMix64's finaliser: a bijective mixer with full avalanche.
#[inline]
fn mix(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

impl Seed {
    /// The root of a tree, from the user's seed.
    ///
    /// ```
    /// use rl_core::seed::Seed;
    /// assert_eq!(Seed::root(7), Seed::root(7));
    /// assert_ne!(Seed::root(7), Seed::root(8));
    /// ```
    pub fn root(seed: u64) -> Self {
        Seed(mix(seed ^ 0x5eed_0fe0_e0e0_e0e0))
    }

    /// The raw 64-bit value of this node, for example to seed a component
    /// that takes a `u64` (a virtual robot's noise).
    ///
    /// ```
    /// use rl_core::seed::Seed;
    /// let s = Seed::root(1).child("robot");
    /// assert_eq!(s.value(), Seed::root(1).child("robot").value());
    /// assert_ne!(s.value(), Seed::root(1).value());
    /// ```
    pub fn value(self) -> u64 {
        self.0
    }

    /// A child named by a label (experiment id, component name, ...).
    ///
    /// ```
    /// use rl_core::seed::Seed;
    /// let run = Seed::root(0).index(1);
    /// // Siblings differ, and the order of the path matters.
    /// assert_ne!(run.child("env"), run.child("policy"));
    /// assert_ne!(run.child("a").child("b"), run.child("b").child("a"));
    /// ```
    pub fn child(self, label: &str) -> Self {
        // FNV-1a over the label, then mixed with the parent: stable across
        // platforms and Rust versions, unlike `std::hash`.
        let mut h: u64 = 0xcbf2_9ce4_8422_2325;
        for b in label.as_bytes() {
            h ^= u64::from(*b);
            h = h.wrapping_mul(0x0100_0000_01b3);
        }
        Seed(mix(self.0 ^ mix(h ^ 0x6c61_6265_6c00_0000)))
    }

    /// A child named by an index (run number, cell number, ...).
    ///
    /// ```
    /// use rl_core::seed::Seed;
    /// let cell = Seed::root(0).child("T3.1").index(2);
    /// let runs: Vec<Seed> = (0..3).map(|r| cell.index(r)).collect();
    /// assert!(runs[0] != runs[1] && runs[1] != runs[2]);
    /// // An index and a label of the same digits are different children.
    /// assert_ne!(cell.index(0), cell.child("0"));
    /// ```
    pub fn index(self, i: u64) -> Self {
        Seed(mix(self.0 ^ mix(i.wrapping_add(0x9e37_79b9_7f4a_7c15))))
    }

    /// A generator seeded from this node. Each call starts the same
    /// stream again from its beginning.
    ///
    /// ```
    /// use rand::RngExt;
    /// use rl_core::seed::Seed;
    /// let node = Seed::root(5).child("env");
    /// let (mut a, mut b) = (node.rng(), node.rng());
    /// let x: u64 = a.random();
    /// assert_eq!(x, b.random::<u64>());
    /// ```
    pub fn rng(self) -> RlRng {
        let mut key = [0u8; 32];
        let mut z = self.0;
        for chunk in key.chunks_exact_mut(8) {
            z = mix(z.wrapping_add(0x9e37_79b9_7f4a_7c15));
            chunk.copy_from_slice(&z.to_le_bytes());
        }
        RlRng::from_seed(key)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::RngExt;
    use std::collections::HashSet;

    #[test]
    fn siblings_differ_and_paths_are_stable() {
        let root = Seed::root(1);
        let mut seen = HashSet::new();
        for i in 0..10_000 {
            assert!(seen.insert(root.index(i).value()));
        }
        assert_ne!(root.child("env"), root.child("policy"));
        assert_ne!(root.child("a").child("b"), root.child("b").child("a"));
        assert_eq!(root.child("x").index(3), Seed::root(1).child("x").index(3));
    }

    #[test]
    fn streams_are_reproducible() {
        let a: Vec<u64> = {
            let mut r = Seed::root(9).child("c").rng();
            (0..16).map(|_| r.random()).collect()
        };
        let b: Vec<u64> = {
            let mut r = Seed::root(9).child("c").rng();
            (0..16).map(|_| r.random()).collect()
        };
        assert_eq!(a, b);
    }
}
