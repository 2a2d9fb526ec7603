//! The iceoryx2 plumbing every process of a run shares: the per-run config and
//! node, the services sized from the swarm's n, wait strategies, clocks and CPU
//! placement, signal handling, logging, and the cleanup of crashed runs.

pub mod clean;
pub mod floor;
pub mod logging;
pub mod node;
pub mod services;
pub mod signals;
pub mod time;
pub mod wait;

pub use iceoryx2::prelude::ipc::Service as Ipc;
