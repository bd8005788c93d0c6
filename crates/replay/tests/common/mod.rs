//! Shared helpers for the integration tests (included with `mod common`).
#![allow(dead_code)]

use replay::StoredTransition;
use rl_core::EpisodeStatus;
use rl_core::features::{FeatureMap, Tabular};

/// Number of tabular states of the helpers.
pub const N_STATES: usize = 64;

/// A tabular transition `s -> s2` with action 1 and reward `r`.
pub fn step(s: usize, s2: usize, r: f64) -> StoredTransition<usize> {
    let f = Tabular::new(N_STATES).unwrap();
    StoredTransition::new(
        s,
        f.features(&s).unwrap(),
        1,
        r,
        s2,
        f.features(&s2).unwrap(),
        EpisodeStatus::Running,
    )
    .unwrap()
}

/// The transitions of a state path `p[0] -> p[1] -> ...`.
pub fn path(states: &[usize]) -> Vec<StoredTransition<usize>> {
    states.windows(2).map(|w| step(w[0], w[1], -10.0)).collect()
}
