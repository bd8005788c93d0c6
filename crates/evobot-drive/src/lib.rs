//! # evobot-drive
//!
//! Runs an [`evobot_control::Controller`] (EKF + tracking, heading
//! consensus, an RL policy...) on robots, through one of three backends:
//!
//! - [`sim::SimBackend`]: in-process simulated EvoBots
//!   (`evobot_sim::evobot`), with packets every 50-100 ms per robot
//!   (section A.3.1's variable sampling time) on the backend's own clock:
//!   fast, seeded, for experiments and tests.
//! - [`swarm_backend::SwarmBackend`]: many simulated robots in one arena
//!   (`evobot_sim::swarm`), where they collide with and see each other.
//! - [`server::ServerBackend`]: any robots a running `evobot-server`
//!   holds, virtual robots over TCP or real ones over serial, driven
//!   through its control port with `evobot_proto::control_client`.
//!
//! The controllers are the same in all three: they see the newest
//! [`evobot_control::Reading`] of each robot on their own period and answer
//! with wheel commands. The binary `evobot-drive` starts a controller
//! against a server with one command (see its `--help`).
//!
//! `evobot-control` stays free of the simulator and of tokio; this crate
//! composes it with both.

mod backend;
mod clock;
pub mod error;
pub mod hold;
pub mod server;
pub mod sim;
pub mod swarm_backend;

pub use error::DriveError;
pub use server::{ServerBackend, ServerRun};
pub use sim::SimBackend;
pub use swarm_backend::SwarmBackend;
