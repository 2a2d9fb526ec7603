//! Wire types: the `#[repr(C)]` payloads that cross shared memory, named by direction.
//!
//! Plain arrays and integers only, no heap, no pointers, so iceoryx2 can hand them
//! between processes without serialisation. Every sample carries its tick. Timestamps
//! are CLOCK_MONOTONIC nanoseconds written by the process that sends (0 when unused);
//! they feed the latency benchmark and never the control law.
//!
//! docs/wire.md is the contract for other languages (layouts, type names, services, the
//! tick protocol); the `layout` test asserts its tables against these definitions.

pub mod agent_to_world;
#[cfg(test)]
mod layout;
pub mod navigator_to_agent;
pub mod world_to_agent;
pub mod world_to_navigator;
pub mod world_to_viewer;

pub use agent_to_world::Command;
pub use navigator_to_agent::Reference;
pub use world_to_agent::{
    group_parts, AgentPart, GroupPerceptionHeader, NeighbourSample, PerceptionHeader,
    PerceptionRecord,
};
pub use world_to_navigator::Clock;
pub use world_to_viewer::{AgentState, WorldState};
