//! The appendix A.3 results: the EvoBot's sample applications run on the
//! simulated robots with the controllers of `crates/evobot-control`,
//! through the backends of `crates/evobot-drive` (the same code that
//! drives virtual and real robots through the server).
//!
//! - [`fa2`]: the EKF against model-only and measurement-only estimates,
//!   with and without slip (Fig. A.2);
//! - [`fa3`], [`fa4`]: tracking the 1 m circle from (0, 0, 0): the driven
//!   path (Fig. A.3) and the x, y and heading errors (Fig. A.4), both from
//!   the runs of [`circle`], one experiment ([`circle_target`]) read two
//!   ways;
//! - [`fa5`]: heading consensus of 6 robots in one arena (Fig. A.5);
//! - [`fa6`]: random-walk mapping by 2 robots in one arena, A* and path
//!   following (Fig. A.6);
//! - [`swarm_picture`]: the swarm picture of issue 12 (many robots
//!   wandering in one arena, trajectories per robot; no thesis figure).
//!
//! [`shared`] holds what they have in common: frames, time series, the
//! map figure.

pub mod circle;
pub mod circle_target;
pub mod fa2;
pub mod fa3;
pub mod fa4;
pub mod fa5;
pub mod fa6;
pub mod shared;
pub mod swarm_picture;
