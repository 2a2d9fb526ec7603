//! The math of the swarm: the control law, potentials, formations, trajectories, the
//! sensing filter, metrics and scenarios.
//!
//! Nothing here touches a file, a socket or a clock: every process role and the
//! in-process simulator call the same functions, so they agree bit for bit.

pub mod control;
pub mod formation;
pub mod metrics;
pub mod neighbours;
pub mod potential;
pub mod safety;
pub mod scenario;
pub mod trajectory;

/// Every vector is 3-D; planar scenarios keep z = 0.
pub type Vec3 = nalgebra::Vector3<f64>;
