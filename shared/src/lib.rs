//! The shared library of the swarm: math, scenarios, wire types, the in-process simulator.
//!
//! Nothing here touches a file, a socket or a clock: every process role and the
//! reference simulator call the same functions, so they agree bit for bit.

pub mod names;
pub mod wire;
