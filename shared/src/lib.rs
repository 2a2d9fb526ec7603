//! The shared library of the swarm: math, scenarios, wire types, the in-process simulator.
//!
//! Nothing here touches a file, a socket or a clock: every process role and the
//! reference simulator call the same functions, so they agree bit for bit.

pub mod control;
pub mod events;
pub mod formation;
pub mod metrics;
pub mod monitor;
pub mod names;
pub mod neighbours;
pub mod potential;
pub mod record;
pub mod safety;
pub mod scenario;
pub mod sim;
pub mod trajectory;
pub mod wire;

/// Every vector is 3-D; planar scenarios keep z = 0.
pub type Vec3 = nalgebra::Vector3<f64>;
