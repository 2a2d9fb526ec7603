//! The world process's library: the run folder writer (also used by `swarm sim`),
//! its iceoryx2 ports, and the world loop that owns the state.

pub mod bench;
pub mod monitor;
pub mod ports;
pub mod record;
pub mod runtime;
pub mod sim;
