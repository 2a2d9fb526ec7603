//! World → agent: one perception sample per agent per tick (header + neighbour slice).
//! It holds everything an agent needs for the tick, so an agent waits on one thing.

use crate::wire::Reference;
use iceoryx2::prelude::ZeroCopySend;

/// Header of a perception sample: the agent's own absolute state at `tick` and the
/// navigator's reference for it. The payload is a slice of [`NeighbourSample`],
/// `neighbours` long.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("swarm.PerceptionHeader.v2")]
pub struct PerceptionHeader {
    pub tick: u64,
    pub agent: u32,
    /// Number of neighbours in the payload slice (all agents with `d < R`).
    pub neighbours: u32,
    pub x: [f64; 3],
    pub v: [f64; 3],
    /// The navigator's reference the world uses for this tick (and records):
    /// `reference.tick == tick`, or an earlier tick's while the navigator is late.
    pub reference: Reference,
    /// Monotonic ns when the world published this sample.
    pub published_ns: u64,
    /// Monotonic ns of the tick's scheduled start (realtime) or its start (lockstep).
    pub tick_start_ns: u64,
}

/// One neighbour inside the sensing radius, relative to the receiving agent.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("swarm.NeighbourSample.v1")]
pub struct NeighbourSample {
    pub id: u32,
    pub _reserved: u32,
    /// `x_j - x_i`
    pub rel_x: [f64; 3],
    /// `v_j - v_i`
    pub rel_v: [f64; 3],
}
