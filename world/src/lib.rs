//! The world process's library: the run folder writer (also used by `swarm sim`)
//! and the world loop that owns the state, integrates it and talks to the agents.

pub mod output;
