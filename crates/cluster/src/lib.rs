//! # cluster
//!
//! Task preparedness (thesis ch. 3): an agent that, while learning its
//! primary task, clusters what it senses and learns a value function for
//! every kind of place it finds, so that it is prepared for tasks it has not
//! yet been given.
//!
//! - [`adaptive`]: Algorithm 1, adaptive online clustering with per-element
//!   running mean and variance (eq. 3.1-3.3) and tolerance n (eq. 3.4).
//! - [`pattern`]: feature patterns with don't-care entries (psi, phi).
//! - [`discovery`]: Algorithm 2, auxiliary tasks discovered by clustering
//!   and learned off policy in an `rl_core` Horde beside the primary task,
//!   with an optional cap by lowest mean |TD error| (section 3.5).
//! - [`sensing`]: tasks over world states defined by a sensed pattern, to
//!   evaluate and reuse discovered tasks in the world.

pub mod adaptive;
pub mod discovery;
pub mod error;
pub mod pattern;
pub mod sensing;

pub use adaptive::{AdaptiveClustering, Assignment, Cluster, ClusterParams};
pub use discovery::{
    AuxiliaryLearning, AuxiliaryTaskDiscovery, DiscoveredTask, DiscoveryParams, DiscoveryStep,
    GoalRule, Sensed, SensedStep,
};
pub use error::{ClusterError, Result};
pub use pattern::{FeaturePattern, Want};
pub use sensing::{FeatureGoal, Sensor};
