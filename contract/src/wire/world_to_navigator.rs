//! World → navigator: the world's clock, so the navigator publishes ahead of it.

use iceoryx2::prelude::ZeroCopySend;

/// Announces that the world has started `tick`; `stop != 0` asks every process to end.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("swarm.Clock.v1")]
pub struct Clock {
    pub tick: u64,
    /// Last tick of the run (inclusive).
    pub last_tick: u64,
    pub stop: u32,
    pub _reserved: u32,
}
