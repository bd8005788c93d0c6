//! Saving and loading buffers and libraries, priorities included, in
//! `rl-core`'s checksummed container ([`rl_core::persist`]).
//!
//! Every type here implements [`Persist`], so `rl_core::persist::save`,
//! `load`, `to_bytes` and `from_bytes` work on them. Loading re-validates
//! everything (parameters, lengths, feature indices, priorities, sequence
//! chains) and rebuilds the priority trees from the saved priorities, so a
//! file that passes the checksum still cannot produce an inconsistent
//! buffer.
//!
//! ```
//! use replay::{PrioritizedParams, PrioritizedReplay, StoredTransition};
//! use rl_core::EpisodeStatus;
//! use rl_core::features::ActiveFeatures;
//! use rl_core::persist;
//!
//! let mut per = PrioritizedReplay::<()>::new(PrioritizedParams::new(4)?)?;
//! let x = ActiveFeatures::from_indices(2, [1])?;
//! per.push(StoredTransition::new((), x.clone(), 0, 1.0, (), x, EpisodeStatus::Running)?)?;
//! let bytes = persist::to_bytes(&per)?;
//! let back: PrioritizedReplay<()> = persist::from_bytes(&bytes)?;
//! assert_eq!(back.priority(0), per.priority(0));
//! assert_eq!(back.get(0), per.get(0));
//! # Ok::<(), replay::ReplayError>(())
//! ```

use crate::library::SequenceLibrary;
use crate::prioritized::PrioritizedReplay;
use crate::sequence::Sequence;
use crate::transition_sequences::TransitionSequenceReplay;
use crate::uniform::UniformReplay;
use crate::virtual_sequences::{Intersect, VirtualLibrary};
use rl_core::persist::Persist;
use serde::Serialize;
use serde::de::DeserializeOwned;

impl<S: Serialize + DeserializeOwned> Persist for UniformReplay<S> {
    const KIND: &'static str = "replay/UniformReplay";
    const SCHEMA: u16 = 1;
}

impl<S: Serialize + DeserializeOwned> Persist for PrioritizedReplay<S> {
    const KIND: &'static str = "replay/PrioritizedReplay";
    const SCHEMA: u16 = 1;
}

impl<S: Serialize + DeserializeOwned> Persist for Sequence<S> {
    const KIND: &'static str = "replay/Sequence";
    const SCHEMA: u16 = 1;
}

impl<S: Serialize + DeserializeOwned> Persist for SequenceLibrary<S> {
    const KIND: &'static str = "replay/SequenceLibrary";
    const SCHEMA: u16 = 1;
}

impl<S: Serialize + DeserializeOwned> Persist for VirtualLibrary<S> {
    const KIND: &'static str = "replay/VirtualLibrary";
    const SCHEMA: u16 = 1;
}

impl<S, M> Persist for TransitionSequenceReplay<S, M>
where
    S: Serialize + DeserializeOwned + Clone,
    M: Serialize + DeserializeOwned + Intersect<S>,
{
    const KIND: &'static str = "replay/TransitionSequenceReplay";
    const SCHEMA: u16 = 1;
}
