//! # evobot-sim
//!
//! The thesis's simulated worlds, as `rl_core` environments.
//!
//! - [`geometry`]: points, axis-aligned rectangles, circles, segment tests
//!   and ray casts.
//! - [`sensor_world`]: the ch. 3 continuous 30 x 30 world (Fig. 3.2): range
//!   sensors, a light, a rough floor, a target region, 9 actions, and the
//!   204-element feature vector.

pub mod geometry;
pub mod sensor_world;
