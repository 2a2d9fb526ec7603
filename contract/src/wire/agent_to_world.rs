//! Agent → world: the command `u_i` computed for one tick.

use iceoryx2::prelude::ZeroCopySend;

/// The control input of agent `agent` computed from the perception of `tick`, with the
/// safety filter's report on it (all zero with `control.safety = "none"`).
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("swarm.Command.v2")]
pub struct Command {
    pub tick: u64,
    pub agent: u32,
    /// Constraints of the filter that bind (or, when infeasible, are violated) at `u`.
    pub active: u16,
    /// 1: no command within `a_max` met every constraint, `u` is the fallback; else 0.
    pub infeasible: u16,
    pub u: [f64; 3],
    /// `|u - u_nominal|`, m/s^2: how far the filter moved the control law's command.
    pub correction: f64,
    /// Echo of the perception's `published_ns`.
    pub perception_published_ns: u64,
    /// Monotonic ns when the agent held both its perception and the reference.
    pub received_ns: u64,
    /// Monotonic ns just before the agent published this command.
    pub sent_ns: u64,
}
