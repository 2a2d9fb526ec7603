//! Agent → world: the command `u_i` computed for one tick.

use iceoryx2::prelude::ZeroCopySend;

/// The control input of agent `agent` computed from the perception of `tick`.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("swarm.Command.v1")]
pub struct Command {
    pub tick: u64,
    pub agent: u32,
    pub _reserved: u32,
    pub u: [f64; 3],
    /// Echo of the perception's `published_ns`.
    pub perception_published_ns: u64,
    /// Monotonic ns when the agent held both its perception and the reference.
    pub received_ns: u64,
    /// Monotonic ns just before the agent published this command.
    pub sent_ns: u64,
}
