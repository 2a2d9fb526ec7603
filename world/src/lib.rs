//! The world: the tick core that owns the true state (shared by the in-process
//! simulator and the world process), the monitor, the run folder writer, the
//! process's iceoryx2 ports and its loop.

pub mod behind;
pub mod bench;
pub mod core;
pub mod monitor;
pub mod ports;
pub mod publish;
pub mod record;
pub mod relay;
pub mod runtime;
pub mod sim;
